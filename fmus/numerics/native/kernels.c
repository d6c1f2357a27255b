/* pneucosim's model kernels in C: the same arithmetic as the Python modules, operation for operation.
 *
 * The Python modules (fmus/models/plant.py, fmus/models/valve.py, the controller package, fmus/numerics/integrators.py) are the
 * specification; every function here names the one it mirrors. To give the same bits, every expression
 * keeps the Python one's order of operations and its parenthesisation, and the library is compiled with
 * -ffp-contract=off (no fused multiply-add) and without -ffast-math (no reassociation). exp, log, sin, erf
 * and sqrt are the C library's, which CPython's math module calls too.
 *
 * Parameters arrive as flat arrays of doubles in the order of the Python dataclass fields: the structs are
 * generated from the dataclasses into layout.h (fmus/wrappers/layout.py), and the loader in __init__.py checks the
 * sizes against pnc_*_size(). Every function returns 0 on success; a nonzero code
 * asks the caller to redo the step in Python, which raises the exception with its full message.
 */
#include <math.h>
#include <stddef.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846 /* the double of Python's math.pi */
#endif

/* ---- parameters ---------------------------------------------------------------------------------- */

#include "layout.h" /* the parameter structs and variant codes, generated from the Python dataclasses */

int pnc_gains_size(void) { return (int)(sizeof(Gains) / sizeof(double)); }
int pnc_plant_size(void) { return (int)(sizeof(Plant) / sizeof(double)); }
int pnc_valve_size(void) { return (int)(sizeof(Valve) / sizeof(double)); }

enum { NEWTON = 12 }; /* controller/lqr.py NEWTON */
enum { N_PROPOSED = 51, N_CFC = 7, N_LQR = 1, MAX_STATES = 51 };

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

/* ---- controller/kernels.py PythonKernels ------------------------------------------------------------ */

static int n_states(int variant)
{
    return variant == PROPOSED ? N_PROPOSED : (variant == BACK_CFC ? N_CFC : (variant == LQR ? N_LQR : 0));
}

/* the variant's ODE right-hand side with y held; also its command u and the event flags */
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
        out[0] = L.u;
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

/* ---- fmus/models/plant.py -------------------------------------------------------------------------------- */

/* plant.rhs; returns 1 where the Python one raises (bellow collapsed) */
static int plant_rhs(double t, const double *x, const double *u, const Plant *p, double *d)
{
    double z_s = x[0], v_s = x[1], z_u = x[2], v_u = x[3], P = x[4];
    double mdot = u[0], z_r = u[1], zdot_r = u[2];
    double L = p->z_as0 + z_s - z_u;
    if (!(L > 0.0)) return 1;
    double m_s = p->m_s0 + p->dm_s * sin(p->omega_m * t);
    double dv = v_s - v_u;
    double F_air = (P - p->P_atm) * p->A_as;
    double F_s = p->k_s * (z_s - z_u) + p->c_a * dv;
    double F_t = p->k_st * (z_u - z_r) + p->c_at * (v_u - zdot_r);
    d[0] = v_s;
    d[1] = (F_air - F_s) / m_s - p->g;
    d[2] = v_u;
    d[3] = (F_s - F_air - F_t + p->m_s0 * p->g) / p->m_u;
    d[4] = p->kappa * (p->R * p->T * mdot - P * p->A_as * dv) / (p->A_as * L);
    return 0;
}

/* integrators.rk4 of plant.rhs over dt in substeps(dt, max_internal_step) steps; x replaced. Where a stage
 * fails (1: the bellow collapsed; 2: the step cannot be divided), fail_t and fail_x (when not NULL) get the
 * stage's time and state, which plant.rhs names in its message. */
