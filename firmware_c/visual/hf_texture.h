/* hoverfuse visual module: texture-chosen key windows for the improved mode (Shi-Tomasi scores on a
 * half-window grid, greedy choice with a shrinking minimum spacing), the same choice as
 * pyref/vision/texture.py's select_windows. */
#ifndef HF_TEXTURE_H
#define HF_TEXTURE_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define HF_TEXTURE_MAX_WINDOWS 16
#define HF_TEXTURE_MAX_P 128            /* patch sizes 32, 64, 128 (any P in 4..128 works) */
#define HF_TEXTURE_MAX_CANDIDATES 1280  /* 752 x 480: 273 candidates at P = 64, 1260 at P = 32 */
#define HF_TEXTURE_MAX_TILE_COLS 64     /* shared box tiles per row (P % 8 == 0): 22 at 752 x 480, P = 64 */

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
 * Cost: no half-resolution image or gradient buffer: the tensors are summed straight from the pixels (a
 * rolling 3-row cache of 2x2 sums, about 40 integer operations per half-res pixel). For P % 8 == 0 a
 * candidate's box is exactly 2 x 2 tiles of (P/4)^2 on a shared grid, so each tile is summed once (tile
 * rows stream, two rows kept) instead of four times; other P sum each box directly. It runs only when a key
 * is made. Stack: 4 * 1280 (scores) + 2 * 1280 (order) + 2 * 24 * HF_TEXTURE_MAX_TILE_COLS (tile rows) and
 * the box's row cache and column indices; no heap, no globals. The instruction counts on the Cortex-M4F
 * (tests/c/visual/test_texture_c.py) and the stack are in docs/figures.md. */
int hf_texture_select(const uint8_t *img, int width, int height, int stride, int P, int n_windows,
                      float min_score, float rel_score, int origins[][2]);

#ifdef __cplusplus
}
#endif

#endif
