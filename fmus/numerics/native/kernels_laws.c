/* Part of pneucosim's model kernels: the controller's laws: sub-steps, PPF, fuzzy system, command filter, the proposed law, the baselines, the LQR.
 * Included once by kernels.c, after layout.h and the C library's headers: not compiled alone. */

/* ---- fmus/numerics/integrators.py ------------------------------------------------------------------------- */

/* -1 where the count is not a number or beyond what a step can take: the caller hands the step to Python */
static int substeps(double dt, double max_step)
{
    double n = ceil(dt / max_step - 1e-9);
    if (!(n < 1e9)) return -1;
    return n < 1.0 ? 1 : (int)n;
}

/* ---- controller/ppf.py ---------------------------------------------------------------------------- */

static void ppf_bound(double t, const Gains *g, double lam[4])
{
    double a = (g->lambda_0 - g->lambda_inf) * exp(-g->gamma * t);
    lam[0] = a + g->lambda_inf;
    lam[1] = -g->gamma * a;
    lam[2] = g->gamma * g->gamma * a;
    lam[3] = -g->gamma * g->gamma * g->gamma * a;
}

static double clamp_phi(double phi, const Gains *g, int *violated)
{
    double lo = -g->tau_min + g->ppf_margin, hi = g->tau_max - g->ppf_margin;
    if (phi < lo) { *violated = 1; return lo; }
    if (phi > hi) { *violated = 1; return hi; }
    *violated = 0;
    return phi;
}

static double ppf_transform(double phi, const Gains *g)
{
    return 0.5 * log((phi + g->tau_min) / (g->tau_max - phi));
}

static void dz_dphi(double phi, const Gains *g, double q[3])
{
    double a = 1.0 / (phi + g->tau_min), b = 1.0 / (g->tau_max - phi);
    q[0] = 0.5 * (a + b);
    q[1] = 0.5 * (b * b - a * a);
    q[2] = a * a * a + b * b * b;
}

/* ---- controller/fuzzy.py -------------------------------------------------------------------------- */

static void normalized(double x, double s, double n[3])
{
    double d0 = (x + s) / s, d1 = x / s, d2 = (x - s) / s;
    double q0 = d0 * d0, q1 = d1 * d1, q2 = d2 * d2;
    double m = q0; /* Python's min(): the first of the smallest, NaN kept as it is */
    if (q1 < m) m = q1;
    if (q2 < m) m = q2;
    double e0 = exp(m - q0), e1 = exp(m - q1), e2 = exp(m - q2);
    double total = e0 + e1 + e2;
    n[0] = e0 / total;
    n[1] = e1 / total;
    n[2] = e2 / total;
}

static double dot(const double *theta, const double *s, int n)
{
    double acc = 0.0;
    for (int i = 0; i < n; i++) acc += theta[i] * s[i];
    return acc;
}

/* ---- controller/command_filter.py ----------------------------------------------------------------- */

static void filter_rhs(double xi_1, double xi_2, double alpha, double o_m, const Gains *g, double *d)
{
    d[0] = g->rho_m * xi_2;
    d[1] = -2.0 * g->rho_m * o_m * xi_2 - g->rho_m * (xi_1 - alpha);
}

/* ---- controller/proposed.py ----------------------------------------------------------------------- */

typedef struct {
    double u, e1, lam, alpha1, alpha2, e2, e3, z2, z3, xt1, S2[9], S3[27], SG[3], f2, f3, ghat;
    int violated, guarded;
} Law;

static void proposed_law(Law *L, const double *x, double y1, double t, const Gains *g)
{
    double xh1 = x[0], xh2 = x[1], xh5 = x[2];
    double lam[4];
    ppf_bound(t, g, lam);
    double e1 = y1;
    double phi = clamp_phi(e1 / lam[0], g, &L->violated);
    double z1 = ppf_transform(phi, g) - g->ppf_offset;
    double q[3];
    dz_dphi(phi, g, q);
    double beta = q[0] / lam[0];
    double alpha1 = -g->k1 * z1 / beta + e1 * lam[1] / lam[0];

    double n1[3], n2[3], n5[3];
    normalized(xh1, g->s_x1, n1);
    normalized(xh2, g->s_x2, n2);
    normalized(xh5, g->s_x5, n5);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) L->S2[i * 3 + j] = n1[i] * n2[j];
    for (int ij = 0; ij < 9; ij++)
        for (int k = 0; k < 3; k++) L->S3[ij * 3 + k] = L->S2[ij] * n5[k];
    for (int i = 0; i < 3; i++) L->SG[i] = n1[i];
    double f2 = dot(x + 12, L->S2, 9);
    double f3 = dot(x + 21, L->S3, 27);
    double gG = dot(x + 48, n1, 3);
    double floor_ = g->guard_fraction * g->g3_nominal;
    L->guarded = gG < floor_;
    double ghat = L->guarded ? floor_ : gG;

    double xt1 = y1 - xh1;
    double x2c = x[6], x2c_dot = g->rho_m * x[7];
    double x3c = x[8], x3c_dot = g->rho_m * x[9];
    double e2 = xh2 - x2c;
    double alpha2 = -beta * z1 - f2 - g->k2 * e2 - g->a2 * xt1 + x2c_dot;
    double e3 = xh5 - x3c;
    L->u = (-f3 - g->a3 * xt1 + x3c_dot - g->k3 * e3 - e2) / ghat;
    L->e1 = e1;
    L->lam = lam[0];
    L->alpha1 = alpha1;
    L->alpha2 = alpha2;
    L->e2 = e2;
    L->e3 = e3;
    L->z2 = e2 - x[10];
    L->z3 = e3 - x[11];
    L->xt1 = xt1;
    L->f2 = f2;
    L->f3 = f3;
    L->ghat = ghat;
}