static int plant_advance(const Plant *p, double t, double *x, double dt, const double *u, double *fail_t,
                         double *fail_x)
{
    int n = substeps(dt, p->max_internal_step);
    if (n < 0) return 2;
    double h = dt / n, hh = 0.5 * h, h6 = h / 6.0;
    double k1[5], k2[5], k3[5], k4[5], xs[5];
    const double *stage = x;
    double ts = t;
    for (int i = 0; i < n; i++) {
        double ti = t + i * h;
        stage = x, ts = ti;
        if (plant_rhs(ti, x, u, p, k1)) goto failed;
        for (int j = 0; j < 5; j++) xs[j] = x[j] + hh * k1[j];
        stage = xs, ts = ti + hh;
        if (plant_rhs(ti + hh, xs, u, p, k2)) goto failed;
        for (int j = 0; j < 5; j++) xs[j] = x[j] + hh * k2[j];
        if (plant_rhs(ti + hh, xs, u, p, k3)) goto failed;
        for (int j = 0; j < 5; j++) xs[j] = x[j] + h * k3[j];
        ts = ti + h;
        if (plant_rhs(ti + h, xs, u, p, k4)) goto failed;
        for (int j = 0; j < 5; j++) x[j] = x[j] + h6 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
    }
    return 0;
failed:
    if (fail_t) *fail_t = ts;
    if (fail_x)
        for (int j = 0; j < 5; j++) fail_x[j] = stage[j];
    return 1;
}

/* plant.PythonPlant.advance, its check_state left to the caller */
int pnc_plant_advance(const double *pp, double t, double *x, double dt, const double *u)
{
    return plant_advance((const Plant *)pp, t, x, dt, u, NULL, NULL) != 0;
}

/* ---- fmus/models/valve.py -------------------------------------------------------------------------------- */

/* valve.dead_zone, eq. (6) */
static double dead_zone(double u, const Valve *p)
{
    if (u >= p->q_a) return p->k_a * (u - p->q_a);
    if (u <= -p->q_b) return p->k_b * (u + p->q_b);
    return 0.0;
}

/* valve.applied_voltage: sat(DZ(u)), eq. (2) and (6) */
static double applied_voltage(double u, const Valve *p)
{
    return p->u_L * erf(sqrt(M_PI) * dead_zone(u, p) / (2.0 * p->u_L));
}

static double mass_flow(double v, double P, const Valve *p)
{
    double s;
    if (v > 0.0) s = (p->P_s - P) / p->dP_fade;
    else if (v < 0.0) s = (P - p->P_atm) / p->dP_fade;
    else return 0.0 * p->q_as * v;
    double factor = s <= 0.0 ? 0.0 : (s >= 1.0 ? 1.0 : s);
    return factor * p->q_as * v;
}

/* ---- orchestrator/studies/closed_loop.py ClosedLoop.python_rhs -------------------------------------- */

/* dX/dt of X = [plant (5) | spool (1) | controller ODE] with the road (z_r, zdot_r) at t; 1 where the
 * plant's right-hand side raises */
int pnc_loop_rhs(int variant, const double *pp, const double *vp, const double *gp, double t, const double *X,
                 double z_r, double zdot_r, double *dX)
{
    const Plant *p = (const Plant *)pp;
    const Valve *v = (const Valve *)vp;
    const double *xp = X, *xc = X + 6;
    const Gains *g = (const Gains *)gp;
    double x5;
    if (g->x5_from_pressure != 0.0) { /* controller.core.measurement */
        x5 = (xp[4] - g->P_atm) * g->A_as / g->m_s0;
    } else {
        double m_s = p->m_s0 + p->dm_s * sin(p->omega_m * t);
        x5 = (xp[4] - p->P_atm) * p->A_as / m_s;
    }
    double y[5] = {xp[0], xp[1], xp[2], xp[3], x5};
    double u;
    int violated, guarded;
    controller_rhs(variant, t, xc, y, g, dX + 6, &u, &violated, &guarded);
    double mdot, dspool;
    if (v->tau == 0.0) {
        mdot = mass_flow(applied_voltage(u, v), xp[4], v);
        dspool = 0.0;
    } else {
        mdot = mass_flow(X[5], xp[4], v);
        dspool = (applied_voltage(u, v) - X[5]) / v->tau;
    }
    double in[3] = {mdot, z_r, zdot_r};
    if (plant_rhs(t, xp, in, p, dX)) return 1;
    dX[5] = dspool;
    return 0;
}

/* ---- the monolithic reference's integrator: scipy's DOP853, as solve_ivp drives it ----------------- */

/* scipy.integrate's DOP853 (its RungeKutta._step_impl, rk_step, _estimate_error_norm,
 * select_initial_step, _dense_output_impl and Dop853DenseOutput) and solve_ivp's t_eval loop, in C over
 * pnc_loop_rhs: the same tableau (passed in from scipy's dop853_coefficients), error norm, step-size
 * control and dense output. Its sums run left to right where numpy's dot may not (BLAS), so it agrees
 * with solve_ivp at rounding level, not bit for bit. */

