/* tellsim flight computer: the floating-point type, chosen at compile time.
 *
 * Build with -DTS_REAL_FLOAT for single precision (the Cortex-M4F's FPU has no double precision:
 * doubles are emulated in software there); the default is double, what the simulation flies.
 * Every function of the flight computer computes in ts_real; R(x) writes a literal in it. */
#ifndef TS_REAL_H
#define TS_REAL_H

#include <math.h>

#ifdef TS_REAL_FLOAT
typedef float ts_real;
#define TS_SQRT sqrtf
#define TS_POW powf
#define TS_LOG1P log1pf
#define TS_FABS fabsf
#define TS_FLOOR floorf
#define TS_HYPOT hypotf
#else
typedef double ts_real;
#define TS_SQRT sqrt
#define TS_POW pow
#define TS_LOG1P log1p
#define TS_FABS fabs
#define TS_FLOOR floor
#define TS_HYPOT hypot
#endif

#define R(x) ((ts_real)(x))

/* Python's max(a, b) and min(a, b) for two numbers: the first unless the second is larger (smaller) */
static inline ts_real ts_max(ts_real a, ts_real b) { return b > a ? b : a; }
static inline ts_real ts_min(ts_real a, ts_real b) { return b < a ? b : a; }

#endif
