/* Part of pneucosim's model kernels: the plant, the valve, the closed loop's right-hand side and the ISO 8608 road's sum.
 * Included once by kernels.c, after layout.h and the C library's headers: not compiled alone. */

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

/* ---- fmus/models/road.py ------------------------------------------------------------------------ */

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
