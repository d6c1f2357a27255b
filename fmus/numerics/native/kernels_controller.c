/* Part of pneucosim's model kernels: the controller's entry points: its right-hand side, advance, outputs and flags.
 * Included once by kernels.c, after layout.h and the C library's headers: not compiled alone. */

/* ---- controller/kernels.py PythonKernels ------------------------------------------------------------ */

static int n_states(int variant)
{
    return variant == PROPOSED ? N_PROPOSED : (variant == BACK_CFC ? N_CFC : (variant == LQR ? N_LQR : 0));
}

/* controller/endstop.py supervise: the command that reaches the valve, overridden near a stop (Python's
 * max(a, b) is b > a ? b : a and min(a, b) is b < a ? b : a, written out so that the bits are its bits) */
static double endstop(double u, const double *y, const Gains *g)
{
    if (g->endstop_bump > 0.0) {
        double r = y[3] - y[1];
        double p = (y[2] - y[0]) + g->endstop_horizon * (0.0 > r ? 0.0 : r);
        if (p > g->endstop_bump) {
            double v = (0.0 > u ? 0.0 : u) + g->endstop_gain * (p - g->endstop_bump);
            return g->valve_u_L < v ? g->valve_u_L : v;
        }
    }
    if (g->endstop_rebound > 0.0) {
        double r = y[1] - y[3];
        double p = (y[0] - y[2]) + g->endstop_horizon * (0.0 > r ? 0.0 : r);
        if (p > g->endstop_rebound) {
            double v = (0.0 < u ? 0.0 : u) - g->endstop_gain * (p - g->endstop_rebound);
            return -g->valve_u_L > v ? -g->valve_u_L : v;
        }
    }
    return u;
}

/* the variant's ODE right-hand side with y held; also its command u (after the end-stop supervisor) and the
 * event flags */
static void controller_rhs(int variant, double t, const double *x, const double *y, const Gains *g,
                           double *d, double *u, int *violated, int *guarded)
{
    *violated = *guarded = 0;
    if (variant == PROPOSED) {
        Law L;
        proposed_law(&L, x, y[0], t, g);
        proposed_derivatives(x, &L, g, d);
        *u = L.u;
        *violated = L.violated;
        *guarded = L.guarded;
    } else if (variant == BACK_CFC) {
        CfcLaw L;
        cfc_law(&L, x, y, g);
        cfc_derivatives(x, &L, g, d);
        *u = L.u;
    } else if (variant == BACKSTEPPING || variant == BACK_PPF) {
        *u = backstepping_law(y, t, g, variant == BACK_PPF, violated);
    } else if (variant == LQR) {
        *u = lqr_law(x, y, g);
        d[0] = y[0];
    } else {
        *u = 0.0;
    }
    *u = endstop(*u, y, g);
}

/* PythonKernels.advance: RK4 sub-steps of at most max_internal_step over dt, y held; the state in x is
 * replaced, counts[0] and counts[1] get the sub-steps that started with the PPF bound broken and the guard
 * active, and h_out the sub-step. Returns 1 if the state became non-finite. */
int pnc_controller_advance(int variant, const double *gp, double *x, const double *y, double t, double dt,
                           long *counts, double *h_out)
{
    const Gains *g = (const Gains *)gp;
    int n = substeps(dt, g->max_internal_step), nx = n_states(variant);
    if (n < 0) return 1;
    double h = dt / n, hh = 0.5 * h, h6 = h / 6.0;
    double k1[MAX_STATES], k2[MAX_STATES], k3[MAX_STATES], k4[MAX_STATES], xs[MAX_STATES], u;
    int violated, guarded, dummy;
    long nv = 0, ng = 0;
    for (int i = 0; i < n; i++) {
        double ti = t + i * h;
        if (nx == 0) {
            if (variant == BACKSTEPPING || variant == BACK_PPF) {
                backstepping_law(y, ti, g, variant == BACK_PPF, &violated);
                nv += violated;
            }
            continue;
        }
        controller_rhs(variant, ti, x, y, g, k1, &u, &violated, &guarded);
        if (variant == PROPOSED) {
            nv += violated;
            ng += guarded;
        }
        for (int j = 0; j < nx; j++) xs[j] = x[j] + hh * k1[j];
        controller_rhs(variant, ti + hh, xs, y, g, k2, &u, &dummy, &dummy);
        for (int j = 0; j < nx; j++) xs[j] = x[j] + hh * k2[j];
        controller_rhs(variant, ti + hh, xs, y, g, k3, &u, &dummy, &dummy);
        for (int j = 0; j < nx; j++) xs[j] = x[j] + h * k3[j];
        controller_rhs(variant, ti + h, xs, y, g, k4, &u, &dummy, &dummy);
        for (int j = 0; j < nx; j++) x[j] = x[j] + h6 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
    }
    counts[0] = nv;
    counts[1] = ng;
    *h_out = h;
    for (int j = 0; j < nx; j++)
        if (!isfinite(x[j])) return 1;
    return 0;
}

/* PythonKernels.continuous: (u, dx/dt) */
int pnc_controller_continuous(int variant, const double *gp, const double *x, const double *y, double t,
                              double *u, double *d)
{
    int violated, guarded;
    controller_rhs(variant, t, x, y, (const Gains *)gp, d, u, &violated, &guarded);
    return 0;
}

/* PythonKernels.outputs, its first 11 diagnostics: u, e1, ppf_lower, ppf_upper, xhat (3), norms (3), ghat */
int pnc_controller_outputs(int variant, const double *gp, const double *x, const double *y, double t,
                           double *out)
{
    const Gains *g = (const Gains *)gp;
    double lam[4];
    ppf_bound(t, g, lam);
    out[1] = y[0];
    out[2] = -g->tau_min * lam[0];
    out[3] = g->tau_max * lam[0];
    if (variant == PROPOSED) {
        Law L;
        proposed_law(&L, x, y[0], t, g);
        out[0] = endstop(L.u, y, g);
        out[4] = x[0];
        out[5] = x[1];
        out[6] = x[2];
        out[7] = sqrt(dot(x + 12, x + 12, 9));
        out[8] = sqrt(dot(x + 21, x + 21, 27));
        out[9] = sqrt(dot(x + 48, x + 48, 3));
        out[10] = L.ghat;
        return 0;
    }
    if (variant == BACK_CFC) {
        CfcLaw L;
        cfc_law(&L, x, y, g);
        out[0] = L.u;
    } else if (variant == BACKSTEPPING || variant == BACK_PPF) {
        int violated;
        out[0] = backstepping_law(y, t, g, variant == BACK_PPF, &violated);
    } else if (variant == LQR) {
        out[0] = lqr_law(x, y, g);
    } else {
        out[0] = 0.0;
    }
    out[0] = endstop(out[0], y, g);
    int passive = variant == PASSIVE;
    out[4] = passive ? 0.0 : y[0];
    out[5] = passive ? 0.0 : y[1];
    out[6] = passive ? 0.0 : y[4];
    out[7] = out[8] = out[9] = out[10] = 0.0;
    return 0;
}

/* PythonKernels.flags: whether the PPF bound (40) is broken and the theta_G guard active at one instant */
int pnc_controller_flags(int variant, const double *gp, const double *x, const double *y, double t, int *flags)
{
    double d[MAX_STATES], u;
    controller_rhs(variant, t, x, y, (const Gains *)gp, d, &u, flags, flags + 1);
    return 0;
}
