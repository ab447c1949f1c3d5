/*
 * hoverfuse runtime trigonometry (internal to the library). Double builds call libm; float builds use
 * the library's own functions, so the float filter gives the same bits on every target
 * (tests/c/common/test_trig_c.py asserts their accuracy against double libm).
 */
#ifndef HF_TRIG_H
#define HF_TRIG_H

#include "hf_real.h"

#ifdef __cplusplus
extern "C" {
#endif

void hf_trig_sincos(hf_real x, hf_real *s, hf_real *c);
hf_real hf_trig_atan2(hf_real y, hf_real x);
hf_real hf_trig_asin(hf_real x);
/* roll, pitch, yaw (Z-Y-X, rad) of the unit quaternion q (w, x, y, z; body to world); pitch is clamped
 * to +-pi/2 where rounding pushes its sine a hair past 1. Every filter's Euler getter. */
void hf_trig_euler(const hf_real q[4], hf_real rpy[3]);

#ifdef __cplusplus
}
#endif

#endif
