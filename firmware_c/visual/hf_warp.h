/* hoverfuse visual module: bicubic re-sampling of an 8-bit image under an affine map (the improved mode's
 * key-window warp), at exact coordinates, as pyref/vision/resample.py's warp_cubic. */
#ifndef HF_WARP_H
#define HF_WARP_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* out[r * P + c] = bicubic (Keys a = -0.75, OpenCV's INTER_CUBIC kernel and weight formulas) of img at
 *   x = A[0] c + A[1] r + A[2],  y = A[3] c + A[4] r + A[5]   (A row-major 2x3, OpenCV's inverse map).
 * Unlike OpenCV, the coordinates are not rounded to 1/32 px and no weight table is used, so the C and
 * numpy agree to float precision. Taps outside the image read the nearest edge pixel (replicate);
 * coordinates are first clamped to [-2, size + 1] (no finite result changes) and a NaN one counts as -2,
 * so every input is defined. Returns 0, or -1 (out untouched) for NULL pointers, width/height/P <= 0
 * or stride < width.
 * Cost: when the map's corners keep every tap inside (the tracker's windows), a clamp-free loop of about
 * 60 float operations and 16 byte loads per output pixel; other maps take the clamped path (same bits,
 * slower). No scratch memory. The instruction counts on the Cortex-M4F (tests/c/visual/test_texture_c.py)
 * and the stack are in docs/figures.md. */
int hf_warp_cubic(const uint8_t *img, int width, int height, int stride, const float A[6], int P, float *out);

#ifdef __cplusplus
}
#endif

#endif
