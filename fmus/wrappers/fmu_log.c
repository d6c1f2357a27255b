/* Part of pneucosim's native FMUs: logging and the messages of fmus/numerics/validation.py.
 * Included once by fmu.c, after the kernels and model.h: not compiled alone. */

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
