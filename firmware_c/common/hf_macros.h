/* What the modules' .c files share; not part of the API (no public header includes it). Per precision: a
 * literal of the build's type, its square root, absolute value and largest finite value, and the state-health
 * tolerances of both filters; and a C99 static assertion. */
#ifndef HF_MACROS_H
#define HF_MACROS_H

#include "hf_real.h"

#ifdef HF_DOUBLE
#define HF_R(x) (x)
#define hf_sqrt sqrt
#define hf_fabs fabs
#define HF_NORM_TOL 1e-12 /* |q.q - 1| accepted after a step (renormalization leaves ~1e-16) */
#define HF_PIVOT_MIN 1e-10 /* smallest LDL^T pivot of the covariance relative to its diagonal entry (healthy) */
#define HF_MAX 1.7976931348623157e308
#else
#define HF_R(x) (x##f)
#define hf_sqrt sqrtf
#define hf_fabs fabsf
#define HF_NORM_TOL 1e-6f /* float renormalization leaves ~2e-7 */
#define HF_PIVOT_MIN 1e-6f /* ~4x above the rounding error of a float pivot (~4 eps P_ii) */
#define HF_MAX 3.40282347e38f
#endif

/* A compile-time check (C99 has no _Static_assert): a negative array size fails the build. */
#define HF_STATIC_ASSERT(name, condition) typedef char hf_static_assert_##name[(condition) ? 1 : -1]

#endif /* HF_MACROS_H */
