/* Accuracy of the float runtime's own sin/cos/atan2 (static in hf_ekf.c) against double libm.
 * Build: gcc -std=c99 -O2 -ffp-contract=off -Ifirmware_c -Ifirmware_c/generated/float bench/trig_accuracy.c \
 *        firmware_c/generated/float/hf_kernels.c -lm -o /tmp/trig && /tmp/trig
 * Measured (gcc 12, x86-64; the M4F gives the same bits): sin 1.52 ulp, cos 1.55 ulp where |value| > 0.1,
 * 9.2e-8 absolute everywhere, |x| <= 6434; atan2 2.78 ulp. */
#include "hf_ekf.c"
#include <stdio.h>
static double ulp_err(float got, double want) { double u = nextafterf((float)fabs(want), INFINITY) - (float)fabs(want); return fabs((double)got - want) / u; }
int main(void) {
    double ms = 0, mc = 0, ma = 0, abs_s = 0; unsigned s = 1; int i;
    for (i = 0; i < 4000000; ++i) {
        float x, y, sn, cs; s = s * 1664525u + 1013904223u;
        x = ((float)(s >> 8) / 16777216.0f * 2.0f - 1.0f) * (i < 2000000 ? 4.0f : 6434.0f);
        sincos_r(x, &sn, &cs);
        { double e1 = ulp_err(sn, sin((double)x)), e2 = ulp_err(cs, cos((double)x));
          double a1 = fabs(sn - sin((double)x)), a2 = fabs(cs - cos((double)x));
          if (fabs(sin((double)x)) > 0.1 && e1 > ms) ms = e1; if (fabs(cos((double)x)) > 0.1 && e2 > mc) mc = e2;
          if (a1 > abs_s) abs_s = a1; if (a2 > abs_s) abs_s = a2; }
        s = s * 1664525u + 1013904223u; y = ((float)(s >> 8) / 16777216.0f * 2.0f - 1.0f) * 10.0f;
        { double e = ulp_err(atan2_r(y, x), atan2((double)y, (double)x)); if (e > ma) ma = e; }
    }
    printf("sin max %.2f ulp (|sin|>0.1), cos max %.2f ulp (|cos|>0.1), max abs err %.2e, atan2 max %.2f ulp\n", ms, mc, abs_s, ma);
    return 0;
}
