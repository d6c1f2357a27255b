/* Part of pneucosim's model kernels: the monolithic reference: the roads and scipy's DOP853 over the closed loop.
 * Included once by kernels.c, after layout.h and the C library's headers: not compiled alone. */

/* ---- the monolithic reference's integrator: scipy's DOP853, as solve_ivp drives it ----------------- */

/* scipy.integrate's DOP853 (its RungeKutta._step_impl, rk_step, _estimate_error_norm,
 * select_initial_step, _dense_output_impl and Dop853DenseOutput) and solve_ivp's t_eval loop, in C over
 * pnc_loop_rhs: the same tableau (passed in from scipy's dop853_coefficients), error norm, step-size
 * control and dense output. Its sums run left to right where numpy's dot may not (BLAS), so it agrees
 * with solve_ivp at rounding level, not bit for bit. */

enum { RK_STAGES = 12, RK_EXTENDED = 16, RK_POWER = 7, MAX_X = 64 };
enum { ROAD_FLAT = 0, ROAD_SINE = 1, ROAD_BUMP = 2, ROAD_CALLBACK = 3, ROAD_ISO = 4 };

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

/* stage s of the tableau over the step h from (t, y): K[s] = f(t + C[s] h, y + h sum_{i<s} A[s][i] K[i]), the
 * sum in index order; 1 if the rhs failed (rk_step's stages and the dense output's extra ones) */
static int stage(LoopCtx *c, const Tableau *tb, int n, double t, const double *y, double h, int s, double K[][MAX_X])
{
    double ys[MAX_X];
    for (int j = 0; j < n; j++) {
        double dy = 0.0;
        for (int i = 0; i < s; i++) dy += K[i][j] * tb->A[s * RK_EXTENDED + i];
        ys[j] = y[j] + dy * h;
    }
    return loop_f(c, n, t + tb->C[s] * h, ys, K[s]);
}

