/* The FMI 2.0 Co-Simulation layer of pneucosim's native FMUs: the kernels (kernels.c, road_iso.c) behind the
 * FMI C API, with no Python anywhere.
 *
 * One source for the four FMUs: model.h, written by `pneucosim build --native` into each FMU's sources/,
 * defines PNC_MODEL_<name> and PNC_GUID. The variables, their value references, start values and rules come
 * from layout.h, generated from the Python classes (fmus/wrappers/layout.py), so the variables are the pythonfmu
 * FMUs' variables. Each step mirrors what fmus/wrappers/slavebase.py and the fmus/..._fmu.py wrappers do:
 *
 * - parameters are validated at fmi2ExitInitializationMode and every problem is logged under the category
 *   "invalid_parameter"; a physical fault is logged under its code (bellow_collapse, ...), as the Python
 *   FMUs log them, and ends the step with fmi2Discard;
 * - fmi2DoStep refuses a NaN or infinite input (non_finite_input);
 * - outputs are computed from the state and the inputs as last set (direct feedthrough reacts to
 *   fmi2SetReal at the same instant); before fmi2ExitInitializationMode they follow the parameters as set;
 * - fmi2GetFMUstate / fmi2SetFMUstate / serialisation capture every value and the model's state.
 */
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

#define PNC_FMU_TABLES
#define PNC_ROAD_ISO_EXPORT
#include "kernels.c"
#include "road_iso.c"

#if defined(PNC_MODEL_PneumaticQuarterCar)
#define MODEL PneumaticQuarterCar
typedef Plant Params;
#elif defined(PNC_MODEL_ProportionalValve)
#define MODEL ProportionalValve
typedef Valve Params;
#elif defined(PNC_MODEL_RoadProfile)
#define MODEL RoadProfile
typedef Road Params;
#elif defined(PNC_MODEL_AdaptiveFuzzyController)
#define MODEL AdaptiveFuzzyController
typedef Gains Params;
#else
#error "model.h must define PNC_MODEL_<name>"
#endif
#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
#define VARS CAT(PNC_VARIABLES_, MODEL)
#define NV CAT(PNC_N_VARIABLES_, MODEL)
#define NIN CAT(PNC_N_INPUTS_, MODEL)
#define IN0 CAT(PNC_FIRST_INPUT_, MODEL)
#define NOUT CAT(PNC_N_OUTPUTS_, MODEL)
#define OUT0 CAT(PNC_FIRST_OUTPUT_, MODEL)
#define OWNER CAT(PNC_OWNER_, MODEL)

enum { STRLEN = 64, MSGLEN = 1024, N_PARAMS = sizeof(Params) / sizeof(double) };
enum { INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED, FAILED };
static const char STATE_MAGIC[8] = {'p', 'n', 'c', 'f', 'm', 'u', '0', '1'};

/* Everything fmi2GetFMUstate captures: plain data, copied and serialised as bytes. */
typedef struct {
    double value[NV];        /* Real values, and Integers as exact doubles, by value reference */
    char text[NV][STRLEN];   /* String values */
    double t;                /* time after the last step [s] */
    int phase;               /* INSTANTIATED ... FAILED */
    int ready;               /* parameters valid, model initialised (after fmi2ExitInitializationMode) */
    int dirty;               /* outputs to recompute */
    double out[NOUT];        /* outputs as last computed */
    Params params;           /* the component's struct (Plant, Valve, Road or Gains): read only as that struct */
    double x[MAX_STATES];    /* plant: 5 states; valve: the spool voltage; controller: its ODE state */
    int variant, stepped;    /* controller */
    long n_violations, n_guard;
    double t_violations, t_guard;
} Data;

typedef struct {
    fmi2CallbackFunctions cb;
    char name[STRLEN];
    int logging;
    Data d;
    double *road; /* the ISO 8608 coefficients (road_iso.c), derived from the parameters */
} Instance;

/* ---- logging and the messages of fmus/numerics/validation.py ------------------------------------------------ */

static void logf_(Instance *c, fmi2Status status, const char *category, const char *fmt, ...)
{
    if (!c->cb.logger || (!c->logging && status < fmi2Warning)) return;
    char msg[MSGLEN], safe[2 * MSGLEN];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    size_t j = 0; /* the logger takes a format string: a literal % is doubled */
    for (size_t i = 0; msg[i] && j + 2 < sizeof safe; i++) {
        if (msg[i] == '%') safe[j++] = '%';
        safe[j++] = msg[i];
    }
    safe[j] = '\0';
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, safe);
}

