/* TEMPORARY stubs (branch vimp-tracker) until vimp-prims' hf_texture and hf_camera_distort land. */
#include "hf_prims_stub.h"
#include "hf_texture.h"

void hf_camera_distort(const HfCamera *c, float xn, float yn, float *u, float *v)
{
    *u = xn * c->fu + c->cu;
    *v = yn * c->fv + c->cv;
}

static float score_at(const uint8_t *img, int stride, int x0, int y0, int P)
{
    float a = 0.0f, b = 0.0f, cc = 0.0f, h, d;
    int x, y;
    for (y = y0 + 1; y < y0 + P - 1; y += 2) {
        for (x = x0 + 1; x < x0 + P - 1; x += 2) {
            const float gx = 0.5f * ((float)img[y * stride + x + 1] - (float)img[y * stride + x - 1]);
            const float gy = 0.5f * ((float)img[(y + 1) * stride + x] - (float)img[(y - 1) * stride + x]);
            a += gx * gx; b += gx * gy; cc += gy * gy;
        }
    }
    h = 0.5f * (a + cc);
    d = 0.5f * (a - cc);
    return h - (d * d + b * b) / (h + 1e-6f);
}

int hf_texture_select(const uint8_t *img, int width, int height, int stride, int P, int n_windows, float min_score,
                      float rel_score, int origins[][2])
{
    int n = 0, gx, gy;
    (void)min_score; (void)rel_score;
    for (gy = 0; gy < 3; ++gy) {
        for (gx = 0; gx < 3 && n < n_windows; ++gx) {
            const int x = P / 4 + gx * (width - P - P / 2) / 2, y = P / 4 + gy * (height - P - P / 2) / 2;
            if (score_at(img, stride, x, y, P) > 0.5f) {
                origins[n][0] = x;
                origins[n][1] = y;
                ++n;
            }
        }
    }
    return n;
}
