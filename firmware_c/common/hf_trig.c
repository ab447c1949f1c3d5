/* hoverfuse runtime trigonometry: sin/cos, atan2 and asin in hf_real precision. */
#include "hf_trig.h"

#include <math.h>

#include "hf_macros.h"

#ifdef HF_DOUBLE
/* Double: libm, the same functions the Python reference calls. */
void hf_trig_sincos(hf_real x, hf_real *s, hf_real *c)
{
    *s = sin(x);
    *c = cos(x);
}
hf_real hf_trig_atan2(hf_real y, hf_real x) { return atan2(y, x); }
hf_real hf_trig_asin(hf_real x) { return asin(x); }
#else
/*
 * Float: own sin/cos/atan2, because newlib's and glibc's sinf/cosf/atan2f differ in the last bit
 * (measured: 9 % of sinf, 12 % of cosf and 0.1 % of atan2f results on |x| < 4), and the float filter
 * must give the same bits on the MCU and on a PC. Only +, -, *, / and sqrt, which IEEE 754 rounds
 * correctly everywhere. Accuracy (bench/trig_accuracy.c, against double libm): sin and cos within
 * 1.6 ulp where |value| > 0.1 and 1e-7 absolute everywhere for |x| <= 6434 rad, where the Cody-Waite
 * reduction is exact; beyond, the reduction error grows like ulp(x), the input's own resolution.
 * atan2 within 2.8 ulp.
 */
void hf_trig_sincos(float x, float *s, float *c)
{
    /* x = k pi/2 + r, |r| <= pi/4; pi/2 in three parts, the first two with 12 bits, so k*part is exact
     * for |k| < 2^12. Adding and subtracting 1.5*2^23 rounds v to an integer (|v| < 2^22). */
    const float v = x * 0.636619772f;
    const float k = fabsf(v) < 4194304.0f ? (v + 12582912.0f) - 12582912.0f : v;
    const float r = ((x - k * 0x1.92p+0f) - k * 0x1.fb4p-12f) - k * 0x1.4442d2p-24f;
    const float r2 = r * r;
    /* Taylor to r^9 and r^10: the next terms are below 2e-9 on |r| <= pi/4. */
    const float sr = r + r * r2 * (-1.66666667e-1f + r2 * (8.33333333e-3f + r2 * (-1.98412698e-4f +
                                                                              r2 * 2.75573192e-6f)));
    const float cr = 1.0f - 0.5f * r2 + r2 * r2 * (4.16666667e-2f + r2 * (-1.38888889e-3f + r2 * (
                                                       2.48015873e-5f + r2 * -2.75573192e-7f)));
    /* k beyond 2^30 is a multiple of 4 (floats that large are multiples of 128). */
    const unsigned quadrant = fabsf(k) < 1073741824.0f ? (unsigned)(int)k & 3u : 0u;
    switch (quadrant) {
    case 0u: *s = sr; *c = cr; break;
    case 1u: *s = cr; *c = -sr; break;
    case 2u: *s = -sr; *c = -cr; break;
    default: *s = -cr; *c = sr; break;
    }
}

/* atan(t) for |t| <= tan(pi/8): t (1 + u p(u)), u = t^2, a Chebyshev fit (relative error 4e-9). */
static float atan_small(float t)
{
    const float u = t * t;
    return t + t * u * (-0.333332986f + u * (0.19998014f + u * (-0.142381147f + u * (0.105664872f +
                                                                                    u * -0.0602951013f))));
}

float hf_trig_atan2(float y, float x)
{
    const float ax = fabsf(x), ay = fabsf(y);
    const float hi = ax > ay ? ax : ay, lo = ax > ay ? ay : ax;
    float t, a;
    if (!(hi > 0.0f)) {
        return 0.0f; /* atan2(0, 0): libm returns +-0 or +-pi by the zeros' signs; no direction here */
    }
    t = lo / hi;
    a = t > 0.414213562f ? 0.785398163f + atan_small((t - 1.0f) / (t + 1.0f)) : atan_small(t);
    a = ay > ax ? 1.57079633f - a : a;
    a = x < 0.0f ? 3.14159265f - a : a;
    return y < 0.0f ? -a : a;
}

float hf_trig_asin(float x) { return hf_trig_atan2(x, sqrtf((1.0f - x) * (1.0f + x))); }
#endif

void hf_trig_euler(const hf_real q[4], hf_real rpy[3])
{
    hf_real sin_pitch = HF_R(2.0) * (q[0] * q[2] - q[1] * q[3]);
    /* Rounding can push |sin| a hair past 1 at +-90 deg pitch; asin would return NaN there. */
    sin_pitch = sin_pitch > HF_R(1.0) ? HF_R(1.0) : (sin_pitch < -HF_R(1.0) ? -HF_R(1.0) : sin_pitch);
    rpy[0] = hf_trig_atan2(HF_R(2.0) * (q[0] * q[1] + q[2] * q[3]),
                           q[0] * q[0] - q[1] * q[1] - q[2] * q[2] + q[3] * q[3]);
    rpy[1] = hf_trig_asin(sin_pitch);
    rpy[2] = hf_trig_atan2(HF_R(2.0) * (q[0] * q[3] + q[1] * q[2]),
                           q[0] * q[0] + q[1] * q[1] - q[2] * q[2] - q[3] * q[3]);
}
