/* Float exp, log and round-half-even from +, -, *, / and bit manipulation only (see hf_vmath.h). */
#include "hf_vmath.h"

#include <stdint.h>
#include <string.h>

static float from_bits(uint32_t u)
{
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

static uint32_t to_bits(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

float hf_vmath_rintf(float x)
{
    /* adding and subtracting 1.5 * 2^23 rounds to an integer in the current (nearest-even) mode */
    return (x + 12582912.0f) - 12582912.0f;
}

float hf_vmath_expf(float x)
{
    float k, r, p;
    if (!(x > -87.0f)) {
        return x != x ? x : 0.0f;
    }
    if (x > 88.0f) {
        return from_bits(0x7f800000u);
    }
    /* x = k ln2 + r, |r| <= ln2 / 2; ln2 in two parts so k * hi is exact */
    k = hf_vmath_rintf(x * 1.44269504f);
    r = (x - k * 0.693145752f) - k * 1.42860677e-6f;
    p = 1.0f + r * (1.0f + r * (0.5f + r * (1.66666667e-1f + r * (4.16666667e-2f + r * (8.33333333e-3f +
                                                            r * (1.38888889e-3f + r * 1.98412698e-4f))))));
    /* times 2^k in two steps, so k = -126..128 stays normal */
    {
        const int ki = (int)k, k1 = ki / 2, k2 = ki - k1;
        return p * from_bits((uint32_t)(k1 + 127) << 23) * from_bits((uint32_t)(k2 + 127) << 23);
    }
}

float hf_vmath_logf(float x)
{
    uint32_t u = to_bits(x);
    int e;
    float m, s, s2, lm;
    if (x != x || x < 0.0f) {
        return from_bits(0x7fc00000u);
    }
    if (x == 0.0f) {
        return from_bits(0xff800000u);
    }
    if (u >= 0x7f800000u) {
        return x;
    }
    e = 0;
    if (u < 0x00800000u) {  /* subnormal: scale up by 2^24 */
        u = to_bits(x * 16777216.0f);
        e = -24;
    }
    e += (int)(u >> 23) - 127;
    m = from_bits((u & 0x007fffffu) | 0x3f800000u);  /* [1, 2) */
    if (m > 1.41421356f) {
        m *= 0.5f;
        e += 1;
    }
    /* ln m = 2 atanh(s), s = (m - 1)/(m + 1), |s| <= 0.172 */
    s = (m - 1.0f) / (m + 1.0f);
    s2 = s * s;
    lm = 2.0f * s + 2.0f * s * s2 * (0.333333333f + s2 * (0.2f + s2 * (0.142857143f + s2 * (0.111111111f +
                                                                                        s2 * 0.0909090909f))));
    return (float)e * 0.693145752f + ((float)e * 1.42860677e-6f + lm);
}
