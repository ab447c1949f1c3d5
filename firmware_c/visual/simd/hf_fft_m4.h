/* hf_fft.c's Cortex-M4F fast path, included only there (HF_FFT_ASM): the row butterflies in inline assembly,
 * faster than the compiler's code (the M4F instruction budget) and bit-identical to hf_fft.c's portable C.
 */
#ifndef HF_FFT_M4_H
#define HF_FFT_M4_H

#include "hf_fft.h"

/* On a Cortex-M4F the butterflies' inner loops are written out in assembly, two elements a step: one
 * VLDM/VSTM (with write-back) moves two complex values of a row, so a radix-4 butterfly takes fewer
 * instructions than the compiler's (the M4F budget). Each butterfly does the C loop's float operations in the
 * same order (VMLA/VMLS round the product, then the sum, as the C does without contraction), so both give
 * the same bits; tests/m4f/test_visual_m4f.py checks it. A butterfly's outputs land in its input registers (x0
 * .. x3, two each), s16-s21 are its temporaries. */
#define HF_CLOBBERS "s0", "s1", "s2", "s3", "s4", "s5", "s6", "s7", "s8", "s9", "s10", "s11", "s12", "s13", \
    "s14", "s15", "s16", "s17", "s18", "s19", "s20", "s21", "memory", "cc"
#define VADD(d, a, b) "vadd.f32 " d ", " a ", " b "\n\t"
#define VSUB(d, a, b) "vsub.f32 " d ", " a ", " b "\n\t"
/* (dr, di) = (xr + i xi) (wr + i wi) */
#define CMUL(dr, di, xr, xi, wr, wi) "vmul.f32 " dr ", " xr ", " wr "\n\t" "vmls.f32 " dr ", " xi ", " wi "\n\t" \
    "vmul.f32 " di ", " xr ", " wi "\n\t" "vmla.f32 " di ", " xi ", " wr "\n\t"

/* rows4's butterfly: t1, t2, t3 = x1 w1, x2 w2, x3 w3 (t2, t3 into x1, x2), A, B = x0 +- t1, C = t2 + t3,
 * D = -i (t2 - t3); out A + C, B + D, A - C, B - D. */
#define BF4(x0r, x0i, x1r, x1i, x2r, x2i, x3r, x3i) \
    CMUL("s16", "s17", x1r, x1i, "%[ar]", "%[ai]") CMUL(x1r, x1i, x2r, x2i, "%[br]", "%[bi]") \
    CMUL(x2r, x2i, x3r, x3i, "%[cr]", "%[ci]") \
    VADD("s18", x0r, "s16") VADD("s19", x0i, "s17") VSUB("s20", x0r, "s16") VSUB("s21", x0i, "s17") \
    VSUB(x3r, x1i, x2i) VSUB(x3i, x2r, x1r) VADD(x0r, x1r, x2r) VADD(x0i, x1i, x2i) \
    VSUB(x2r, "s18", x0r) VSUB(x2i, "s19", x0i) VADD(x0r, "s18", x0r) VADD(x0i, "s19", x0i) \
    VADD(x1r, "s20", x3r) VADD(x1i, "s21", x3i) VSUB(x3r, "s20", x3r) VSUB(x3i, "s21", x3i)
/* rows4_unit's: a, b = x0 +- x1, c = x2 + x3, d = -i (x2 - x3); out a + c, b + d, a - c, b - d. */
#define BF4_UNIT(x0r, x0i, x1r, x1i, x2r, x2i, x3r, x3i) \
    VADD("s16", x0r, x1r) VADD("s17", x0i, x1i) VSUB(x1r, x0r, x1r) VSUB(x1i, x0i, x1i) \
    VADD(x0r, x2r, x3r) VADD(x0i, x2i, x3i) VSUB("s18", x2i, x3i) VSUB("s19", x3r, x2r) \
    VSUB(x2r, "s16", x0r) VSUB(x2i, "s17", x0i) VADD(x0r, "s16", x0r) VADD(x0i, "s17", x0i) \
    VSUB(x3r, x1r, "s18") VSUB(x3i, x1i, "s19") VADD(x1r, x1r, "s18") VADD(x1i, x1i, "s19")
/* rows4_dif_unit's is rows4_unit's with x1 and x2 exchanged. */
#define BF4_DIF_UNIT(x0r, x0i, x1r, x1i, x2r, x2i, x3r, x3i) BF4_UNIT(x0r, x0i, x2r, x2i, x1r, x1i, x3r, x3i)
/* rows4_dif's: a, b = x0 +- x2 (b into x2), c = x1 + x3 (into x0), d = -i (x1 - x3), e = a - c; out a + c,
 * e w1, (b + d) w2, (b - d) w3. */
#define BF4_DIF(x0r, x0i, x1r, x1i, x2r, x2i, x3r, x3i) \
    VADD("s16", x0r, x2r) VADD("s17", x0i, x2i) VSUB(x2r, x0r, x2r) VSUB(x2i, x0i, x2i) \
    VADD(x0r, x1r, x3r) VADD(x0i, x1i, x3i) VSUB("s18", x1i, x3i) VSUB("s19", x3r, x1r) \
    VSUB("s20", "s16", x0r) VSUB("s21", "s17", x0i) VADD(x0r, "s16", x0r) VADD(x0i, "s17", x0i) \
    CMUL(x1r, x1i, "s20", "s21", "%[ar]", "%[ai]") \
    VADD("s20", x2r, "s18") VADD("s21", x2i, "s19") VSUB("s16", x2r, "s18") VSUB("s17", x2i, "s19") \
    CMUL(x2r, x2i, "s20", "s21", "%[br]", "%[bi]") CMUL(x3r, x3i, "s16", "s17", "%[cr]", "%[ci]")
