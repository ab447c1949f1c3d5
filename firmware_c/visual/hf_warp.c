/* Bicubic affine re-sampling (see hf_warp.h). */
#include "hf_warp.h"

#include <stddef.h>

#define CUBIC_A (-0.75f)

/* The 4 tap weights of fractional offset f in [0, 1): OpenCV's interpolateCubic formulas. */
static void cubic_weights(float f, float w[4])
{
    const float a = CUBIC_A, f1 = f + 1.0f, g = 1.0f - f;
    w[0] = ((a * f1 - 5.0f * a) * f1 + 8.0f * a) * f1 - 4.0f * a;
    w[1] = ((a + 2.0f) * f - (a + 3.0f)) * f * f + 1.0f;
    w[2] = ((a + 2.0f) * g - (a + 3.0f)) * g * g + 1.0f;
    w[3] = 1.0f - w[0] - w[1] - w[2];
}

/* x clamped to [-2, size + 1] (NaN -> -2), then split into floor and fraction: a safe int conversion. */
static int split(float x, int size, float *frac)
{
    const float hi = (float)size + 1.0f;
    int i;
    if (!(x >= -2.0f)) {
        x = -2.0f;
    }
    if (!(x <= hi)) {
        x = hi;
    }
    i = (int)x;  /* truncation toward zero */
    if ((float)i > x) {
        i -= 1;
    }
    *frac = x - (float)i;
    return i;
}

static int clampi(int i, int hi) { return i < 0 ? 0 : (i > hi ? hi : i); }

/* Tap row i interpolated along x: the 4 pixels from p. */
static float along(const uint8_t *p, const float wx[4])
{
    return (float)p[0] * wx[0] + (float)p[1] * wx[1] + (float)p[2] * wx[2] + (float)p[3] * wx[3];
}

/* Any coordinate: clamped, with replicated taps. */
static float sample_clamped(const uint8_t *img, int width, int height, int stride, float x, float y)
{
    float fx, fy, wx[4], wy[4], acc = 0.0f;
    const int x0 = split(x, width, &fx), y0 = split(y, height, &fy);
    int i, j;
    cubic_weights(fx, wx);
    cubic_weights(fy, wy);
    for (i = 0; i < 4; ++i) {
        const uint8_t *row = img + (ptrdiff_t)clampi(y0 - 1 + i, height - 1) * stride;
        uint8_t taps[4];
        for (j = 0; j < 4; ++j) {
            taps[j] = row[clampi(x0 - 1 + j, width - 1)];
        }
        acc += along(taps, wx) * wy[i];
    }
    return acc;
}

/* One output row whose 4 x 4 taps are all inside: sample_clamped's arithmetic without the clamps, written
 * out so the weights stay in registers (x, y >= 1, so the truncating conversion is the floor). */
static void row_inside(const uint8_t *img, int stride, const float A[6], int r, int P, float *o)
{
    const float a = CUBIC_A, bx = A[1] * (float)r + A[2], by = A[4] * (float)r + A[5];
    int c;
    for (c = 0; c < P; ++c) {
        const float x = A[0] * (float)c + bx, y = A[3] * (float)c + by;
        const int x0 = (int)x, y0 = (int)y;
        const float fx = x - (float)x0, fy = y - (float)y0, gx = 1.0f - fx, gy = 1.0f - fy;
        const float fx1 = fx + 1.0f, fy1 = fy + 1.0f;
        const float x0w = ((a * fx1 - 5.0f * a) * fx1 + 8.0f * a) * fx1 - 4.0f * a;
        const float x1w = ((a + 2.0f) * fx - (a + 3.0f)) * fx * fx + 1.0f;
        const float x2w = ((a + 2.0f) * gx - (a + 3.0f)) * gx * gx + 1.0f;
        const float x3w = 1.0f - x0w - x1w - x2w;
        const float y0w = ((a * fy1 - 5.0f * a) * fy1 + 8.0f * a) * fy1 - 4.0f * a;
        const float y1w = ((a + 2.0f) * fy - (a + 3.0f)) * fy * fy + 1.0f;
        const float y2w = ((a + 2.0f) * gy - (a + 3.0f)) * gy * gy + 1.0f;
        const float y3w = 1.0f - y0w - y1w - y2w;
        const uint8_t *p = img + (ptrdiff_t)(y0 - 1) * stride + (x0 - 1), *q = p + stride;
        const uint8_t *u = q + stride, *v = u + stride;
        float acc = 0.0f;
        acc += ((float)p[0] * x0w + (float)p[1] * x1w + (float)p[2] * x2w + (float)p[3] * x3w) * y0w;
        acc += ((float)q[0] * x0w + (float)q[1] * x1w + (float)q[2] * x2w + (float)q[3] * x3w) * y1w;
        acc += ((float)u[0] * x0w + (float)u[1] * x1w + (float)u[2] * x2w + (float)u[3] * x3w) * y2w;
        acc += ((float)v[0] * x0w + (float)v[1] * x1w + (float)v[2] * x2w + (float)v[3] * x3w) * y3w;
        o[c] = acc;
    }
}

/* Whether every output pixel's taps are inside: the map is affine, so its corners bound the footprint;
 * the 1 px slack covers float rounding between the corners and the interior. */
static int footprint_inside(const float A[6], int P, int width, int height)
{
    const float e = (float)(P - 1);
    const float xs[4] = {A[2], A[0] * e + A[2], A[1] * e + A[2], A[0] * e + (A[1] * e + A[2])};
    const float ys[4] = {A[5], A[3] * e + A[5], A[4] * e + A[5], A[3] * e + (A[4] * e + A[5])};
    int k;
    for (k = 0; k < 4; ++k) {
        if (!(xs[k] >= 2.0f && xs[k] <= (float)width - 4.0f && ys[k] >= 2.0f && ys[k] <= (float)height - 4.0f)) {
            return 0;
        }
    }
    return 1;
}

int hf_warp_cubic(const uint8_t *img, int width, int height, int stride, const float A[6], int P, float *out)
{
    int r, c, inside;
    if (img == NULL || A == NULL || out == NULL || width <= 0 || height <= 0 || stride < width || P <= 0) {
        return -1;
    }
    inside = footprint_inside(A, P, width, height);
    for (r = 0; r < P; ++r) {
        if (inside) {
            row_inside(img, stride, A, r, P, out + r * P);
            continue;
        }
        for (c = 0; c < P; ++c) {  /* the coordinates exactly as row_inside computes them */
            const float x = A[0] * (float)c + (A[1] * (float)r + A[2]), y = A[3] * (float)c + (A[4] * (float)r + A[5]);
            out[r * P + c] = sample_clamped(img, width, height, stride, x, y);
        }
    }
    return 0;
}
