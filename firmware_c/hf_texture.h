/* TEMPORARY stub header (branch vimp-tracker) until vimp-prims' hf_texture lands. */
#ifndef HF_TEXTURE_H
#define HF_TEXTURE_H

#include <stdint.h>

int hf_texture_select(const uint8_t *img, int width, int height, int stride, int P, int n_windows, float min_score,
                      float rel_score, int origins[][2]);

#endif
