/* Camera checks, undistortion and distortion (see hf_camera.h). */
#include "hf_camera.h"

#include <math.h>
#include <stddef.h>

#include "hf_trig.h"

static int finite(float x) { return x - x == 0.0f; }

/* All-zero coefficients: the plain pinhole, in both directions. */
static int pinhole(const float *k)
{
    return k[0] == 0.0f && k[1] == 0.0f && k[2] == 0.0f && k[3] == 0.0f && k[4] == 0.0f;
}

HfStatus hf_camera_check(const HfCamera *cam)
{
    int i;
    if (cam == NULL || cam->width <= 0 || cam->height <= 0 || !(cam->fu > 0.0f) || !(cam->fv > 0.0f) ||
        !finite(cam->fu) || !finite(cam->fv) || !finite(cam->cu) || !finite(cam->cv) ||
        (cam->model != HF_CAMERA_RADTAN && cam->model != HF_CAMERA_EQUIDISTANT)) {
        return HF_ERR_ARG;
    }
    for (i = 0; i < 5; ++i) {
        if (!finite(cam->dist[i])) {
            return HF_ERR_ARG;
        }
    }
    for (i = 0; i < 9; ++i) {
        if (!finite(cam->R_BS[i])) {
            return HF_ERR_ARG;
        }
    }
    return fabsf(cam->R_BS[8]) >= 0.5f ? HF_OK : HF_ERR_ARG;
}

static void radtan(const float *k, float xd, float yd, float *x, float *y)
{
    float px = xd, py = yd;
    int it;
    for (it = 0; it < HF_CAMERA_UNDISTORT_ITERATIONS; ++it) {
        const float r2 = px * px + py * py;
        const float radial = 1.0f + r2 * (k[0] + r2 * (k[1] + r2 * k[4]));
        const float dx = 2.0f * k[2] * px * py + k[3] * (r2 + 2.0f * px * px);
        const float dy = k[2] * (r2 + 2.0f * py * py) + 2.0f * k[3] * px * py;
        px = (xd - dx) / radial;
        py = (yd - dy) / radial;
    }
    *x = px;
    *y = py;
}

static void equidistant(const float *k, float xd, float yd, float *x, float *y)
{
    const float r = sqrtf(xd * xd + yd * yd);
    const float rd = r < 1.57079633f ? r : 1.57079633f;
    float th = rd, s, c;
    int it;
    if (rd < 1e-8f) {
        *x = xd;
        *y = yd;
        return;
    }
    for (it = 0; it < HF_CAMERA_UNDISTORT_ITERATIONS; ++it) {
        const float t2 = th * th;
        const float f = th * (1.0f + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])))) - rd;
        const float df = 1.0f + t2 * (3.0f * k[0] + t2 * (5.0f * k[1] + t2 * (7.0f * k[2] + t2 * 9.0f * k[3])));
        th -= f / df;
    }
    hf_trig_sincos(th, &s, &c);
    *x = xd * (s / c / rd);
    *y = yd * (s / c / rd);
}

void hf_camera_normalize(const HfCamera *cam, float u, float v, float *x, float *y)
{
    const float xd = (u - cam->cu) / cam->fu, yd = (v - cam->cv) / cam->fv;
    const float *k = cam->dist;
    if (pinhole(k)) {
        *x = xd;
        *y = yd;
    } else if (cam->model == HF_CAMERA_EQUIDISTANT) {
        equidistant(k, xd, yd, x, y);
    } else {
        radtan(k, xd, yd, x, y);
    }
}

void hf_camera_distort(const HfCamera *cam, float x, float y, float *u, float *v)
{
    const float *k = cam->dist;
    float xd = x, yd = y;
    if (pinhole(k)) {
        /* xd, yd = x, y */
    } else if (cam->model == HF_CAMERA_EQUIDISTANT) {
        const float r = sqrtf(x * x + y * y);
        if (!(r <= 1e-8f)) {  /* NaN takes this branch: NaN in both coordinates, as in pyref */
            const float th = hf_trig_atan2(r, 1.0f), t2 = th * th;
            const float s = th * (1.0f + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])))) / r;
            xd = x * s;
            yd = y * s;
        }
    } else {
        const float r2 = x * x + y * y;
        const float radial = 1.0f + r2 * (k[0] + r2 * (k[1] + r2 * k[4]));
        xd = x * radial + 2.0f * k[2] * x * y + k[3] * (r2 + 2.0f * x * x);
        yd = y * radial + k[2] * (r2 + 2.0f * y * y) + 2.0f * k[3] * x * y;
    }
    *u = cam->fu * xd + cam->cu;
    *v = cam->fv * yd + cam->cv;
}
