/* TEMPORARY stubs (branch vimp-tracker) until vimp-prims' hf_camera_distort lands. */
#include "hf_prims_stub.h"

void hf_camera_distort(const HfCamera *c, float xn, float yn, float *u, float *v)
{
    *u = xn * c->fu + c->cu;
    *v = yn * c->fv + c->cv;
}

