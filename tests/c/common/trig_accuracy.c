/* Sweep the float runtime trigonometry (firmware_c/common/hf_trig.c) against double libm; tests/c/common/test_trig_c.py
 * reads the printed maxima. A fixed LCG makes the sweep the same on every machine. */
#include <math.h>
#include <stdio.h>

#include "hf_trig.h"

static double ulp_of(double want)
{
    const float w = (float)fabs(want);
    return (double)nextafterf(w, INFINITY) - (double)w;
}

static unsigned next(unsigned s) { return s * 1664525u + 1013904223u; }
static float uniform(unsigned s, float half_range) { return ((float)(s >> 8) / 16777216.0f * 2.0f - 1.0f) * half_range; }

int main(void)
{
    double sin_ulp = 0, cos_ulp = 0, abs_err = 0, atan2_ulp = 0, asin_ulp = 0;
    unsigned s = 1;
    int i;
    for (i = 0; i < 2000000; ++i) {
        float x, y, sn, cs;
        double ws, wc, wa;
        s = next(s);
        x = uniform(s, i < 1000000 ? 4.0f : 6434.0f); /* dense near 0, then the whole exact-reduction range */
        hf_trig_sincos(x, &sn, &cs);
        ws = sin((double)x), wc = cos((double)x);
        if (fabs(ws) > 0.1) sin_ulp = fmax(sin_ulp, fabs(sn - ws) / ulp_of(ws));
        if (fabs(wc) > 0.1) cos_ulp = fmax(cos_ulp, fabs(cs - wc) / ulp_of(wc));
        abs_err = fmax(abs_err, fmax(fabs(sn - ws), fabs(cs - wc)));
        s = next(s);
        y = uniform(s, 10.0f);
        wa = atan2((double)y, (double)x);
        atan2_ulp = fmax(atan2_ulp, fabs(hf_trig_atan2(y, x) - wa) / ulp_of(wa));
        x = uniform(s, 1.0f);
        wa = asin((double)x);
        if (fabs(wa) > 1e-30) asin_ulp = fmax(asin_ulp, fabs(hf_trig_asin(x) - wa) / ulp_of(wa));
    }
    printf("sin_ulp %.4f\ncos_ulp %.4f\nabs_err %.4e\natan2_ulp %.4f\nasin_ulp %.4f\n", sin_ulp, cos_ulp, abs_err,
           atan2_ulp, asin_ulp);
    return 0;
}
