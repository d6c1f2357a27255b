/* Loads the compiled kernels a pythonfmu FMU bundles (the win64 DLL, run by Wine; or any platform's
 * library) the way ctypes does on that platform, checks that it exports every symbol the FMUs call, and
 * evaluates one kernel, the ISO 8608 road, on coefficients read from a file:
 *
 *     kernels_host LIBRARY COEFFICIENTS T0 DT N SYMBOL...
 *
 * prints "missing NAME" for each symbol it lacks, then N lines "t z_r zdot_r" (%.17g). COEFFICIENTS holds
 * the doubles pnc_road_iso takes (fmus/models/road.py, iso_packed), raw, in the machine's byte order. */
#include <stdio.h>
#include <stdlib.h>
#ifdef _WIN32
#include <windows.h>
#define OPEN(p) ((void *)LoadLibraryA(p))
#define FIND(h, s) ((void *)GetProcAddress((HMODULE)(h), (s)))
#else
#include <dlfcn.h>
#define OPEN(p) dlopen((p), RTLD_NOW | RTLD_LOCAL)
#define FIND(h, s) dlsym((h), (s))
#endif

typedef int (*road_iso_fn)(const double *, double, double *);

int main(int argc, char **argv) {
    if (argc < 6) {
        fprintf(stderr, "usage: kernels_host LIBRARY COEFFICIENTS T0 DT N SYMBOL...\n");
        return 2;
    }
    void *lib = OPEN(argv[1]);
    if (!lib) {
        fprintf(stderr, "cannot load %s\n", argv[1]);
        return 1;
    }
    int missing = 0;
    for (int i = 6; i < argc; i++) {
        if (!FIND(lib, argv[i])) {
            printf("missing %s\n", argv[i]);
            missing++;
        }
    }
    FILE *f = fopen(argv[2], "rb");
    if (!f) {
        fprintf(stderr, "cannot read %s\n", argv[2]);
        return 1;
    }
    fseek(f, 0, SEEK_END);
    long size = ftell(f);
    fseek(f, 0, SEEK_SET);
    double *packed = malloc((size_t)size);
    if (!packed || fread(packed, 1, (size_t)size, f) != (size_t)size) {
        fprintf(stderr, "cannot read %s\n", argv[2]);
        return 1;
    }
    fclose(f);
    road_iso_fn road = (road_iso_fn)FIND(lib, "pnc_road_iso");
    if (!road) return missing ? 3 : 1;
    double t0 = atof(argv[3]), dt = atof(argv[4]), z[2];
    int n = atoi(argv[5]);
    for (int k = 0; k < n; k++) {
        double t = t0 + k * dt;
        road(packed, t, z);
        printf("%.17g %.17g %.17g\n", t, z[0], z[1]);
    }
    free(packed);
    return missing ? 3 : 0;
}