enum { RK_STAGES = 12, RK_EXTENDED = 16, RK_POWER = 7, MAX_X = 64 };
enum { ROAD_FLAT = 0, ROAD_SINE = 1, ROAD_BUMP = 2, ROAD_CALLBACK = 3, ROAD_ISO = 4 };

/* fmus/models/road.py _iso_sum, with cos and with sin: an ISO 8608 road at t from its packed coefficients
 * [n, offset, amp[n], amp*omega[n], omega[n], phase[n]]. Each sum runs in index order, one term at a
 * time, as the Python loops do: no reduction whose order a compiler or a CPU could choose. The two sums
 * are separate loops so that cos and sin are the C library's cos and sin, as Python's math module calls. */
int pnc_road_iso(const double *packed, double t, double *z)
{
    int n = (int)packed[0];
    const double *amp = packed + 2, *amp_omega = amp + n, *omega = amp_omega + n, *phase = omega + n;
    double s = 0.0;
    for (int i = 0; i < n; i++) {
        s += amp[i] * cos(omega[i] * t + phase[i]);
    }
    double sd = 0.0;
    for (int i = 0; i < n; i++) {
        sd += amp_omega[i] * sin(omega[i] * t + phase[i]);
    }
    z[0] = s - packed[1];
    z[1] = -sd;
    return 0;
}

typedef void (*road_callback)(double t, double *z);
typedef int (*poll_callback)(void);

typedef struct {
    int variant;
    const double *pp, *vp, *gp;
    int road_kind;
    const double *road; /* amplitude, frequency, bump_height, bump_length, bump_start, speed; or ISO packed */
    road_callback road_cb;
    long nfev;
    double fail_t, fail_x[MAX_X];
    int failed;
} LoopCtx;

/* fmus/models/road.py Road.__call__: the analytic profiles, and ISO 8608 roads from their packed coefficients */
static void road_at(const LoopCtx *c, double t, double *z)
{
    const double *r = c->road;
    if (c->road_kind == ROAD_SINE) {
        double w = 2.0 * M_PI * r[1];
        z[0] = r[0] * sin(w * t);
        z[1] = r[0] * w * cos(w * t);
    } else if (c->road_kind == ROAD_BUMP) {
        double s = r[5] * (t - r[4]);
        if (s <= 0.0 || s >= r[3]) {
            z[0] = z[1] = 0.0;
            return;
        }
        double k = 2.0 * M_PI / r[3];
        z[0] = 0.5 * r[2] * (1.0 - cos(k * s));
        z[1] = 0.5 * r[2] * k * r[5] * sin(k * s);
    } else if (c->road_kind == ROAD_ISO) {
        pnc_road_iso(r, t, z);
    } else if (c->road_kind == ROAD_CALLBACK) {
        c->road_cb(t, z);
    } else {
        z[0] = z[1] = 0.0;
    }
}

static int loop_f(LoopCtx *c, int n, double t, const double *x, double *d)
{
    double z[2];
    c->nfev++;
    road_at(c, t, z);
    if (pnc_loop_rhs(c->variant, c->pp, c->vp, c->gp, t, x, z[0], z[1], d)) {
        c->failed = 1;
        c->fail_t = t;
        for (int j = 0; j < n; j++) c->fail_x[j] = x[j];
        return 1;
    }
    return 0;
}

static double rms_norm(const double *x, int n)
{
    double s = 0.0;
    for (int j = 0; j < n; j++) s += x[j] * x[j];
    return sqrt(s) / sqrt((double)n);
}

/* coef: A (16 x 16, row-major), B (12), C (16), E3 (13), E5 (13), D (4 x 16) */
typedef struct { const double *A, *B, *C, *E3, *E5, *D; } Tableau;

