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
 *
 * One translation unit in parts (kernels_*.c, included below): `cc kernels.c` builds the library, and the
 * native FMUs' fmu.c includes this file.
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

/* ---- the kernels, one part a file (each included here once: not compiled alone) --------------- */

#include "kernels_laws.c"
#include "kernels_controller.c"
#include "kernels_plant.c"
#include "kernels_reference.c"
