/* Part of pneucosim's native FMUs: the controller model, as fmus/wrappers/adaptive_fuzzy_controller_fmu.py drives
 * the kernels. Included once by fmu.c, after fmu_models.c: not compiled alone. */

#if defined(PNC_MODEL_AdaptiveFuzzyController)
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
