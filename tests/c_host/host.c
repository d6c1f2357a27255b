/* A minimal non-Python FMI 2.0 host: loads the controller FMU's shared library with dlopen, steps it with a
 * measured body displacement read from stdin, and prints the command. It knows nothing of Python: the FMU
 * brings its interpreter (libpython must be loadable with global symbols, see the README).
 *
 *   host <binary.so> <resources-uri> <guid> <vr z_s> <vr u> <step> < input  (one z_s per line)
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef int fmi2Status;
typedef const char *fmi2String;
typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env; (void)category;
    if (status > 1) fprintf(stderr, "[%s] status %d: %s\n", name, status, message);
}

typedef fmi2Component (*Instantiate)(fmi2String, int, fmi2String, fmi2String, const fmi2CallbackFunctions *,
                                     fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*Setup)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean, fmi2Real);
typedef fmi2Status (*Mode)(fmi2Component);
typedef fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference *, size_t, const fmi2Real *);
typedef fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef void (*Free)(fmi2Component);

static void *lib;
static void *load(const char *name) {
    void *f = dlsym(lib, name);
    if (!f) { fprintf(stderr, "no %s\n", name); _exit(3); }
    return f;
}

#define CHECK(call) do { fmi2Status s_ = (call); if (s_ > 1) { fprintf(stderr, "%s failed: %d\n", #call, s_); _exit(4); } } while (0)

int main(int argc, char **argv) {
    if (argc != 7) { fprintf(stderr, "usage: host lib uri guid vr_z vr_u step\n"); return 2; }
    lib = dlopen(argv[1], RTLD_NOW | RTLD_GLOBAL);
    if (!lib) { fprintf(stderr, "dlopen: %s\n", dlerror()); return 3; }
    Instantiate fmi2Instantiate = (Instantiate)load("fmi2Instantiate");
    Setup fmi2SetupExperiment = (Setup)load("fmi2SetupExperiment");
    Mode fmi2EnterInitializationMode = (Mode)load("fmi2EnterInitializationMode");
    Mode fmi2ExitInitializationMode = (Mode)load("fmi2ExitInitializationMode");
    SetReal fmi2SetReal = (SetReal)load("fmi2SetReal");
    GetReal fmi2GetReal = (GetReal)load("fmi2GetReal");
    DoStep fmi2DoStep = (DoStep)load("fmi2DoStep");
    Mode fmi2Terminate = (Mode)load("fmi2Terminate");
    Free fmi2FreeInstance = (Free)load("fmi2FreeInstance");

    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("controller", 1 /* fmi2CoSimulation */, argv[3], argv[2], &cb, 0, 1);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); _exit(5); }
    fmi2ValueReference vr_z = (fmi2ValueReference)atoi(argv[4]), vr_u = (fmi2ValueReference)atoi(argv[5]);
    double h = atof(argv[6]), z, u;
    CHECK(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0));
    CHECK(fmi2EnterInitializationMode(c));
    CHECK(fmi2ExitInitializationMode(c));
    long n = 0;
    while (scanf("%lf", &z) == 1) {
        CHECK(fmi2SetReal(c, &vr_z, 1, &z));
        CHECK(fmi2DoStep(c, n * h, h, 1));
        CHECK(fmi2GetReal(c, &vr_u, 1, &u));
        printf("%.17g\n", u);
        n++;
    }
    fflush(stdout);
    CHECK(fmi2Terminate(c));
    fmi2FreeInstance(c);
    _exit(0); /* skip library destructors: an embedded interpreter that imported numpy may abort at exit */
}
