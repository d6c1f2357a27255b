/* The FMI 2.0 Co-Simulation layer of pneucosim's native FMUs: the kernels (kernels.c, road_iso.c) behind the
 * FMI C API, with no Python anywhere.
 *
 * One source for the four FMUs: model.h, written by `pneucosim build --native` into each FMU's sources/,
 * defines PNC_MODEL_<name> and PNC_GUID. The variables, their value references, start values and rules come
 * from layout.h, generated from the Python classes (fmus/wrappers/layout.py), so the variables are the pythonfmu
 * FMUs' variables. Each step mirrors what fmus/wrappers/slavebase.py and the fmus/..._fmu.py wrappers do:
 *
 * - parameters are validated at fmi2ExitInitializationMode and every problem is logged under the category
 *   "invalid_parameter"; a physical fault is logged under its code (bellow_collapse, ...), as the Python
 *   FMUs log them, and ends the step with fmi2Discard;
 * - fmi2DoStep refuses a NaN or infinite input (non_finite_input);
 * - outputs are computed from the state and the inputs as last set (direct feedthrough reacts to
 *   fmi2SetReal at the same instant); before fmi2ExitInitializationMode they follow the parameters as set;
 * - fmi2GetFMUstate / fmi2SetFMUstate / serialisation capture every value and the model's state.
 */
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

#define PNC_FMU_TABLES
#define PNC_ROAD_ISO_EXPORT
#include "kernels.c"
#include "road_iso.c"

#if defined(PNC_MODEL_PneumaticQuarterCar)
#define MODEL PneumaticQuarterCar
typedef Plant Params;
#elif defined(PNC_MODEL_ProportionalValve)
#define MODEL ProportionalValve
typedef Valve Params;
#elif defined(PNC_MODEL_RoadProfile)
#define MODEL RoadProfile
typedef Road Params;
#elif defined(PNC_MODEL_AdaptiveFuzzyController)
#define MODEL AdaptiveFuzzyController
typedef Gains Params;
#else
#error "model.h must define PNC_MODEL_<name>"
#endif
#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
#define VARS CAT(PNC_VARIABLES_, MODEL)
#define NV CAT(PNC_N_VARIABLES_, MODEL)
#define NIN CAT(PNC_N_INPUTS_, MODEL)
#define IN0 CAT(PNC_FIRST_INPUT_, MODEL)
#define NOUT CAT(PNC_N_OUTPUTS_, MODEL)
#define OUT0 CAT(PNC_FIRST_OUTPUT_, MODEL)
#define OWNER CAT(PNC_OWNER_, MODEL)

enum { STRLEN = 64, MSGLEN = 1024, N_PARAMS = sizeof(Params) / sizeof(double) };
enum { INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED, FAILED };
static const char STATE_MAGIC[8] = {'p', 'n', 'c', 'f', 'm', 'u', '0', '1'};

/* Everything fmi2GetFMUstate captures: plain data, copied and serialised as bytes. */
typedef struct {
    double value[NV];        /* Real values, and Integers as exact doubles, by value reference */
    char text[NV][STRLEN];   /* String values */
    double t;                /* time after the last step [s] */
    int phase;               /* INSTANTIATED ... FAILED */
    int ready;               /* parameters valid, model initialised (after fmi2ExitInitializationMode) */
    int dirty;               /* outputs to recompute */
    double out[NOUT];        /* outputs as last computed */
    Params params;           /* the component's struct (Plant, Valve, Road or Gains): read only as that struct */
    double x[MAX_STATES];    /* plant: 5 states; valve: the spool voltage; controller: its ODE state */
    int variant, stepped;    /* controller */
    long n_violations, n_guard;
    double t_violations, t_guard;
} Data;

typedef struct {
    fmi2CallbackFunctions cb;
    char name[STRLEN];
    int logging;
    Data d;
    double *road; /* the ISO 8608 coefficients (road_iso.c), derived from the parameters */
} Instance;

/* ---- the FMU, one part a file (each included here once: not compiled alone) ------------------------ */

#include "fmu_log.c"
#include "fmu_models.c"
#include "fmu_controller.c"
#include "fmu_lifecycle.c"
#include "fmu_access.c"
