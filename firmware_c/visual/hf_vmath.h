/* hoverfuse visual module: float exp and log of its own (no libm, same bits on every target). */
#ifndef HF_VMATH_H
#define HF_VMATH_H

#ifdef __cplusplus
extern "C" {
#endif

/* e^x; 0 below -87, +inf above 88. Within 2 ulp. */
float hf_vmath_expf(float x);
/* ln x for x > 0 (finite); -inf for 0, NaN for x < 0 or NaN. Within 2 ulp. */
float hf_vmath_logf(float x);
/* Round to the nearest integer, ties to even (numpy.round); |x| < 2^22. */
float hf_vmath_rintf(float x);

#ifdef __cplusplus
}
#endif

#endif