/* rk_step: y_new and K[0..12] (K[12] = f(t + h, y_new)); 1 if the rhs failed */
static int rk_step(LoopCtx *c, const Tableau *tb, int n, double t, const double *y, const double *f, double h,
                   double K[][MAX_X], double *y_new)
{
    double ys[MAX_X];
    for (int j = 0; j < n; j++) K[0][j] = f[j];
    for (int s = 1; s < RK_STAGES; s++) {
        for (int j = 0; j < n; j++) {
            double dy = 0.0;
            for (int i = 0; i < s; i++) dy += K[i][j] * tb->A[s * RK_EXTENDED + i];
            ys[j] = y[j] + dy * h;
        }
        if (loop_f(c, n, t + tb->C[s] * h, ys, K[s])) return 1;
    }
    for (int j = 0; j < n; j++) {
        double acc = 0.0;
        for (int i = 0; i < RK_STAGES; i++) acc += K[i][j] * tb->B[i];
        y_new[j] = y[j] + h * acc;
    }
    return loop_f(c, n, t + h, y_new, K[RK_STAGES]);
}

static double error_norm(const Tableau *tb, int n, double K[][MAX_X], double h, const double *scale)
{
    double e5[MAX_X], e3[MAX_X];
    for (int j = 0; j < n; j++) {
        double a5 = 0.0, a3 = 0.0;
        for (int i = 0; i <= RK_STAGES; i++) {
            a5 += K[i][j] * tb->E5[i];
            a3 += K[i][j] * tb->E3[i];
        }
        e5[j] = a5 / scale[j];
        e3[j] = a3 / scale[j];
    }
    double q5 = 0.0, q3 = 0.0;
    for (int j = 0; j < n; j++) {
        q5 += e5[j] * e5[j];
        q3 += e3[j] * e3[j];
    }
    double n5 = sqrt(q5), n3 = sqrt(q3); /* np.linalg.norm(err)**2 */
    double s5 = n5 * n5, s3 = n3 * n3;
    if (s5 == 0.0 && s3 == 0.0) return 0.0;
    double denom = s5 + 0.01 * s3;
    return fabs(h) * s5 / sqrt(denom * n);
}

/* integrate X' = loop(t, X) from t0 to tf; write X at each of the n_eval sorted times t_eval into y_eval
 * (row-major). info: [0] rhs calls, [1] accepted steps, [2] rows written, [3] failure time.
 * Returns 0 finished, 1 the rhs failed (the state is in fail_x: the caller redoes that call in Python),
 * 2 step size too small, 3 stopped by poll. */