/* Python's repr of a float: the shortest of %.15g..%.17g that reads back, with ".0" on a whole number */
static void repr(double v, char *buf, size_t n)
{
    if (isnan(v)) { snprintf(buf, n, "nan"); return; }
    if (isinf(v)) { snprintf(buf, n, v > 0 ? "inf" : "-inf"); return; }
    for (int p = 15; p <= 17; p++) {
        snprintf(buf, n, "%.*g", p, v);
        if (strtod(buf, NULL) == v) break;
    }
    if (!strpbrk(buf, ".e")) strncat(buf, ".0", n - strlen(buf) - 1);
}

typedef struct { char text[MSGLEN]; int count; } Problems;

static void problem(Instance *c, Problems *ps, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(ps->text, sizeof ps->text, fmt, ap);
    va_end(ap);
    ps->count++;
    logf_(c, fmi2Error, "invalid_parameter", "%s: invalid parameter %s", c->name, ps->text);
}

/* validation.require: one problem, the message formatted with the two values' reprs, unless ok */
static void require(Instance *log, Problems *ps, int ok, const char *fmt, double a, double b)
{
    if (ok) return;
    char ra[64], rb[64];
    repr(a, ra, sizeof ra), repr(b, rb, sizeof rb);
    problem(log, ps, fmt, ra, rb);
}

static int is_integer_var(const PncVariable *v) { return v->type == PNC_INTEGER; }

static void value_repr(const PncVariable *v, double x, char *buf, size_t n)
{
    if (is_integer_var(v)) snprintf(buf, n, "%.0f", x);
    else repr(x, buf, n);
}

/* validation.check_fields over the generated rules; 0 where every parameter holds. quiet: no log */
static int check_fields(Instance *c, int quiet)
{
    Problems ps = {{0}, 0};
    Instance silent = *c;
    if (quiet) silent.cb.logger = NULL;
    Instance *log = quiet ? &silent : c;
    for (int vr = 0; vr < NV; vr++) {
        const PncVariable *v = &VARS[vr];
        if (v->causality != PNC_PARAMETER) continue;
        char a[64], b[64], x[64];
        if (v->rule == PNC_RULE_CHOICE) {
            int ok = 0;
            for (const char *const *s = v->choices; *s; s++) ok |= strcmp(*s, c->d.text[vr]) == 0;
            if (!ok) {
                char allowed[512] = "";
                for (const char *const *s = v->choices; *s; s++) {
                    size_t used = strlen(allowed);
                    snprintf(allowed + used, sizeof allowed - used, "%s'%s'", s == v->choices ? "" : ", ", *s);
                }
                problem(log, &ps, "%s.%s = '%s': must be one of %s", OWNER, v->name, c->d.text[vr], allowed);
            }
            continue;
        }
        if (v->type == PNC_STRING) continue;
        double value = c->d.value[vr];
        value_repr(v, value, x, sizeof x);
        if (!isfinite(value)) {
            problem(log, &ps, "%s.%s = %s: must be finite", OWNER, v->name, x);
            continue;
        }
        value_repr(v, v->lo, a, sizeof a);
        value_repr(v, v->hi, b, sizeof b);
        if (v->rule == PNC_RULE_POS && !(value > 0))
            problem(log, &ps, "%s.%s = %s: must be > 0", OWNER, v->name, x);
        else if (v->rule == PNC_RULE_NONNEG && !(value >= 0))
            problem(log, &ps, "%s.%s = %s: must be >= 0", OWNER, v->name, x);
        else if (v->rule == PNC_RULE_RANGE && !(v->lo <= value && value <= v->hi))
            problem(log, &ps, "%s.%s = %s: must be in [%s, %s]", OWNER, v->name, x, a, b);
        else if (v->rule == PNC_RULE_OPEN && !(v->lo < value && value < v->hi))
            problem(log, &ps, "%s.%s = %s: must be in (%s, %s)", OWNER, v->name, x, a, b);
    }
    return ps.count;
}

