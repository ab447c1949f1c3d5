/* hf_phasecorr.c's Cortex-M4F fast path, included only there (HF_PHASECORR_ASM): the inline-assembly pieces of its
 * per-bin loops (the product and normalization rows, pack_r2's rows, the running maximum), faster than the
 * compiler's code (the M4F instruction budget) and bit-identical to hf_phasecorr.c's portable C. */
#ifndef HF_PHASECORR_M4_H
#define HF_PHASECORR_M4_H

#include "hf_fft.h"

/* The product rows on a Cortex-M4F, two bins a step (one VLDM moves two magnitudes, two bins, two weights;
 * one VSTM two products) after one bin when the count is odd. A bin: M its |F|, (PR, PI) F, G the weight
 * g2[kx], (QR, QI) the reference's phasor as integers, (OR, OI) the product; the C's operations in its order.
 * QSTORE rounds u into the current bytes (T0, T1: two consecutive free registers). */
#define PC_BIN(M, PR, PI, G, QR, QI, OR, OI, QSTORE) \
    "vadd.f32 " M ", " M ", %[add]\n\t" "vdiv.f32 " M ", %[one], " M "\n\t" \
    "vmul.f32 " PR ", " PR ", " M "\n\t" "vmul.f32 " PI ", " PI ", " M "\n\t" QSTORE(PR, PI, OR, OI) \
    "vmul.f32 " G ", %[wr], " G "\n\t" \
    "vmul.f32 " OR ", " PI ", " QR "\n\t" "vmls.f32 " OR ", " PR ", " QI "\n\t" "vmul.f32 " OR ", " OR ", " G "\n\t" \
    "vmul.f32 " OI ", " PR ", " QR "\n\t" "vmla.f32 " OI ", " PI ", " QI "\n\t" "vmul.f32 " OI ", " OI ", " G "\n\t"
#define PC_CVT2(QR, QI) "vcvt.f32.s32 " QR ", " QR "\n\t" "vcvt.f32.s32 " QI ", " QI "\n\t"
/* one 8-bit phasor (128 + 127 u) into s8, s9 */
#define PC_Q8_ONE \
    "ldrb r0, [%[rq]], #1\n\t" "ldrb r1, [%[rq]], #1\n\t" "sub r0, r0, #128\n\t" "sub r1, r1, #128\n\t" \
    "vmov s8, s9, r0, r1\n\t" PC_CVT2("s8", "s9")
/* two into s8 .. s11: one word, each byte's top bit flipped (b ^ 128 is b - 128 as a signed byte). The word
 * is only 2-byte aligned: an unaligned LDR, which a Cortex-M4 does with CCR.UNALIGN_TRP = 0 (the reset
 * default; hf_phasecorr.h), so the rows that use it (HF_PHASECORR_ASM_Q8) need the compiler's unaligned access. */
#define PC_Q8_TWO \
    "ldr r0, [%[rq]], #4\n\t" "eor r0, r0, #0x80808080\n\t" "sxtb r1, r0\n\t" "sxtb r2, r0, ror #8\n\t" \
    "vmov s8, s9, r1, r2\n\t" "sxtb r1, r0, ror #16\n\t" "asr r2, r0, #24\n\t" "vmov s10, s11, r1, r2\n\t" \
    PC_CVT2("s8", "s9") PC_CVT2("s10", "s11")
/* 16-bit phasors (32768 + 32767 u) */
#define PC_Q16_INTO(QR, QI) \
    "ldrh r0, [%[rq]], #2\n\t" "ldrh r1, [%[rq]], #2\n\t" "sub r0, r0, #32768\n\t" "sub r1, r1, #32768\n\t" \
    "vmov " QR ", " QI ", r0, r1\n\t" PC_CVT2(QR, QI)
#define PC_Q16_ONE PC_Q16_INTO("s8", "s9")
#define PC_Q16_TWO PC_Q16_INTO("s8", "s9") PC_Q16_INTO("s10", "s11")
#define PC_NO_STORE(PR, PI, T0, T1)
/* u's rounded integers: (int)(u scale + offset), as the C's conversion (towards zero) */
#define PC_ROUND(PR, PI, T0, T1) \
    "vmul.f32 " T0 ", " PR ", %[qs]\n\t" "vmul.f32 " T1 ", " PI ", %[qs]\n\t" "vadd.f32 " T0 ", " T0 ", %[qo]\n\t" \
    "vadd.f32 " T1 ", " T1 ", %[qo]\n\t" "vcvt.s32.f32 " T0 ", " T0 "\n\t" "vcvt.s32.f32 " T1 ", " T1 "\n\t" \
    "vmov r0, r1, " T0 ", " T1 "\n\t"
#define PC_STORE8(PR, PI, T0, T1) PC_ROUND(PR, PI, T0, T1) "strb r0, [%[cq]], #1\n\t" "strb r1, [%[cq]], #1\n\t"
#define PC_STORE16(PR, PI, T0, T1) PC_ROUND(PR, PI, T0, T1) "strh r0, [%[cq]], #2\n\t" "strh r1, [%[cq]], #2\n\t"
#define PC_PRODUCT_LOOP(QONE, QTWO, QSTORE) \
    "tst %[h], #1\n\t" "beq 2f\n\t" \
    "vldmia %[mag]!, {s0}\n\t" "vldmia %[p], {s2-s3}\n\t" "vldmia %[g2]!, {s6}\n\t" QONE \
    PC_BIN("s0", "s2", "s3", "s6", "s8", "s9", "s12", "s13", QSTORE) \
    "vstmia %[p]!, {s12-s13}\n\t" "subs %[h], %[h], #1\n\t" "beq 3f\n" \
    "2:\n\t" \
    "vldmia %[mag]!, {s0-s1}\n\t" "vldmia %[p], {s2-s5}\n\t" "vldmia %[g2]!, {s6-s7}\n\t" QTWO \
    PC_BIN("s0", "s2", "s3", "s6", "s8", "s9", "s12", "s13", QSTORE) \
    PC_BIN("s1", "s4", "s5", "s7", "s10", "s11", "s14", "s15", QSTORE) \
    "vstmia %[p]!, {s12-s15}\n\t" "subs %[h], %[h], #2\n\t" "bne 2b\n" \
    "3:\n\t"
