/* A plain C FMI 2.0 master, for native FMUs: no Python anywhere in the process. It loads the FMUs' shared
 * libraries (dlopen, or LoadLibrary when built with mingw-w64 for Windows), sets their parameters, connects
 * them, and steps them with pneucosim's default Jacobi algorithm and zero-order hold:
 *
 *   initialization: setup, parameters, enter Initialization Mode; as many sweeps as there are FMUs, each FMU in
 *   the listed (signal-flow) order setting its inputs from the outputs as last read and then reading its own;
 *   every input set once more; exit Initialization Mode; the same sweeps and settling again;
 *   a step: t_n = (t0_ns + n*h_ns)/1e9, every FMU steps from t_n by t_{n+1} - t_n, then every output is read,
 *   then every input set (orchestrator/engine/master.py, Jacobi).
 *
 * It prints one line per communication point: t and the recorded outputs as read, each with %.17g.
 *
 *   loop_host CONFIG   where CONFIG has one directive per line:
 *     fmu NAME LIBRARY GUID RESOURCES_URI      (in signal-flow order)
 *     real NAME VR VALUE | integer NAME VR VALUE | string NAME VR VALUE    (a parameter)
 *     connect SRC SRC_VR DST DST_VR
 *     record NAME VR
 *     time T0_NS H_NS STEPS
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#ifdef _WIN32
#include <windows.h>
#define LOAD(path) ((void *)LoadLibraryA(path))
#define SYMBOL(lib, name) ((void *)GetProcAddress((HMODULE)(lib), name))
#else
#include <dlfcn.h>
#define LOAD(path) dlopen(path, RTLD_NOW | RTLD_LOCAL)
#define SYMBOL(lib, name) dlsym(lib, name)
#endif

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef int fmi2Status;
typedef struct {
    void (*logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} Callbacks;

typedef struct {
    char name[64];
    fmi2Component c;
    fmi2Component (*instantiate)(const char *, int, const char *, const char *, const Callbacks *, int, int);
    fmi2Status (*setup)(fmi2Component, int, double, double, int, double);
    fmi2Status (*enter)(fmi2Component), (*exit_)(fmi2Component), (*terminate)(fmi2Component);
    fmi2Status (*set_real)(fmi2Component, const fmi2ValueReference *, size_t, const double *);
    fmi2Status (*get_real)(fmi2Component, const fmi2ValueReference *, size_t, double *);
    fmi2Status (*set_integer)(fmi2Component, const fmi2ValueReference *, size_t, const int *);
    fmi2Status (*set_string)(fmi2Component, const fmi2ValueReference *, size_t, const char *const *);
    fmi2Status (*do_step)(fmi2Component, double, double, int);
    void (*free_)(fmi2Component);
} Fmu;

typedef struct { int src, dst; fmi2ValueReference src_vr, dst_vr; double y; } Link;

enum { MAX_FMUS = 16, MAX_LINKS = 64, MAX_RECORD = 64 };
static Fmu fmus[MAX_FMUS];
static Link links[MAX_LINKS];
static int n_fmus, n_links, n_record, record_fmu[MAX_RECORD];
static fmi2ValueReference record_vr[MAX_RECORD];

static void logger(void *env, const char *name, fmi2Status status, const char *category, const char *message, ...)
{
    (void)env;
    if (status > 1) fprintf(stderr, "[%s] %s (status %d): %s\n", name, category, status, message);
}

static void fail(const char *what, const char *name)
{
    fprintf(stderr, "loop_host: %s %s\n", what, name);
    exit(3);
}

#define CHECK(call, fmu) do { if ((call) > 1) fail(#call " failed for", (fmu)->name); } while (0)

static void *symbol(void *lib, const char *name)
{
    void *f = SYMBOL(lib, name);
    if (!f) fail("no symbol", name);
    return f;
}

static int find(const char *name)
{
    for (int i = 0; i < n_fmus; i++)
        if (strcmp(fmus[i].name, name) == 0) return i;
    fail("no FMU named", name);
    return -1;
}

static void load(const char *name, const char *path, const char *guid, const char *uri, const Callbacks *cb)
{
    Fmu *f = &fmus[n_fmus++];
    void *lib = LOAD(path);
    if (!lib) fail("cannot load", path);
    snprintf(f->name, sizeof f->name, "%s", name);
    *(void **)&f->instantiate = symbol(lib, "fmi2Instantiate");
    *(void **)&f->setup = symbol(lib, "fmi2SetupExperiment");
    *(void **)&f->enter = symbol(lib, "fmi2EnterInitializationMode");
    *(void **)&f->exit_ = symbol(lib, "fmi2ExitInitializationMode");
    *(void **)&f->terminate = symbol(lib, "fmi2Terminate");
    *(void **)&f->set_real = symbol(lib, "fmi2SetReal");
    *(void **)&f->get_real = symbol(lib, "fmi2GetReal");
    *(void **)&f->set_integer = symbol(lib, "fmi2SetInteger");
    *(void **)&f->set_string = symbol(lib, "fmi2SetString");
    *(void **)&f->do_step = symbol(lib, "fmi2DoStep");
    *(void **)&f->free_ = symbol(lib, "fmi2FreeInstance");
    f->c = f->instantiate(name, 1 /* fmi2CoSimulation */, guid, uri, cb, 0, 0);
    if (!f->c) fail("fmi2Instantiate failed for", name);
}