static int vr_of(const char *name)
{
    for (int vr = 0; vr < NV; vr++)
        if (strcmp(VARS[vr].name, name) == 0) return vr;
    return -1;
}

static inline double num(const Instance *c, const char *name) { return c->d.value[vr_of(name)]; }
static inline const char *text(const Instance *c, const char *name) { return c->d.text[vr_of(name)]; }
static double in(const Instance *c, int i) { return c->d.value[IN0 + i]; }

/* the parameter struct: the numeric parameters in their slots (layout.h). Filled through memcpy and read only as
 * the struct: a double pointer into it would break C's aliasing rules, which -O2 enforces (outputs came out NaN) */
static void pack(Instance *c)
{
    double raw[N_PARAMS];
    memcpy(raw, &c->d.params, sizeof raw);
    for (int vr = 0; vr < NV; vr++)
        if (VARS[vr].causality == PNC_PARAMETER && VARS[vr].slot >= 0) raw[VARS[vr].slot] = c->d.value[vr];
    memcpy(&c->d.params, raw, sizeof raw);
}

/* ---- the models: the fmus/..._fmu.py wrappers over the kernels ---------------------------------------------------- */
/* cross_checks: the `require` checks of the dataclass; init: _initialize; advance: _advance (nonzero with a
 * logged fault); outputs: _outputs. Each returns 0 on success. */

#if !defined(PNC_MODEL_RoadProfile)
static int init_derived(Instance *c)
{
    (void)c; /* nothing is derived from the parameters but the parameter struct */
    return 0;
}
#endif

#if defined(PNC_MODEL_PneumaticQuarterCar)
static const char *const STATE_NAMES[5] = {"z_s", "zdot_s", "z_u", "zdot_u", "P"};

static int cross_checks(Instance *c, Instance *log)
{
    Problems ps = {{0}, 0};
    require(log, &ps, num(c, "dm_s") < num(c, "m_s0"),
            "PlantParams.dm_s = %s: must be < m_s0 = %s (the mass must stay positive)", num(c, "dm_s"), num(c, "m_s0"));
    require(log, &ps, num(c, "z_as0") + num(c, "z_s_init") - num(c, "z_u_init") > 0,
            "PlantParams.z_s_init = %s, z_u_init = %s: the initial bellow height z_as0 + z_s_init - z_u_init must "
            "be > 0", num(c, "z_s_init"), num(c, "z_u_init"));
    return ps.count;
}

/* plant.check_state */
static int check_state(Instance *c, double t, const double *x)
{
    const Plant *p = &c->d.params;
    double L = p->z_as0 + x[0] - x[2], P = x[4];
    if (!(L > 0.0)) {
        logf_(c, fmi2Error, "bellow_collapse", "%s: bellow collapsed at t = %.6g s: L = %.6g m <= 0 (z_s = %.6g m, "
              "z_u = %.6g m)", c->name, t, L, x[0], x[2]);
        return 1;
    }
    if (!(P > 0.0 && isfinite(P))) {
        char r[6][64];
        for (int i = 0; i < 5; i++) repr(x[i], r[i], sizeof r[i]);
        repr(P, r[5], sizeof r[5]);
        logf_(c, fmi2Error, "pressure_out_of_range", "%s: bellow pressure out of range at t = %.6g s: P = %s Pa "
              "(must be in (0, inf)); state = [%s, %s, %s, %s, %s]", c->name, t, r[5], r[0], r[1], r[2], r[3], r[4]);
        return 1;
    }
    for (int i = 0; i < 5; i++)
        if (!isfinite(x[i])) {
            char r[64];
            repr(x[i], r, sizeof r);
            logf_(c, fmi2Error, "non_finite_state", "%s: state %s = %s is not finite at t = %.6g s", c->name,
                  STATE_NAMES[i], r, t);
            return 1;
        }
    return 0;
}

/* plant.initial_state */
static int init(Instance *c)
{
    const Plant *p = &c->d.params;
    double L0 = p->z_as0 + p->z_s_init - p->z_u_init, P_eq = p->P_atm + p->m_s0 * p->g / p->A_as, P0;
    const char *mode = text(c, "pressure_init");
    if (strcmp(mode, "adiabatic") == 0) P0 = P_eq * pow(p->z_as0 / L0, p->kappa);
    else if (strcmp(mode, "equilibrium") == 0) P0 = P_eq;
    else P0 = p->P_init;
    double x0[5] = {p->z_s_init, p->zdot_s_init, p->z_u_init, p->zdot_u_init, P0};
    memcpy(c->d.x, x0, sizeof x0);
    return check_state(c, c->d.t, c->d.x);
}

