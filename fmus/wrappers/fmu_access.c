/* Part of pneucosim's native FMUs: the generic part: values got and set, fmi2DoStep, statuses, and the FMU state.
 * Included once by fmu.c, after the kernels and model.h: not compiled alone. */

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