/* every connection's source output as it is now */
static void read_fmu(int i)
{
    for (int k = 0; k < n_links; k++)
        if (links[k].src == i) CHECK(fmus[i].get_real(fmus[i].c, &links[k].src_vr, 1, &links[k].y), &fmus[i]);
}

static void write_fmu(int i)
{
    for (int k = 0; k < n_links; k++)
        if (links[k].dst == i) CHECK(fmus[i].set_real(fmus[i].c, &links[k].dst_vr, 1, &links[k].y), &fmus[i]);
}

static void initial_exchange(void)
{
    for (int sweep = 0; sweep < n_fmus; sweep++)
        for (int i = 0; i < n_fmus; i++) {
            write_fmu(i);
            read_fmu(i);
        }
    for (int i = 0; i < n_fmus; i++) write_fmu(i);
}

static void print_row(double t, const double *y)
{
    printf("%.17g", t);
    for (int r = 0; r < n_record; r++) printf(",%.17g", y[r]);
    printf("\n");
}

static void read_record(double *y)
{
    for (int r = 0; r < n_record; r++)
        CHECK(fmus[record_fmu[r]].get_real(fmus[record_fmu[r]].c, &record_vr[r], 1, &y[r]), &fmus[record_fmu[r]]);
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: loop_host CONFIG\n");
        return 2;
    }
    FILE *cfg = fopen(argv[1], "r");
    if (!cfg) fail("cannot read", argv[1]);
    static Callbacks cb = {logger, calloc, free, NULL, NULL};
    char line[4096], a[1024], b[1024], c[1024], d[1024];
    long long t0_ns = 0, h_ns = 0;
    long steps = 0;
    while (fgets(line, sizeof line, cfg)) {
        if (sscanf(line, "fmu %1023s %1023s %1023s %1023s", a, b, c, d) == 4) {
            load(a, b, c, d, &cb);
        } else if (sscanf(line, "connect %1023s %1023s %1023s %1023s", a, b, c, d) == 4) {
            Link *k = &links[n_links++];
            k->src = find(a), k->dst = find(c);
            k->src_vr = (fmi2ValueReference)atoi(b), k->dst_vr = (fmi2ValueReference)atoi(d);
            k->y = 0.0;
        } else if (sscanf(line, "record %1023s %1023s", a, b) == 2) {
            record_fmu[n_record] = find(a);
            record_vr[n_record++] = (fmi2ValueReference)atoi(b);
        } else if (sscanf(line, "time %lld %lld %ld", &t0_ns, &h_ns, &steps) == 3) {
        }
    }
    /* parameters are set after every FMU is set up (a second pass over the file) */
    for (int i = 0; i < n_fmus; i++) CHECK(fmus[i].setup(fmus[i].c, 0, 0.0, t0_ns / 1e9, 0, 0.0), &fmus[i]);
    rewind(cfg);
    while (fgets(line, sizeof line, cfg)) {
        if (sscanf(line, "real %1023s %1023s %1023s", a, b, c) == 3) {
            fmi2ValueReference vr = (fmi2ValueReference)atoi(b);
            double v = strtod(c, NULL);
            CHECK(fmus[find(a)].set_real(fmus[find(a)].c, &vr, 1, &v), &fmus[find(a)]);
        } else if (sscanf(line, "integer %1023s %1023s %1023s", a, b, c) == 3) {
            fmi2ValueReference vr = (fmi2ValueReference)atoi(b);
            int v = atoi(c);
            CHECK(fmus[find(a)].set_integer(fmus[find(a)].c, &vr, 1, &v), &fmus[find(a)]);
        } else if (sscanf(line, "string %1023s %1023s %1023s", a, b, c) == 3) {
            fmi2ValueReference vr = (fmi2ValueReference)atoi(b);
            const char *v = c;
            CHECK(fmus[find(a)].set_string(fmus[find(a)].c, &vr, 1, &v), &fmus[find(a)]);
        }
    }
    fclose(cfg);
    for (int i = 0; i < n_fmus; i++) CHECK(fmus[i].enter(fmus[i].c), &fmus[i]);
    initial_exchange();
    for (int i = 0; i < n_fmus; i++) CHECK(fmus[i].exit_(fmus[i].c), &fmus[i]);
    initial_exchange();
    double y[MAX_RECORD];
    read_record(y);
    print_row(t0_ns / 1e9, y);
    for (long n = 0; n < steps; n++) {
        double t = (t0_ns + n * h_ns) / 1e9, t1 = (t0_ns + (n + 1) * h_ns) / 1e9;
        for (int i = 0; i < n_fmus; i++) CHECK(fmus[i].do_step(fmus[i].c, t, t1 - t, 1), &fmus[i]);
        for (int i = 0; i < n_fmus; i++) read_fmu(i);
        read_record(y);
        for (int i = 0; i < n_fmus; i++) write_fmu(i);
        print_row(t1, y);
    }
    for (int i = 0; i < n_fmus; i++) {
        fmus[i].terminate(fmus[i].c);
        fmus[i].free_(fmus[i].c);
    }
    return 0;
}