#define PC_CLOBBERS "r0", "r1", "r2", "s0", "s1", "s2", "s3", "s4", "s5", "s6", "s7", "s8", "s9", "s10", "s11", \
    "s12", "s13", "s14", "s15", "memory", "cc"
/* hf_phasecorr_phasors' rows: u = F / (|F| + add) in place and rounded into cq (QSTORE), two bins a step */
#define PC_NORM(M, PR, PI, T0, T1, QSTORE) \
    "vadd.f32 " M ", " M ", %[add]\n\t" "vdiv.f32 " M ", %[one], " M "\n\t" \
    "vmul.f32 " PR ", " PR ", " M "\n\t" "vmul.f32 " PI ", " PI ", " M "\n\t" QSTORE(PR, PI, T0, T1)
#define PC_NORM_LOOP(QSTORE) \
    "tst %[h], #1\n\t" "beq 2f\n\t" \
    "vldmia %[mag]!, {s0}\n\t" "vldmia %[p], {s2-s3}\n\t" PC_NORM("s0", "s2", "s3", "s12", "s13", QSTORE) \
    "vstmia %[p]!, {s2-s3}\n\t" "subs %[h], %[h], #1\n\t" "beq 3f\n" \
    "2:\n\t" \
    "vldmia %[mag]!, {s0-s1}\n\t" "vldmia %[p], {s2-s5}\n\t" PC_NORM("s0", "s2", "s3", "s12", "s13", QSTORE) \
    PC_NORM("s1", "s4", "s5", "s14", "s15", QSTORE) "vstmia %[p]!, {s2-s5}\n\t" "subs %[h], %[h], #2\n\t" \
    "bne 2b\n" \
    "3:\n\t"

/* One row of pack_r2 (hy: the register with the row's window value): the bytes p[0], p[1], p[32], p[33] to
 * floats, minus the mean, times hy h0 .. hy h3, then the radix-2 sums into a and b; p to the next row. The
 * row offset m = n/2 is the immediate #32: pack_r2 runs only at n = 64 (hf_fft_rows_r2 with n = 32 .. 128),
 * and an immediate keeps the asm within the core registers left with -mno-unaligned-access or a frame
 * pointer. */
#if HF_FFT_MIN_LOG2 < 5 || HF_FFT_MAX_LOG2 > 7
#error "PACK_R2_ROW's offset #32 assumes hf_fft_rows_r2 only at n = 64"
#endif
#define PACK_R2_ROW(hy) \
    "ldrb r0, [%[p]]\n\t" "ldrb r1, [%[p], #1]\n\t" "vmov s0, s1, r0, r1\n\t" \
    "ldrb r0, [%[p], #32]\n\t" "ldrb r1, [%[p], #33]\n\t" "vmov s2, s3, r0, r1\n\t" \
    "vcvt.f32.u32 s0, s0\n\t" "vcvt.f32.u32 s1, s1\n\t" "vcvt.f32.u32 s2, s2\n\t" "vcvt.f32.u32 s3, s3\n\t" \
    "vsub.f32 s0, s0, %[mean]\n\t" "vsub.f32 s1, s1, %[mean]\n\t" "vsub.f32 s2, s2, %[mean]\n\t" \
    "vsub.f32 s3, s3, %[mean]\n\t" \
    "vmul.f32 s5, " hy ", %[h0]\n\t" "vmul.f32 s6, " hy ", %[h1]\n\t" "vmul.f32 s7, " hy ", %[h2]\n\t" \
    "vmul.f32 s8, " hy ", %[h3]\n\t" \
    "vmul.f32 s0, s0, s5\n\t" "vmul.f32 s1, s1, s6\n\t" "vmul.f32 s2, s2, s7\n\t" "vmul.f32 s3, s3, s8\n\t" \
    "vadd.f32 s10, s0, s2\n\t" "vadd.f32 s11, s1, s3\n\t" "vsub.f32 s12, s0, s2\n\t" "vsub.f32 s13, s1, s3\n\t" \
    "vstmia %[a]!, {s10-s11}\n\t" "vstmia %[b]!, {s12-s13}\n\t" "add %[p], %[p], %[stride]\n\t"

/* run_max: compare lane L (register S) with the maximum; a new maximum branches out to label N, back at R */
#define RUN_MAX_CMP(S, N) "vcmpe.f32 " S ", %[m]\n\t" "vmrs APSR_nzcv, fpscr\n\t" "bgt " N "f\n"
#define RUN_MAX_NEW(N, S, L, R) \
    N ":\n\t" "vmov.f32 %[m], " S "\n\t" "mov %[where], %[left]\n\t" "movs %[lane], #" L "\n\t" "b " R "b\n"

#endif