static void proposed_derivatives(const double *x, const Law *L, const Gains *g, double *d)
{
    const double *xh = x, *xhh = x + 3;
    double gu = L->ghat * L->u;
    /* observer (29) and serial-parallel model (35), controller/observer.py */
    d[0] = xh[1] + g->a1 * L->xt1;
    d[1] = xh[2] + L->f2 + g->a2 * L->xt1;
    d[2] = gu + L->f3 + g->a3 * L->xt1;
    d[3] = xh[1] + g->varpi1 * (xh[0] - xhh[0]);
    d[4] = xh[2] + L->f2 + g->varpi2 * (xh[1] - xhh[1]);
    d[5] = gu + L->f3 + g->varpi3 * (xh[2] - xhh[2]);
    filter_rhs(x[6], x[7], L->alpha1, g->o_m, g, d + 6);
    filter_rhs(x[8], x[9], L->alpha2, g->o_m, g, d + 8);
    double x3c = x[8];
    d[10] = -g->k2 * x[10] + x[11] + (x3c - L->alpha2);
    d[11] = -g->k3 * x[11] - x[10];
    double nu2 = xh[1] - xhh[1], nu3 = xh[2] - xhh[2];
    double c2 = L->z2 + nu2 / g->varsigma2;
    double c3 = L->z3 + nu3 / g->varsigma3;
    double cG = L->z3 * L->u;
    for (int i = 0; i < 9; i++) d[12 + i] = g->omega2 * (c2 * L->S2[i] - g->varsigma2 * x[12 + i]);
    for (int i = 0; i < 27; i++) d[21 + i] = g->omega3 * (c3 * L->S3[i] - g->varsigma3 * x[21 + i]);
    for (int i = 0; i < 3; i++) d[48 + i] = g->omegaG * (cG * L->SG[i] - g->varsigmaG * x[48 + i]);
}

/* ---- controller/baselines.py ---------------------------------------------------------------------- */

typedef struct { double f2, f3, g3, xdot2, xdot4; } Nominal;

static void nominal(const double *y, const Gains *g, Nominal *n)
{
    double x1 = y[0], x2 = y[1], x3 = y[2], x4 = y[3], x5 = y[4];
    double L = g->z_as0 + x1 - x3;
    double d = x1 - x3, dv = x2 - x4;
    n->f2 = (-g->k_s * d - g->c_a * dv) / g->m_s0 - g->g;
    n->f3 = -g->kappa * dv * x5 / L;
    n->g3 = g->kappa * g->R * g->T * g->q_as / (g->m_s0 * L);
    n->xdot4 = (g->k_s * d + g->c_a * dv - g->m_s0 * x5 + g->m_s0 * g->g - g->k_st * x3 - g->c_at * x4) / g->m_u;
    n->xdot2 = x5 + n->f2;
}