static int advance(Instance *c, double t, double dt)
{
    const Plant *p = &c->d.params;
    double u[3] = {in(c, 0), in(c, 1), in(c, 2)}, x[5], fail_t, fail_x[5];
    memcpy(x, c->d.x, sizeof x);
    int status = plant_advance(p, t, x, dt, u, &fail_t, fail_x);
    if (status == 1) { /* a stage left the domain: plant.rhs names it */
        check_state(c, fail_t, fail_x);
        return 1;
    }
    if (status != 0) {
        logf_(c, fmi2Error, "state_out_of_domain", "%s: a step of %.9g s cannot be divided into sub-steps of "
              "at most max_internal_step", c->name, dt);
        return 1;
    }
    if (check_state(c, t + dt, x)) return 1;
    memcpy(c->d.x, x, sizeof x);
    return 0;
}

/* plant.outputs */
static int outputs(Instance *c, double t, double *out)
{
    const Plant *p = &c->d.params;
    const double *x = c->d.x;
    double z_s = x[0], v_s = x[1], z_u = x[2], v_u = x[3], P = x[4];
    double m_s = p->m_s0 + p->dm_s * sin(p->omega_m * t);
    double F_air = (P - p->P_atm) * p->A_as;
    double F_s = p->k_s * (z_s - z_u) + p->c_a * (v_s - v_u);
    double F_t = p->k_st * (z_u - in(c, 1)) + p->c_at * (v_u - in(c, 2));
    double a_s = (F_air - F_s) / m_s - p->g;
    double y[13] = {z_s, v_s, z_u, v_u, P, a_s, F_air / m_s, F_air, F_t, (z_s - z_u) / p->z_M,
                    F_t / ((m_s + p->m_u) * p->g), m_s, p->z_as0 + z_s - z_u};
    memcpy(out, y, sizeof y);
    return 0;
}

#elif defined(PNC_MODEL_ProportionalValve)
static int cross_checks(Instance *c, Instance *log)
{
    Problems ps = {{0}, 0};
    require(log, &ps, num(c, "P_s") > num(c, "P_atm"), "ValveParams.P_s = %s: the supply pressure must exceed "
            "P_atm = %s", num(c, "P_s"), num(c, "P_atm"));
    return ps.count;
}

static int init(Instance *c)
{
    c->d.x[0] = 0.0;
    return 0;
}

/* valve.advance_spool */
static int advance(Instance *c, double t, double dt)
{
    (void)t;
    const Valve *p = &c->d.params;
    double target = applied_voltage(in(c, 0), p);
    c->d.x[0] = p->tau == 0.0 ? target : target + (c->d.x[0] - target) * exp(-dt / p->tau);
    return 0;
}

/* valve.outputs */
static int outputs(Instance *c, double t, double *out)
{
    (void)t;
    const Valve *p = &c->d.params;
    double u = in(c, 0), v = p->tau == 0.0 ? applied_voltage(u, p) : c->d.x[0];
    out[0] = mass_flow(v, in(c, 1), p);
    out[1] = v;
    out[2] = dead_zone(u, p);
    return 0;
}

#elif defined(PNC_MODEL_RoadProfile)
static int cross_checks(Instance *c, Instance *log)
{
    Problems ps = {{0}, 0};
    require(log, &ps, num(c, "n_max") > num(c, "n_min"), "RoadParams.n_max = %s: must exceed n_min = %s",
            num(c, "n_max"), num(c, "n_min"));
    return ps.count;
}

/* road.Road.__init__: the ISO 8608 harmonics, drawn as numpy draws them (road_iso.c) */
static int init_derived(Instance *c)
{
    const Road *p = &c->d.params;
    free(c->road);
    c->road = NULL;
    if (strcmp(text(c, "kind"), "iso8608") != 0) return 0;
    int n = (int)p->n_harmonics;
    double gd0 = 16e-6 * pow(4.0, (double)(text(c, "iso_class")[0] - 'A')); /* road.ISO8608_GD0 */
    c->road = (double *)malloc(sizeof(double) * (size_t)(2 + 4 * n));
    if (!c->road) return 1;
    return pnc_road_iso_coefficients((unsigned long long)p->seed, n, p->n_min, p->n_max, gd0, p->speed,
                                     c->road) != 0;
}

