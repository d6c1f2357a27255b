/* Part of pneucosim's native FMUs: the plant, the valve and the road, as their fmus/wrappers/..._fmu.py wrappers drive the
 * kernels (the controller: fmu_controller.c).
 * Included once by fmu.c, after the kernels and model.h: not compiled alone. */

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

#endif
