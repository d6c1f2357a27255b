/* Part of pneucosim's native FMUs: the generic part, slavebase.PneucosimSlave: an instance's life, from fmi2Instantiate to fmi2Reset.
 * Included once by fmu.c, after the kernels and model.h: not compiled alone. */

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