int pnc_reference_dop853(int variant, const double *pp, const double *vp, const double *gp, int road_kind,
                         const double *road, road_callback road_cb, const double *coef, int n, double t0,
                         double tf, const double *y0, double rtol, const double *atol, double max_step,
                         int n_eval, const double *t_eval, double *y_eval, double *info, double *fail_x,
                         poll_callback poll)
{
    if (n > MAX_X || n < 1) return 2;
    LoopCtx c = {variant, pp, vp, gp, road_kind, road, road_cb, 0, 0.0, {0.0}, 0};
    Tableau tb = {coef, coef + 256, coef + 268, coef + 284, coef + 297, coef + 310};
    static const double SAFETY = 0.9, MIN_FACTOR = 0.2, MAX_FACTOR = 10.0, EXPONENT = -1.0 / 8.0;
    double K[RK_EXTENDED][MAX_X], y[MAX_X], f[MAX_X], y_new[MAX_X], y_old[MAX_X], scale[MAX_X], tmp[MAX_X];
    double F[RK_POWER][MAX_X];
    int status = 0, i_eval = 0;
    long steps = 0;
    double t = t0, h_abs;
    for (int j = 0; j < n; j++) y[j] = y0[j];
    if (loop_f(&c, n, t, y, f)) goto failed;

    { /* select_initial_step (order 7) */
        double interval = fabs(tf - t0);
        for (int j = 0; j < n; j++) scale[j] = atol[j] + fabs(y[j]) * rtol;
        for (int j = 0; j < n; j++) tmp[j] = y[j] / scale[j];
        double d0 = rms_norm(tmp, n);
        for (int j = 0; j < n; j++) tmp[j] = f[j] / scale[j];
        double d1 = rms_norm(tmp, n), h0;
        h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
        if (interval < h0) h0 = interval;
        for (int j = 0; j < n; j++) tmp[j] = y[j] + h0 * f[j];
        double f1[MAX_X];
        if (loop_f(&c, n, t0 + h0, tmp, f1)) goto failed;
        for (int j = 0; j < n; j++) tmp[j] = (f1[j] - f[j]) / scale[j];
        double d2 = rms_norm(tmp, n) / h0, h1;
        if (d1 <= 1e-15 && d2 <= 1e-15) h1 = fmax(1e-6, h0 * 1e-3);
        else h1 = pow(0.01 / fmax(d1, d2), 1.0 / 8.0);
        h_abs = 100 * h0;
        if (h1 < h_abs) h_abs = h1;
        if (interval < h_abs) h_abs = interval;
        if (max_step < h_abs) h_abs = max_step;
        if (interval == 0.0) h_abs = 0.0;
    }

    while (t != tf) {
        double min_step = 10 * fabs(nextafter(t, INFINITY) - t), h = 0.0, t_new = t;
        if (h_abs > max_step) h_abs = max_step;
        else if (h_abs < min_step) h_abs = min_step;
        int accepted = 0, rejected = 0;
        while (!accepted) {
            if (h_abs < min_step) {
                status = 2;
                goto done;
            }
            h = h_abs;
            t_new = t + h;
            if (t_new - tf > 0) t_new = tf;
            h = t_new - t;
            h_abs = fabs(h);
            if (rk_step(&c, &tb, n, t, y, f, h, K, y_new)) goto failed;
            for (int j = 0; j < n; j++) scale[j] = atol[j] + fmax(fabs(y[j]), fabs(y_new[j])) * rtol;
            double err = error_norm(&tb, n, K, h, scale);
            if (err < 1) {
                double factor = err == 0 ? MAX_FACTOR : fmin(MAX_FACTOR, SAFETY * pow(err, EXPONENT));
                if (rejected) factor = fmin(1, factor);
                h_abs *= factor;
                accepted = 1;
            } else {
                h_abs *= fmax(MIN_FACTOR, SAFETY * pow(err, EXPONENT));
                rejected = 1;
            }
        }
        double t_old = t;
        for (int j = 0; j < n; j++) {
            y_old[j] = y[j];
            y[j] = y_new[j];
            f[j] = K[RK_STAGES][j];
        }
        t = t_new;
        steps++;

        int i_new = i_eval;
        while (i_new < n_eval && t_eval[i_new] <= t) i_new++;
        if (i_new > i_eval) { /* _dense_output_impl, then Dop853DenseOutput at each point */
            for (int s = RK_STAGES + 1; s < RK_EXTENDED; s++) {
                for (int j = 0; j < n; j++) {
                    double dy = 0.0;
                    for (int i = 0; i < s; i++) dy += K[i][j] * tb.A[s * RK_EXTENDED + i];
                    tmp[j] = y_old[j] + dy * h;
                }
                if (loop_f(&c, n, t_old + tb.C[s] * h, tmp, K[s])) goto failed;
            }
            for (int j = 0; j < n; j++) {
                double delta = y[j] - y_old[j];
                F[0][j] = delta;
                F[1][j] = h * K[0][j] - delta;
                F[2][j] = 2 * delta - h * (f[j] + K[0][j]);
                for (int k = 0; k < 4; k++) {
                    double acc = 0.0;
                    for (int s = 0; s < RK_EXTENDED; s++) acc += tb.D[k * RK_EXTENDED + s] * K[s][j];
                    F[3 + k][j] = h * acc;
                }
            }
            double span = t - t_old;
            for (; i_eval < i_new; i_eval++) {
                double x = (t_eval[i_eval] - t_old) / span;
                double *out = y_eval + (long)i_eval * n;
                for (int j = 0; j < n; j++) {
                    double v = 0.0;
                    for (int i = 0; i < RK_POWER; i++) {
                        v += F[RK_POWER - 1 - i][j];
                        v *= (i % 2 == 0) ? x : 1 - x;
                    }
                    out[j] = v + y_old[j];
                }
            }
        }
        if (t - tf >= 0) break;
        if (poll && (steps & 63) == 0 && poll()) {
            status = 3;
            goto done;
        }
    }
    goto done;
failed:
    status = 1;
    info[3] = c.fail_t;
    for (int j = 0; j < n; j++) fail_x[j] = c.fail_x[j];
done:
    info[0] = (double)c.nfev;
    info[1] = (double)steps;
    info[2] = (double)i_eval;
    return status;
}
