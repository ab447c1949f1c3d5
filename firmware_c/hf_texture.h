/* hoverfuse visual module: texture-chosen key windows for the improved mode (Shi-Tomasi scores on a
 * half-window grid, greedy choice with a shrinking minimum spacing), the same choice as
 * pyref/vision/texture.py's select_windows. */
#ifndef HF_TEXTURE_H
#define HF_TEXTURE_H

#include <stdint.h>

#define HF_TEXTURE_MAX_WINDOWS 16
#define HF_TEXTURE_MAX_P 128            /* patch sizes 32, 64, 128 (any P in 4..128 works) */
#define HF_TEXTURE_MAX_CANDIDATES 1280  /* 752 x 480: 273 candidates at P = 64, 1260 at P = 32 */

/* Writes up to n_windows window corners (x, y) into origins, best-textured first, and returns their
 * count (0 if nothing scores enough); -1 (origins untouched) for NULL pointers, width/height <= 0 or
 * > 32767, stride < width, P outside 4..HF_TEXTURE_MAX_P, n_windows outside 0..HF_TEXTURE_MAX_WINDOWS,
 * non-finite min_score/rel_score, or more than HF_TEXTURE_MAX_CANDIDATES candidates.
 *
 * Candidates: corners x = P/4 + i P/2 <= width - P - P/4 (y alike), row-major. Score: the smaller
 * eigenvalue of the mean structure tensor of the 2x-downsampled image's Sobel gradients (scale 1/8) over
 * the P/2 x P/2 box (anchor P/4, reflect-101 borders: cv2.boxFilter's) at the window centre's half-res
 * pixel. Everything up to the box sums is exact integer arithmetic (2x2 sums, unscaled Sobel, int64 sums);
 * the tensor entries are then rounded to float and the eigenvalue is evaluated with pyref's float32
 * operations in pyref's order, so the scores are bit-identical to pyref's. Kept: score >=
 * max(min_score, rel_score * best). Order: score descending, ties by candidate index. Spacing starts at
 * 0.4 sqrt(width^2 + height^2) / sqrt(n_windows), shrinks by 0.7 per pass while windows are missing and it
 * is >= P/2; a candidate joins if its float distance to every chosen one is >= the spacing.
 *
 * Cost: each candidate's tensor is computed directly from the pixels it needs (no half-resolution image
 * or gradient buffer): per box pixel about 40 integer operations (one 2x2 sum of a rolling 3-row cache,
 * two Sobel sums, three products, three 64-bit accumulations), so (P/2)^2 * 40 per candidate: ~11 M
 * operations for 752 x 480 at P = 64 (273 candidates x 1024 pixels), ~13 M at P = 32 (1260 x 256).
 * It runs only when a key is made. Sorting: heapsort of the candidates, O(n log n); spacing: O(n * 16)
 * per pass, at most 5 passes. Stack: about 4 * 1280 (scores) + 2 * 1280 (order) + 1.1 KB (row cache and
 * column indices) = 8.8 KB; no heap, no globals. */
int hf_texture_select(const uint8_t *img, int width, int height, int stride, int P, int n_windows,
                      float min_score, float rel_score, int origins[][2]);

#endif
