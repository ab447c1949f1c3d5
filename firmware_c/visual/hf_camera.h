/* hoverfuse visual module: the camera (intrinsics, distortion, mounting) and point undistortion. */
#ifndef HF_CAMERA_H
#define HF_CAMERA_H

#include "hf_status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define HF_CAMERA_RADTAN 0       /* radial-tangential k1 k2 p1 p2 [k3] (OpenCV, EuRoC) */
#define HF_CAMERA_EQUIDISTANT 1  /* Kannala-Brandt k1..k4 (OpenCV fisheye) */
#define HF_CAMERA_UNDISTORT_ITERATIONS 20

typedef struct {
    int width, height;        /* pixels */
    float fu, fv, cu, cv;     /* pixels; fu, fv > 0 */
    int model;                /* HF_CAMERA_RADTAN or HF_CAMERA_EQUIDISTANT */
    float dist[5];            /* coefficients, unused ones 0 */
    float R_BS[9];            /* camera-to-body rotation (row-major), from T_BS */
} HfCamera;

/* HF_OK if the camera is usable: sizes > 0, finite fu, fv > 0, known model, finite coefficients and a
 * rotation whose optical axis is within 60 deg of body z (|w| >= 0.5, w = (R_BS e_z).e_z); else HF_ERR_ARG. */
HfStatus hf_camera_check(const HfCamera *cam);
/* Undistorted normalized coordinates (x, y) of pixel (u, v): OpenCV's models with a fixed
 * HF_CAMERA_UNDISTORT_ITERATIONS fixed-point (radtan) or Newton (equidistant) steps, as pyref's
 * CameraModel.normalized. */
void hf_camera_normalize(const HfCamera *cam, float u, float v, float *x, float *y);
/* Pixel (u, v) of undistorted normalized coordinates (x, y): the forward map, as cv2.projectPoints
 * (radtan: k1 k2 p1 p2 k3) and cv2.fisheye.distortPoints (equidistant: theta = atan r,
 * theta_d = theta (1 + k1 theta^2 + .. + k4 theta^8), scaled by theta_d / r for r > 1e-8), and pyref's
 * CameraModel.pixels. All-zero coefficients are the plain pinhole. About 20 (radtan) or 40 (equidistant,
 * with hf_trig_atan2) float operations. */
void hf_camera_distort(const HfCamera *cam, float x, float y, float *u, float *v);

#ifdef __cplusplus
}
#endif

#endif