static int init(Instance *c) { return init_derived(c); }

static int advance(Instance *c, double t, double dt)
{
    (void)c, (void)t, (void)dt; /* the profile is a function of time alone */
    return 0;
}

/* road.Road.__call__ */
static int outputs(Instance *c, double t, double *out)
{
    const Road *p = &c->d.params;
    const char *kind = text(c, "kind");
    out[0] = out[1] = 0.0;
    if (strcmp(kind, "sine") == 0) {
        double w = 2.0 * M_PI * p->frequency;
        out[0] = p->amplitude * sin(w * t);
        out[1] = p->amplitude * w * cos(w * t);
    } else if (strcmp(kind, "bump") == 0) {
        double s = p->speed * (t - p->bump_start);
        if (s <= 0.0 || s >= p->bump_length) return 0;
        double k = 2.0 * M_PI / p->bump_length;
        out[0] = 0.5 * p->bump_height * (1.0 - cos(k * s));
        out[1] = 0.5 * p->bump_height * k * p->speed * sin(k * s);
    } else if (strcmp(kind, "iso8608") == 0 && c->road) {
        pnc_road_iso(c->road, t, out);
    }
    return 0;
}

#elif defined(PNC_MODEL_AdaptiveFuzzyController)
static int cross_checks(Instance *c, Instance *log)
{
    Problems ps = {{0}, 0};
    require(log, &ps, num(c, "lambda_inf") < num(c, "lambda_0"), "ControllerGains.lambda_inf = %s: must be < "
            "lambda_0 = %s", num(c, "lambda_inf"), num(c, "lambda_0"));
    require(log, &ps, num(c, "a1") * num(c, "a2") > num(c, "a3"), "ControllerGains.a3 = %s: the observer (29) "
            "needs a1*a2 > a3 (Hurwitz A), a1*a2 = %s", num(c, "a3"), num(c, "a1") * num(c, "a2"));
    if (!(num(c, "guard_fraction") < 1.0)) {
        char r[64];
        repr(num(c, "guard_fraction"), r, sizeof r);
        problem(log, &ps, "ControllerGains.guard_fraction = %s: must be < 1", r);
    }
    return ps.count;
}

/* controller.core.measurement */
static void measurement(const Instance *c, double *y)
{
    const Gains *g = &c->d.params;
    for (int i = 0; i < 4; i++) y[i] = in(c, i);
    y[4] = g->x5_from_pressure != 0.0 ? (in(c, 5) - g->P_atm) * g->A_as / g->m_s0 : in(c, 4);
}

/* controller.core.init: variants.of(g).initial_state(y, t, g), counters at zero */
static void initial_state(Instance *c, const double *y, double t)
{
    const Gains *g = &c->d.params;
    double *x = c->d.x;
    memset(x, 0, sizeof c->d.x);
    if (c->d.variant == PROPOSED) { /* proposed.initial_state */
        Law L;
        x[0] = x[3] = y[0];
        x[48] = x[49] = x[50] = g->g3_nominal;
        proposed_law(&L, x, y[0], t, g);
        x[6] = L.alpha1;
        proposed_law(&L, x, y[0], t, g);
        x[8] = L.alpha2;
    } else if (c->d.variant == BACK_CFC) { /* baselines.cfc_initial_state */
        CfcLaw L;
        cfc_law(&L, x, y, g);
        x[0] = L.alpha1;
        cfc_law(&L, x, y, g);
        x[2] = L.alpha2;
    }
    c->d.n_violations = c->d.n_guard = 0;
    c->d.t_violations = c->d.t_guard = 0.0;
}