/* A butterfly BF down four rows of w > 0 elements: one element first when w is odd, then two a step. */
#define ROWS4_LOOP(BF) \
    "tst %[w], #1\n\t" "beq 2f\n\t" \
    "vldmia %[p0], {s0-s1}\n\t" "vldmia %[p1], {s4-s5}\n\t" "vldmia %[p2], {s8-s9}\n\t" \
    "vldmia %[p3], {s12-s13}\n\t" BF("s0", "s1", "s4", "s5", "s8", "s9", "s12", "s13") \
    "vstmia %[p0]!, {s0-s1}\n\t" "vstmia %[p1]!, {s4-s5}\n\t" "vstmia %[p2]!, {s8-s9}\n\t" \
    "vstmia %[p3]!, {s12-s13}\n\t" "subs %[w], %[w], #1\n\t" "beq 3f\n" \
    "2:\n\t" \
    "vldmia %[p0], {s0-s3}\n\t" "vldmia %[p1], {s4-s7}\n\t" "vldmia %[p2], {s8-s11}\n\t" \
    "vldmia %[p3], {s12-s15}\n\t" BF("s0", "s1", "s4", "s5", "s8", "s9", "s12", "s13") \
    BF("s2", "s3", "s6", "s7", "s10", "s11", "s14", "s15") \
    "vstmia %[p0]!, {s0-s3}\n\t" "vstmia %[p1]!, {s4-s7}\n\t" "vstmia %[p2]!, {s8-s11}\n\t" \
    "vstmia %[p3]!, {s12-s15}\n\t" "subs %[w], %[w], #2\n\t" "bne 2b\n" \
    "3:\n\t"
#define ROWS4_OUT [p0] "+r"(p0), [p1] "+r"(p1), [p2] "+r"(p2), [p3] "+r"(p3), [w] "+r"(w)
#define ROWS4_TWIDDLES [ar] "t"(w1.re), [ai] "t"(w1.im), [br] "t"(w2.re), [bi] "t"(w2.im), [cr] "t"(w3.re), \
    [ci] "t"(w3.im)

static void rows4_asm(HfFftComplex *p0, HfFftComplex *p1, HfFftComplex *p2, HfFftComplex *p3, int w, HfFftComplex w1,
                      HfFftComplex w2, HfFftComplex w3)
{
    __asm__ volatile(ROWS4_LOOP(BF4) : ROWS4_OUT : ROWS4_TWIDDLES : HF_CLOBBERS);
}

static void rows4_unit_asm(HfFftComplex *p0, HfFftComplex *p1, HfFftComplex *p2, HfFftComplex *p3, int w)
{
    __asm__ volatile(ROWS4_LOOP(BF4_UNIT) : ROWS4_OUT : : HF_CLOBBERS);
}

static void rows4_dif_asm(HfFftComplex *p0, HfFftComplex *p1, HfFftComplex *p2, HfFftComplex *p3, int w, HfFftComplex w1,
                          HfFftComplex w2, HfFftComplex w3)
{
    __asm__ volatile(ROWS4_LOOP(BF4_DIF) : ROWS4_OUT : ROWS4_TWIDDLES : HF_CLOBBERS);
}

static void rows4_dif_unit_asm(HfFftComplex *p0, HfFftComplex *p1, HfFftComplex *p2, HfFftComplex *p3, int w)
{
    __asm__ volatile(ROWS4_LOOP(BF4_DIF_UNIT) : ROWS4_OUT : : HF_CLOBBERS);
}

/* a, b = a + b, a - b down two rows of w > 0 elements, two a step after an odd one. */
static void rows2_asm(HfFftComplex *a, HfFftComplex *b, int w)
{
    __asm__ volatile(
        "tst %[w], #1\n\t"
        "beq 2f\n\t"
        "vldmia %[a], {s0-s1}\n\t"
        "vldmia %[b], {s4-s5}\n\t"
        VADD("s16", "s0", "s4") VADD("s17", "s1", "s5") VSUB("s4", "s0", "s4") VSUB("s5", "s1", "s5")
        "vstmia %[a]!, {s16-s17}\n\t"
        "vstmia %[b]!, {s4-s5}\n\t"
        "subs %[w], %[w], #1\n\t"
        "beq 3f\n"
        "2:\n\t"
        "vldmia %[a], {s0-s3}\n\t"
        "vldmia %[b], {s4-s7}\n\t"
        VADD("s16", "s0", "s4") VADD("s17", "s1", "s5") VSUB("s4", "s0", "s4") VSUB("s5", "s1", "s5")
        VADD("s18", "s2", "s6") VADD("s19", "s3", "s7") VSUB("s6", "s2", "s6") VSUB("s7", "s3", "s7")
        "vstmia %[a]!, {s16-s19}\n\t"
        "vstmia %[b]!, {s4-s7}\n\t"
        "subs %[w], %[w], #2\n\t"
        "bne 2b\n"
        "3:\n\t"
        : [a] "+r"(a), [b] "+r"(b), [w] "+r"(w)
        :
        : HF_CLOBBERS);
}

#endif
