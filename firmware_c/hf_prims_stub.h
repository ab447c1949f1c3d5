/* TEMPORARY stub (branch vimp-tracker) until vimp-prims' hf_camera_distort lands. */
#ifndef HF_PRIMS_STUB_H
#define HF_PRIMS_STUB_H

#include "hf_camera.h"

void hf_camera_distort(const HfCamera *c, float xn, float yn, float *u, float *v);

#endif