/* rk_step: y_new and K[0..12] (K[12] = f(t + h, y_new)); 1 if the rhs failed */
static int rk_step(LoopCtx *c, const Tableau *tb, int n, double t, const double *y, const double *f, double h,
                   double K[][MAX_X], double *y_new)
{
    for (int j = 0; j < n; j++) K[0][j] = f[j];
    for (int s = 1; s < RK_STAGES; s++) {
        if (stage(c, tb, n, t, y, h, s, K)) return 1;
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

/* scipy's select_initial_step (order 7): the first step's size into h_abs; 1 if the rhs failed */
static int initial_step(LoopCtx *c, int n, double t0, double tf, const double *y, const double *f, double rtol,
                        const double *atol, double max_step, double *h_abs)
{
    double scale[MAX_X], tmp[MAX_X], f1[MAX_X];
    double interval = fabs(tf - t0);
    for (int j = 0; j < n; j++) scale[j] = atol[j] + fabs(y[j]) * rtol;
    for (int j = 0; j < n; j++) tmp[j] = y[j] / scale[j];
    double d0 = rms_norm(tmp, n);
    for (int j = 0; j < n; j++) tmp[j] = f[j] / scale[j];
    double d1 = rms_norm(tmp, n), h0;
    h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    if (interval < h0) h0 = interval;
    for (int j = 0; j < n; j++) tmp[j] = y[j] + h0 * f[j];
    if (loop_f(c, n, t0 + h0, tmp, f1)) return 1;
    for (int j = 0; j < n; j++) tmp[j] = (f1[j] - f[j]) / scale[j];
    double d2 = rms_norm(tmp, n) / h0, h1;
    if (d1 <= 1e-15 && d2 <= 1e-15) h1 = fmax(1e-6, h0 * 1e-3);
    else h1 = pow(0.01 / fmax(d1, d2), 1.0 / 8.0);
    *h_abs = 100 * h0;
    if (h1 < *h_abs) *h_abs = h1;
    if (interval < *h_abs) *h_abs = interval;
    if (max_step < *h_abs) *h_abs = max_step;
    if (interval == 0.0) *h_abs = 0.0;
    return 0;
}

/* RungeKutta.step's loop of tries from t: the accepted step h to t_new, with y_new and K, and the next size in
 * h_abs. Returns 0, 1 if the rhs failed, 2 if the step size became too small. */
static int accepted_step(LoopCtx *c, const Tableau *tb, int n, double t, double tf, const double *y,
                         const double *f, double rtol, const double *atol, double max_step, double *h_abs,
                         double *h_out, double *t_new_out, double K[][MAX_X], double *y_new)
{
    static const double SAFETY = 0.9, MIN_FACTOR = 0.2, MAX_FACTOR = 10.0, EXPONENT = -1.0 / 8.0;
    double scale[MAX_X];
    double min_step = 10 * fabs(nextafter(t, INFINITY) - t), h = 0.0, t_new = t, ha = *h_abs;
    if (ha > max_step) ha = max_step;
    else if (ha < min_step) ha = min_step;
    int rejected = 0;
    for (;;) {
        if (ha < min_step) return 2;
        h = ha;
        t_new = t + h;
        if (t_new - tf > 0) t_new = tf;
        h = t_new - t;
        ha = fabs(h);
        if (rk_step(c, tb, n, t, y, f, h, K, y_new)) return 1;
        for (int j = 0; j < n; j++) scale[j] = atol[j] + fmax(fabs(y[j]), fabs(y_new[j])) * rtol;
        double err = error_norm(tb, n, K, h, scale);
        if (err < 1) {
            double factor = err == 0 ? MAX_FACTOR : fmin(MAX_FACTOR, SAFETY * pow(err, EXPONENT));
            if (rejected) factor = fmin(1, factor);
            ha *= factor;
            break;
        }
        ha *= fmax(MIN_FACTOR, SAFETY * pow(err, EXPONENT));
        rejected = 1;
    }
    *h_abs = ha;
    *h_out = h;
    *t_new_out = t_new;
    return 0;
}

/* _dense_output_impl over the step h from t_old to t, then Dop853DenseOutput at t_eval[i_from..i_to): those
 * rows of y_eval. 1 if the rhs failed. */
static int dense_output(LoopCtx *c, const Tableau *tb, int n, double t_old, double t, double h,
                        const double *y_old, const double *y, const double *f, double K[][MAX_X],
                        const double *t_eval, int i_from, int i_to, double *y_eval)
{
    double F[RK_POWER][MAX_X];
    for (int s = RK_STAGES + 1; s < RK_EXTENDED; s++) {
        if (stage(c, tb, n, t_old, y_old, h, s, K)) return 1;
    }
    for (int j = 0; j < n; j++) {
        double delta = y[j] - y_old[j];
        F[0][j] = delta;
        F[1][j] = h * K[0][j] - delta;
        F[2][j] = 2 * delta - h * (f[j] + K[0][j]);
        for (int k = 0; k < 4; k++) {
            double acc = 0.0;
            for (int s = 0; s < RK_EXTENDED; s++) acc += tb->D[k * RK_EXTENDED + s] * K[s][j];
            F[3 + k][j] = h * acc;
        }
    }
    double span = t - t_old;
    for (int i_eval = i_from; i_eval < i_to; i_eval++) {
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
    return 0;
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
    double K[RK_EXTENDED][MAX_X], y[MAX_X], f[MAX_X], y_new[MAX_X], y_old[MAX_X];
    int status = 0, i_eval = 0;
    long steps = 0;
    double t = t0, h_abs;
    for (int j = 0; j < n; j++) y[j] = y0[j];
    if (loop_f(&c, n, t, y, f) || initial_step(&c, n, t0, tf, y, f, rtol, atol, max_step, &h_abs)) goto failed;

    while (t != tf) {
        double h, t_new;
        status = accepted_step(&c, &tb, n, t, tf, y, f, rtol, atol, max_step, &h_abs, &h, &t_new, K, y_new);
        if (status == 1) goto failed;
        if (status == 2) goto done;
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
        if (i_new > i_eval) {
            if (dense_output(&c, &tb, n, t_old, t, h, y_old, y, f, K, t_eval, i_eval, i_new, y_eval)) goto failed;
            i_eval = i_new;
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