static int init(Instance *c)
{
    Gains *g = &c->d.params;
    const char *variant = text(c, "variant");
    c->d.variant = 0;
    for (int i = 0; CAT(PNC_CHOICES_, CAT(MODEL, _variant))[i]; i++)
        if (strcmp(CAT(PNC_CHOICES_, CAT(MODEL, _variant))[i], variant) == 0) c->d.variant = i;
    /* the ControllerGains properties, as controller/params.py computes them */
    g->g3_nominal = g->kappa * g->R * g->T * g->q_as / (g->m_s0 * g->z_as0);
    g->ppf_offset = 0.5 * log(g->tau_min / g->tau_max);
    g->x5_from_pressure = strcmp(text(c, "x5_source"), "pressure") == 0 ? 1.0 : 0.0;
    double y[5];
    c->d.stepped = 0;
    measurement(c, y);
    initial_state(c, y, c->d.t);
    return 0;
}

/* the FMU's _advance: controller.Stepper.advance, from the first measurement at the first step */
static int advance(Instance *c, double t, double dt)
{
    double y[5], x[MAX_STATES], h;
    long counts[2];
    measurement(c, y);
    if (!c->d.stepped) {
        initial_state(c, y, t);
        c->d.stepped = 1;
    }
    memcpy(x, c->d.x, sizeof x);
    if (pnc_controller_advance(c->d.variant, (const double *)&c->d.params, x, y, t, dt, counts, &h)) {
        logf_(c, fmi2Error, "controller_diverged", "%s: controller state became non-finite at t = %.9g s", c->name,
              t + dt);
        return 1;
    }
    memcpy(c->d.x, x, sizeof x);
    c->d.n_violations += counts[0];
    c->d.t_violations += counts[0] * h;
    c->d.n_guard += counts[1];
    c->d.t_guard += counts[1] * h;
    return 0;
}

/* the FMU's _outputs: controller.Stepper.outputs */
static int outputs(Instance *c, double t, double *out)
{
    double y[5];
    measurement(c, y);
    if (!c->d.stepped) initial_state(c, y, t);
    pnc_controller_outputs(c->d.variant, (const double *)&c->d.params, c->d.x, y, t, out);
    out[11] = (double)c->d.n_violations;
    out[12] = c->d.t_violations;
    out[13] = (double)c->d.n_guard;
    out[14] = c->d.t_guard;
    return 0;
}
#endif

/* ---- the generic part: slavebase.PneucosimSlave ---------------------------------------------------- */

static int validate(Instance *c, int quiet)
{
    Instance silent = *c;
    if (quiet) silent.cb.logger = NULL;
    int problems = check_fields(c, quiet);
    problems += cross_checks(c, quiet ? &silent : c);
    return problems;
}

/* outputs from the state and the inputs as set; before the end of initialization, from the parameters as set
 * so far (start values where they are invalid) */
static void refresh(Instance *c)
{
    if (!c->d.dirty) return;
    if (!c->d.ready) {
        Data keep = c->d;
        Instance silent = *c;
        silent.cb.logger = NULL;
        silent.road = NULL;
        if (validate(c, 1) == 0) {
            pack(&silent);
            if (init(&silent) == 0) outputs(&silent, silent.d.t, keep.out);
        }
        free(silent.road);
        c->d = keep; /* the dirty flag stays: the outputs follow every change until initialization ends */
        return;
    }
#ifndef PNC_NULL
    outputs(c, c->d.t, c->d.out);
#endif
    c->d.dirty = 0;
}

static Instance *as_instance(fmi2Component comp) { return (Instance *)comp; }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean on, size_t n, const fmi2String categories[])
{
    (void)n, (void)categories;
    as_instance(comp)->logging = on != fmi2False;
    return fmi2OK;
}

static void defaults(Instance *c)
{
    memset(&c->d, 0, sizeof c->d);
    for (int vr = 0; vr < NV; vr++) {
        c->d.value[vr] = VARS[vr].start;
        if (VARS[vr].start_string) snprintf(c->d.text[vr], STRLEN, "%s", VARS[vr].start_string);
    }
    c->d.dirty = 1;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging)
{
    (void)resources, (void)visible;
    if (type != fmi2CoSimulation || !cb) return NULL;
    Instance *c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->cb = *cb;
    snprintf(c->name, STRLEN, "%s", name ? name : "");
    c->logging = logging != fmi2False;
    if (!guid || strcmp(guid, PNC_GUID) != 0) {
        logf_(c, fmi2Error, "logStatusError", "%s: GUID %s does not match this FMU's %s", c->name, guid ? guid : "",
              PNC_GUID);
        free(c);
        return NULL;
    }
    defaults(c);
    logf_(c, fmi2OK, "logAll", "%s: native FMU (C kernels, no Python)", c->name);
    return c;
}

