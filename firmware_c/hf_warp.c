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

static float sample(const uint8_t *img, int width, int height, int stride, float x, float y)
{
    float fx, fy, wx[4], wy[4], acc = 0.0f;
    const int x0 = split(x, width, &fx), y0 = split(y, height, &fy);
    int cols[4], i, j;
    cubic_weights(fx, wx);
    cubic_weights(fy, wy);
    for (j = 0; j < 4; ++j) {
        cols[j] = clampi(x0 - 1 + j, width - 1);
    }
    for (i = 0; i < 4; ++i) {
        const uint8_t *row = img + (ptrdiff_t)clampi(y0 - 1 + i, height - 1) * stride;
        const float along = (float)row[cols[0]] * wx[0] + (float)row[cols[1]] * wx[1] +
                            (float)row[cols[2]] * wx[2] + (float)row[cols[3]] * wx[3];
        acc += along * wy[i];
    }
    return acc;
}

int hf_warp_cubic(const uint8_t *img, int width, int height, int stride, const float A[6], int P, float *out)
{
    int r, c;
    if (img == NULL || A == NULL || out == NULL || width <= 0 || height <= 0 || stride < width || P <= 0) {
        return -1;
    }
    for (r = 0; r < P; ++r) {
        for (c = 0; c < P; ++c) {
            const float fc = (float)c, fr = (float)r;
            const float x = A[0] * fc + A[1] * fr + A[2], y = A[3] * fc + A[4] * fr + A[5];
            out[r * P + c] = sample(img, width, height, stride, x, y);
        }
    }
    return 0;
}
