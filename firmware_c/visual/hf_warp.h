/* hoverfuse visual module: bicubic re-sampling of an 8-bit image under an affine map (the improved mode's
 * key-window warp), in OpenCV's kind of fixed-point arithmetic, as pyref/vision/resample.py's warp_cubic. */
#ifndef HF_WARP_H
#define HF_WARP_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* out[r * P + c] = bicubic (Keys a = -0.75, OpenCV's INTER_CUBIC kernel) of img at
 *   x = A[0] c + A[1] r + A[2],  y = A[3] c + A[4] r + A[5]   (A row-major 2x3, OpenCV's inverse map),
 * with A in Q20 fixed point (floor(2^20 a)), the coordinates stepped in exact integers, their fractions
 * quantized to 2^-12 px (OpenCV: 1/32) and the tap weights read from a table of Q14 integers (pyref's
 * weight_table), summed in exact integers: the value is a multiple of 2^-14 grey, numpy's given the same A. Taps outside the image read the nearest
 * edge pixel (replicate); coordinates are first clamped to [-2, size + 1] (no finite result changes) and
 * a NaN one counts as -2, so every input is defined. Returns 0, or -1 (out untouched) for NULL pointers,
 * width/height/P <= 0 or stride < width.
 * Cost: when the map's corners keep every tap inside (the tracker's windows), a clamp-free loop of two
 * float coordinates, 4 word loads and 8 dual 16-bit multiply-adds (on a Cortex-M4F; plain integer
 * products elsewhere) and a 64-bit sum per output pixel; other maps take the clamped path (same values,
 * slower). No scratch memory; the table is 32 KB of constants (flash). The instruction counts on the Cortex-M4F
 * and the stack are in docs/figures.md. */
int hf_warp_cubic(const uint8_t *img, int width, int height, int stride, const float A[6], int P, float *out);

#ifdef __cplusplus
}
#endif

#endif