void fmi2FreeInstance(fmi2Component comp)
{
    Instance *c = as_instance(comp);
    if (!c) return;
    free(c->road);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean tol_defined, fmi2Real tol, fmi2Real start,
                               fmi2Boolean stop_defined, fmi2Real stop)
{
    (void)tol_defined, (void)tol, (void)stop_defined, (void)stop;
    as_instance(comp)->d.t = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    as_instance(comp)->d.phase = INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    Instance *c = as_instance(comp);
    if (validate(c, 0)) {
        c->d.phase = FAILED;
        return fmi2Error;
    }
    pack(c);
    if (init(c)) {
        c->d.phase = FAILED;
        return fmi2Error;
    }
    c->d.ready = 1;
    c->d.dirty = 1;
    c->d.phase = STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp)
{
    as_instance(comp)->d.phase = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp)
{
    Instance *c = as_instance(comp);
    free(c->road);
    c->road = NULL;
    defaults(c);
    return fmi2OK;
}

static fmi2Status bad_vr(Instance *c, fmi2ValueReference vr, const char *what)
{
    logf_(c, fmi2Error, "logStatusError", "%s: value reference %u is not a %s variable", c->name, (unsigned)vr, what);
    return fmi2Error;
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Real value[])
{
    Instance *c = as_instance(comp);
    int need = 0;
    for (size_t i = 0; i < n; i++) need |= vr[i] >= (fmi2ValueReference)OUT0 && vr[i] < (fmi2ValueReference)NV;
    if (need) refresh(c);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= (fmi2ValueReference)NV || VARS[vr[i]].type != PNC_REAL) return bad_vr(c, vr[i], "Real");
        value[i] = VARS[vr[i]].causality == PNC_OUTPUT ? c->d.out[vr[i] - OUT0] : c->d.value[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Integer value[])
{
    Instance *c = as_instance(comp);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= (fmi2ValueReference)NV || VARS[vr[i]].type != PNC_INTEGER) return bad_vr(c, vr[i], "Integer");
        value[i] = (fmi2Integer)c->d.value[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[])
{
    (void)value;
    return n ? bad_vr(as_instance(comp), vr[0], "Boolean") : fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t n, fmi2String value[])
{
    Instance *c = as_instance(comp);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= (fmi2ValueReference)NV || VARS[vr[i]].type != PNC_STRING) return bad_vr(c, vr[i], "String");
        value[i] = c->d.text[vr[i]];
    }
    return fmi2OK;
}