static double backstepping_law(const double *y, double t, const Gains *g, int use_ppf, int *violated)
{
    Nominal n;
    nominal(y, g, &n);
    double alpha1, alpha1d, alpha1dd, c1, c1d;
    *violated = 0;
    if (use_ppf) { /* _step1_ppf */
        double lam[4], q3[3];
        ppf_bound(t, g, lam);
        double phi = clamp_phi(y[0] / lam[0], g, violated);
        double q = ppf_transform(phi, g) - g->ppf_offset;
        dz_dphi(phi, g, q3);
        double q1 = q3[0], q2 = q3[1], qq3 = q3[2];
        double r = q / q1;
        double r1 = 1.0 - q * q2 / (q1 * q1);
        double r2 = -(q1 * q2 + q * qq3) / (q1 * q1) + 2.0 * q * q2 * q2 / (q1 * q1 * q1);
        double phid = (y[1] - phi * lam[1]) / lam[0];
        double phidd = (n.xdot2 - 2.0 * phid * lam[1] - phi * lam[2]) / lam[0];
        double k1 = g->k1;
        alpha1 = -k1 * lam[0] * r + phi * lam[1];
        alpha1d = -k1 * (lam[1] * r + lam[0] * r1 * phid) + phid * lam[1] + phi * lam[2];
        alpha1dd = (-k1 * (lam[2] * r + 2.0 * lam[1] * r1 * phid + lam[0] * (r2 * phid * phid + r1 * phidd))
                    + phidd * lam[1] + 2.0 * phid * lam[2] + phi * lam[3]);
        c1 = q1 * q / lam[0];
        c1d = (q2 * q + q1 * q1) * phid / lam[0] - q1 * q * lam[1] / (lam[0] * lam[0]);
    } else { /* _step1_plain */
        alpha1 = -g->k1 * y[0];
        alpha1d = -g->k1 * y[1];
        alpha1dd = -g->k1 * n.xdot2;
        c1 = y[0];
        c1d = y[1];
    }
    double e2 = y[1] - alpha1;
    double alpha2 = -c1 - n.f2 - g->k2 * e2 + alpha1d;
    double f2dot = (-g->k_s * (y[1] - y[3]) - g->c_a * (n.xdot2 - n.xdot4)) / g->m_s0;
    double alpha2d = -c1d - f2dot - g->k2 * (n.xdot2 - alpha1d) + alpha1dd;
    double e3 = y[4] - alpha2;
    return (-n.f3 - e2 - g->k3 * e3 + alpha2d) / n.g3;
}

typedef struct { double u, alpha1, alpha2, x2c, x3c; } CfcLaw;

static void cfc_law(CfcLaw *L, const double *x, const double *y, const Gains *g)
{
    Nominal n;
    nominal(y, g, &n);
    double e1 = y[0];
    L->alpha1 = -g->k1 * e1;
    L->x2c = x[0];
    double x2c_dot = g->rho_m * x[1];
    L->x3c = x[2];
    double x3c_dot = g->rho_m * x[3];
    double e2 = y[1] - L->x2c;
    double z1 = e1 - x[4], z2 = e2 - x[5];
    L->alpha2 = -z1 - n.f2 - g->k2 * e2 + x2c_dot;
    double e3 = y[4] - L->x3c;
    L->u = (-n.f3 - z2 - g->k3 * e3 + x3c_dot) / n.g3;
}

static void cfc_derivatives(const double *x, const CfcLaw *L, const Gains *g, double *d)
{
    filter_rhs(x[0], x[1], L->alpha1, g->o_m_cfc, g, d);
    filter_rhs(x[2], x[3], L->alpha2, g->o_m_cfc, g, d + 2);
    double mu1 = x[4], mu2 = x[5], mu3 = x[6];
    d[4] = -g->k1 * mu1 + mu2 + (L->x2c - L->alpha1);
    d[5] = -g->k2 * mu2 - mu1 + mu3 + (L->x3c - L->alpha2);
    d[6] = -g->k3 * mu3 - mu2;
}

/* ---- controller/lqr.py ---------------------------------------------------------------------------- */

static double lqr_sat(double w, double u_L) { return u_L * erf(sqrt(M_PI) * w / (2.0 * u_L)); }

static double lqr_sat_inverse(double v, double u_L)
{
    double c = sqrt(M_PI) / (2.0 * u_L), w = v;
    for (int i = 0; i < NEWTON; i++) {
        double cw = c * w;
        w = w - (u_L * erf(cw) - v) / exp(-(cw * cw));
    }
    return w;
}

static double lqr_valve_inverse(double v, const Gains *g)
{
    double u_L = g->valve_u_L, u, lim;
    if (v > 0.0) {
        lim = lqr_sat(g->valve_k_a * (u_L - g->valve_q_a), u_L);
        v = v < lim ? v : lim; /* Python's min(v, lim) */
        u = lqr_sat_inverse(v, u_L) / g->valve_k_a + g->valve_q_a;
    } else if (v < 0.0) {
        lim = -lqr_sat(g->valve_k_b * (u_L - g->valve_q_b), u_L);
        v = v > lim ? v : lim; /* max(v, lim) */
        u = lqr_sat_inverse(v, u_L) / g->valve_k_b - g->valve_q_b;
    } else {
        return 0.0;
    }
    u = u > -u_L ? u : -u_L; /* min(max(u, -u_L), u_L) */
    return u < u_L ? u : u_L;
}

static double lqr_law(const double *x, const double *y, const Gains *g)
{
    double v = g->lqr_k1 * y[0] + g->lqr_k2 * y[1] + g->lqr_k3 * y[2] + g->lqr_k4 * y[3]
               + g->lqr_k5 * (y[4] - g->g) + g->lqr_k6 * x[0];
    return lqr_valve_inverse(v, g);
}