/* a parameter is fixed once initialization is over */
static fmi2Status settable(Instance *c, fmi2ValueReference vr)
{
    if (VARS[vr].causality == PNC_OUTPUT) {
        logf_(c, fmi2Error, "logStatusError", "%s: %s is an output and cannot be set", c->name, VARS[vr].name);
        return fmi2Error;
    }
    if (VARS[vr].causality == PNC_PARAMETER && c->d.ready) {
        logf_(c, fmi2Error, "logStatusError", "%s: parameter %s is fixed after initialization", c->name,
              VARS[vr].name);
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Real value[])
{
    Instance *c = as_instance(comp);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= (fmi2ValueReference)NV || VARS[vr[i]].type != PNC_REAL) return bad_vr(c, vr[i], "Real");
        if (settable(c, vr[i]) != fmi2OK) return fmi2Error;
        c->d.value[vr[i]] = value[i];
    }
    c->d.dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[])
{
    Instance *c = as_instance(comp);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= (fmi2ValueReference)NV || VARS[vr[i]].type != PNC_INTEGER) return bad_vr(c, vr[i], "Integer");
        if (settable(c, vr[i]) != fmi2OK) return fmi2Error;
        c->d.value[vr[i]] = (double)value[i];
    }
    c->d.dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[])
{
    (void)value;
    return n ? bad_vr(as_instance(comp), vr[0], "Boolean") : fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t n, const fmi2String value[])
{
    Instance *c = as_instance(comp);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= (fmi2ValueReference)NV || VARS[vr[i]].type != PNC_STRING) return bad_vr(c, vr[i], "String");
        if (settable(c, vr[i]) != fmi2OK) return fmi2Error;
        if (!value[i] || strlen(value[i]) >= STRLEN) {
            logf_(c, fmi2Error, "invalid_parameter", "%s: invalid parameter %s.%s: a string of %d characters at most",
                  c->name, OWNER, VARS[vr[i]].name, STRLEN - 1);
            return fmi2Error;
        }
        snprintf(c->d.text[vr[i]], STRLEN, "%s", value[i]);
    }
    c->d.dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real t, fmi2Real h, fmi2Boolean no_set_prior)
{
    (void)no_set_prior;
    Instance *c = as_instance(comp);
    if (c->d.phase != STEPPING) {
        logf_(c, fmi2Error, "logStatusError", "%s: fmi2DoStep outside step mode", c->name);
        return fmi2Error;
    }
    for (int i = 0; i < NIN; i++)
        if (!isfinite(in(c, i))) {
            char r[64];
            repr(in(c, i), r, sizeof r);
            logf_(c, fmi2Error, "non_finite_input", "%s: input %s = %s is not finite at t = %.9g s", c->name,
                  VARS[IN0 + i].name, r, t);
            return fmi2Discard;
        }
#ifndef PNC_NULL /* the FMI floor of benchmarks/bench_native.py: the same interfaces, nothing computed */
    if (advance(c, t, h)) return fmi2Discard;
#endif
    c->d.t = t + h;
    c->d.dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component comp)
{
    (void)comp;
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value)
{
    (void)comp, (void)s, (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value)
{
    if (s == fmi2LastSuccessfulTime) {
        *value = as_instance(comp)->d.t;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)comp, (void)s, (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value)
{
    (void)comp, (void)s, (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value)
{
    (void)comp, (void)s, (void)value;
    return fmi2Discard;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr, (void)n, (void)order, (void)value;
    logf_(as_instance(comp), fmi2Error, "logStatusError", "input derivatives are not supported "
          "(canInterpolateInputs = false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr, (void)n, (void)order, (void)value;
    logf_(as_instance(comp), fmi2Error, "logStatusError", "output derivatives are not provided "
          "(maxOutputDerivativeOrder = 0)");
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference unknown[], size_t nu,
                                        const fmi2ValueReference known[], size_t nk, const fmi2Real dv_known[],
                                        fmi2Real dv_unknown[])
{
    (void)unknown, (void)nu, (void)known, (void)nk, (void)dv_known, (void)dv_unknown;
    logf_(as_instance(comp), fmi2Error, "logStatusError", "directional derivatives are not provided");
    return fmi2Error;
}

/* ---- FMU state: a copy of Data (the road's coefficients are derived from it again) ------------------ */

static void rederive(Instance *c)
{
    free(c->road);
    c->road = NULL;
    if (c->d.ready) init_derived(c);
}

fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state)
{
    Instance *c = as_instance(comp);
    Data *d = *state ? (Data *)*state : (Data *)malloc(sizeof(Data));
    if (!d) return fmi2Error;
    *d = c->d;
    *state = d;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state)
{
    Instance *c = as_instance(comp);
    if (!state) return fmi2Error;
    c->d = *(const Data *)state;
    rederive(c);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state)
{
    (void)comp;
    if (state) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size)
{
    (void)comp, (void)state;
    *size = sizeof STATE_MAGIC + sizeof(Data);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte bytes[], size_t size)
{
    if (size < sizeof STATE_MAGIC + sizeof(Data) || !state) return fmi2Error;
    (void)comp;
    memcpy(bytes, STATE_MAGIC, sizeof STATE_MAGIC);
    memcpy(bytes + sizeof STATE_MAGIC, state, sizeof(Data));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state)
{
    Instance *c = as_instance(comp);
    if (size != sizeof STATE_MAGIC + sizeof(Data) || memcmp(bytes, STATE_MAGIC, sizeof STATE_MAGIC) != 0) {
        logf_(c, fmi2Error, "logStatusError", "%s: these bytes are not a state of this FMU", c->name);
        return fmi2Error;
    }
    Data *d = (Data *)malloc(sizeof(Data));
    if (!d) return fmi2Error;
    memcpy(d, bytes + sizeof STATE_MAGIC, sizeof(Data));
    *state = d;
    return fmi2OK;
}
