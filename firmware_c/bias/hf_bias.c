/* hoverfuse bias-aware runtime: validation, rest detection and state handling around the generated
 * kernels of hf_bias_kernels.c (model/bias_ekf.py; docs/bias_filter.md). */
#include "hf_bias.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#include "hf_bias_kernels.h"
#include "hf_macros.h"
#include "hf_trig.h"

/* Compile out the gyro+accel-bias model (-DHF_BIAS_WITH_ACCEL_BIAS=0) or the gyro-bias model
 * (-DHF_BIAS_WITH_GYRO_BIAS=0) when a build needs only one; hf_bias_setup refuses a model compiled out. */
#ifndef HF_BIAS_WITH_ACCEL_BIAS
#define HF_BIAS_WITH_ACCEL_BIAS 1
#endif
#ifndef HF_BIAS_WITH_GYRO_BIAS
#define HF_BIAS_WITH_GYRO_BIAS 1
#endif
#if !HF_BIAS_WITH_ACCEL_BIAS && !HF_BIAS_WITH_GYRO_BIAS
#error "hf_bias.c: at least one model must be compiled in"
#endif

/* Small helpers on the per-sample path: -Os would call them (a call and its register saves cost more than
 * their bodies). */
#if defined(__GNUC__)
#define HF_INLINE inline __attribute__((always_inline))
#define HF_NOINLINE __attribute__((noinline))
#else
#define HF_INLINE inline
#define HF_NOINLINE
#endif

/* The kernels take the state as one array: the named fields must sit where model/bias_ekf.py puts them. */
HF_STATIC_ASSERT(q_at_0, offsetof(HfBiasState, q) == 0);
HF_STATIC_ASSERT(gyro_bias_at_4, offsetof(HfBiasState, gyro_bias) == 4 * sizeof(hf_real));
HF_STATIC_ASSERT(gravity_lp_at_7, offsetof(HfBiasState, gravity_lp) == 7 * sizeof(hf_real));
HF_STATIC_ASSERT(accel_bias_at_10, offsetof(HfBiasState, accel_bias) == 10 * sizeof(hf_real));
HF_STATIC_ASSERT(P_at_13, offsetof(HfBiasState, P) == 13 * sizeof(hf_real));
HF_STATIC_ASSERT(state_size, sizeof(HfBiasState) == (13 + HF_BIAS_P_MAX) * sizeof(hf_real));
HF_STATIC_ASSERT(accel_d, sizeof(HfBiasAccelInnovation) == 10 * sizeof(hf_real));
HF_STATIC_ASSERT(heading_d, sizeof(HfBiasHeadingInnovation) == 6 * sizeof(hf_real));
HF_STATIC_ASSERT(at_rest_after_still_time,
              offsetof(HfBiasRest, at_rest) == offsetof(HfBiasRest, still_time) + sizeof(hf_real));

const HfBiasSettings hf_bias_default_settings = {
    HF_BIAS_WITH_GYRO_BIAS ? HF_BIAS_MODEL_GYRO_BIAS : HF_BIAS_MODEL_GYRO_ACCEL_BIAS, /* the model a build has */
    HF_R(1.7e-4),  /* gyro_noise_density: ADIS16448-class */
    HF_R(1e-4),    /* gyro_random_walk */
    HF_R(0.02),    /* gyro_bias_sigma */
    HF_R(1e-3),    /* accel_random_walk */
    HF_R(0.05),    /* accel_bias_sigma */
    HF_R(0.2),     /* accel_sigma: tuned on the 4 BROAD trials (0.5: 0.562 deg mean, 0.2: 0.525) */
    HF_R(3.0),     /* accel_tau: VQF's tau_acc */
    HF_R(1.0),     /* dynamic_sigma */
    HF_R(2.0),     /* dynamic_threshold */
    HF_R(0.05),    /* heading_sigma */
    HF_R(0.5),     /* rest_tau */
    HF_R(0.035),   /* rest_gyro_threshold: 2 deg/s, as VQF */
    HF_R(0.5),     /* rest_accel_threshold: as VQF */
    HF_R(1.5),     /* rest_time: as VQF */
    HF_R(0.005),   /* rest_sigma: about twice an ADIS16448-class per-sample rate noise at 200 Hz */
    HF_R(9.81),    /* gravity */
    HF_R(0.05),    /* initial_tilt_sigma */
    HF_R(0.05),    /* initial_yaw_sigma */
    HF_R(0.1),     /* dt_max */
    HF_R(35.0),    /* gyro_max */
    HF_R(160.0),   /* accel_max */
    HF_R(0.0),     /* accel_innovation_gate: off */
    HF_R(0.0),     /* heading_innovation_gate: off */
    HF_R(1.0),     /* spread_tau: a few rotor-speed changes long */
    HF_R(1.0),     /* level_time */
    HF_R(0.5),     /* accel_bias_yaw_rate: a 1.5 rad turn within accel_tau, not fitted to any data */
};

/* The words of a value, shifted left by one: the sign gone, so for a positive max |x| <= max exactly when
 * bits2(x) <= bits2(max) as unsigned integers, and a NaN's bits2 is above every other value's, +Inf's too. */
#ifdef HF_DOUBLE
typedef uint64_t hf_bits;
typedef int64_t hf_sbits;
#else
typedef uint32_t hf_bits;
typedef int32_t hf_sbits;
#endif
HF_STATIC_ASSERT(bits_of_a_real, sizeof(hf_bits) == sizeof(hf_real) && sizeof(hf_sbits) == sizeof(hf_real));
static HF_INLINE hf_bits bits(hf_real x)
{
    hf_bits u;
    memcpy(&u, &x, sizeof(u));
    return u;
}
static HF_INLINE hf_bits bits2(hf_real x) { return bits(x) << 1; }

/* 0 < x <= HF_MAX: the bits of a positive finite value are 1 .. bits(HF_MAX), a negative one's have the
 * sign bit set, a NaN's or +Inf's are above. */
static HF_INLINE int positive_finite(hf_real x) { return bits(x) - 1u < bits(HF_MAX); }

/* |v_i| <= max (a positive max), on the bits: false for a NaN too, so in range means finite. */
static HF_INLINE int within(const hf_real *v, hf_real max)
{
    const hf_bits m = bits2(max);
    return bits2(v[0]) <= m && bits2(v[1]) <= m && bits2(v[2]) <= m;
}

/* |v_i| <= max for n values (so finite: max = HF_MAX is isfinite's test). */
static int all_within(const hf_real *v, int n, hf_real max)
{
    const hf_bits m = bits2(max);
    int i;
    for (i = 0; i < n; ++i) {
        if (bits2(v[i]) > m) {
            return 0;
        }
    }
    return 1;
}

/* The settings that must be positive, by offset (a table and a loop: a third of the text of 21 tests);
 * the two gates after them may be 0 (off). */
#define SETTING(name) (unsigned char)offsetof(HfBiasSettings, name)
static const unsigned char positive_settings[] = {
    SETTING(gyro_noise_density), SETTING(gyro_random_walk), SETTING(gyro_bias_sigma),
    SETTING(accel_random_walk), SETTING(accel_bias_sigma), SETTING(accel_sigma), SETTING(accel_tau),
    SETTING(dynamic_sigma), SETTING(dynamic_threshold), SETTING(heading_sigma), SETTING(rest_tau),
    SETTING(rest_gyro_threshold), SETTING(rest_accel_threshold), SETTING(rest_time), SETTING(rest_sigma),
    SETTING(gravity), SETTING(initial_tilt_sigma), SETTING(initial_yaw_sigma), SETTING(dt_max),
    SETTING(gyro_max), SETTING(accel_max), SETTING(spread_tau), SETTING(accel_bias_yaw_rate)};
HF_STATIC_ASSERT(settings_fit_a_byte, sizeof(HfBiasSettings) < 256);

static hf_real setting(const HfBiasSettings *s, unsigned char offset)
{
    hf_real v;
    memcpy(&v, (const unsigned char *)s + offset, sizeof(v));
    return v;
}

HfStatus hf_bias_settings_check(const HfBiasSettings *s)
{
    size_t i;
    if (s == NULL || (s->model != HF_BIAS_MODEL_GYRO_BIAS && s->model != HF_BIAS_MODEL_GYRO_ACCEL_BIAS) ||
        (s->model == HF_BIAS_MODEL_GYRO_ACCEL_BIAS && !HF_BIAS_WITH_ACCEL_BIAS) ||
        (s->model == HF_BIAS_MODEL_GYRO_BIAS && !HF_BIAS_WITH_GYRO_BIAS)) {
        return HF_ERR_ARG;
    }
    for (i = 0; i < sizeof(positive_settings); ++i) {
        const hf_real v = setting(s, positive_settings[i]);
        if (!(v > HF_R(0.0) && v <= HF_MAX)) {
            return HF_ERR_ARG;
        }
    }
    if (!(s->accel_innovation_gate >= HF_R(0.0) && s->accel_innovation_gate <= HF_MAX &&
          s->heading_innovation_gate >= HF_R(0.0) && s->heading_innovation_gate <= HF_MAX &&
          s->level_time >= HF_R(0.0) && s->level_time <= HF_MAX)) {
        return HF_ERR_ARG;
    }
    return HF_OK;
}

static void derive_constants(HfBiasConstants *c, const HfBiasSettings *s)
{
    c->noise[0] = s->gyro_random_walk * s->gyro_random_walk;
    c->noise[1] = c->noise[0] / (HF_R(2.0) * s->gyro_bias_sigma * s->gyro_bias_sigma);
    c->noise[2] = s->accel_random_walk * s->accel_random_walk;
    c->noise[3] = c->noise[2] / (HF_R(2.0) * s->accel_bias_sigma * s->accel_bias_sigma);
    c->gyro_density2 = s->gyro_noise_density * s->gyro_noise_density;
    c->rest_var = s->rest_sigma * s->rest_sigma;
    c->rest_gyro2 = s->rest_gyro_threshold * s->rest_gyro_threshold;
    c->rest_accel2 = s->rest_accel_threshold * s->rest_accel_threshold;
    c->accel_var = s->accel_sigma * s->accel_sigma;
    c->dynamic_weight = HF_R(1.0) / (s->dynamic_sigma * s->dynamic_sigma);
    c->dynamic2_threshold = s->dynamic_threshold * s->dynamic_threshold;
}

HfStatus hf_bias_setup(HfBias *f, const HfBiasSettings *settings)
{
    const HfBiasSettings *s = settings != NULL ? settings : &hf_bias_default_settings;
    if (f == NULL || hf_bias_settings_check(s) != HF_OK) {
        return HF_ERR_ARG;
    }
    memset(f, 0, sizeof(*f));
    f->settings = *s;
    derive_constants(&f->constants, s);
    f->scratch.par[0] = f->constants.accel_var; /* the accel kernel's parameters but the filter gain */
    f->scratch.par[2] = s->gravity;
    f->scratch.par[3] = f->constants.dynamic_weight;
    return HF_OK;
}

static int n_error(const HfBias *f)
{
    if (!HF_BIAS_WITH_GYRO_BIAS) {
        return 9;
    }
    return HF_BIAS_WITH_ACCEL_BIAS && f->settings.model == HF_BIAS_MODEL_GYRO_ACCEL_BIAS ? 9 : 6;
}
static int initialized(const HfBias *f) { return (f->flags & HF_BIAS_FLAG_INITIALIZED) != 0u; }

/* Kernel dispatch on the model (direct calls, so the stack analysis sees every callee). */
#if !HF_BIAS_WITH_GYRO_BIAS
#define KERNEL(f, name, ...) hfk_bias_##name##_ga(__VA_ARGS__)
#elif HF_BIAS_WITH_ACCEL_BIAS
#define KERNEL(f, name, ...)                                                                                  \
    do {                                                                                                      \
        if ((f)->settings.model == HF_BIAS_MODEL_GYRO_ACCEL_BIAS) {                                                \
            hfk_bias_##name##_ga(__VA_ARGS__);                                                                \
        } else {                                                                                              \
            hfk_bias_##name##_g(__VA_ARGS__);                                                                 \
        }                                                                                                     \
    } while (0)
#else
#define KERNEL(f, name, ...) hfk_bias_##name##_g(__VA_ARGS__)
#endif

static int n_upper(int n) { return n * (n + 1) / 2; }

/* Finiteness of many values with one branch: a sum is NaN or +-Inf when a term is, and z - z is 0 only for
 * a finite z. (A sum of finite values overflows only beyond 1e38 / n, which no healthy state or innovation
 * reaches; such a value is refused.) Sums of three, written out: a loop costs 5 instructions a value. */
#define SUM3(v) ((v)[0] + (v)[1] + (v)[2])
static int finite_sum(hf_real z) { return z - z == HF_R(0.0); }

/* Eight words, copied by struct assignment (ldm/stm on the M4F). C99 6.5p7 allows the access of hf_real
 * objects through a struct of hf_real. */
typedef struct {
    hf_real w[8];
} Block;

/*
 * The health test of a step's result, as the 4-state filter's (hf_ekf.c): q unit, b_g, v and b_a finite,
 * and the n x n P safely positive definite: P00 positive and finite, each further LDL^T pivot (generated,
 * straight-line) at least HF_PIVOT_MIN of its diagonal entry. Every entry of P enters the last pivot, so
 * a NaN or Inf anywhere in P fails too (comparisons with NaN are false). also_finite must be finite too
 * (the fused step's innovation sum; 0 elsewhere): a sum is finite only when its terms are.
 */
static int healthy(const HfBias *f, const HfBiasState *x, hf_real also_finite)
{
    const hf_real *q = x->q, *P = x->P;
    const hf_real qq = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
    hf_real d[HF_BIAS_N_MAX];
    if (!(hf_fabs(qq - HF_R(1.0)) <= HF_NORM_TOL) ||
        !finite_sum(also_finite + SUM3(x->gyro_bias) + SUM3(x->gravity_lp) + SUM3(x->accel_bias))) {
        return 0;
    }
    KERNEL(f, pivots, x->q, d);
    if (!positive_finite(d[0])) {
        return 0;
    }
/* Pivot i against P_ii, at offset k of the upper triangle; written out per model (a loop costs 4 more
 * instructions a pivot). */
#define PIVOT_OK(i, k) (d[i] > HF_PIVOT_MIN * P[k])
    if (n_error(f) == 6) {
        return PIVOT_OK(1, 6) && PIVOT_OK(2, 11) && PIVOT_OK(3, 15) && PIVOT_OK(4, 18) && PIVOT_OK(5, 20);
    }
    return PIVOT_OK(1, 9) && PIVOT_OK(2, 17) && PIVOT_OK(3, 24) && PIVOT_OK(4, 30) && PIVOT_OK(5, 35) &&
           PIVOT_OK(6, 39) && PIVOT_OK(7, 42) && PIVOT_OK(8, 44);
#undef PIVOT_OK
}

/* The words of a state the model uses (q, b_g, v, b_a, its part of P: 34 or 58) as copies of eight-word
 * blocks (ldm/stm, no loop or call: a third of a word loop's instructions), then the last two. */
static void copy_state(HfBiasState *dst, const HfBiasState *src, int n)
{
    Block *d = (Block *)(void *)dst;
    const Block *s = (const Block *)(const void *)src;
    d[0] = s[0];
    d[1] = s[1];
    d[2] = s[2];
    d[3] = s[3];
    if (n == 9) { /* 7 blocks and 2 words: 13 + 45 */
        d[4] = s[4];
        d[5] = s[5];
        d[6] = s[6];
        dst->P[43] = src->P[43];
        dst->P[44] = src->P[44];
    } else { /* 4 blocks and 2 words: 13 + 21 */
        dst->P[19] = src->P[19];
        dst->P[20] = src->P[20];
    }
}

/* Adopt a healthy result: only the words the model uses (q, b_g, v, b_a, its part of P; the others stay 0,
 * which hf_bias_set_state checks of a restored state). The one caller of healthy, so it is inlined. */
static HfStatus commit(HfBias *f, const HfBiasState *x, hf_real also_finite)
{
    if (!healthy(f, x, also_finite)) {
        return HF_ERR_NUMERIC;
    }
    copy_state(&f->state, x, n_error(f));
    return HF_OK;
}

/* A measurement's three values: HF_OK when each |v_i| <= max, else HF_ERR_NONFINITE before HF_ERR_RANGE
 * (hf_ekf.h's order). */
static HF_INLINE HfStatus check3(const hf_real v[3], hf_real max)
{
    if (within(v, max)) {
        return HF_OK;
    }
    return all_within(v, 3, HF_MAX) ? HF_ERR_RANGE : HF_ERR_NONFINITE;
}

static HfStatus check_accel(const HfBias *f, const hf_real acc[3])
{
    const HfStatus status = check3(acc, f->settings.accel_max);
    if (status != HF_OK) {
        return status;
    }
    return acc[0] == HF_R(0.0) && acc[1] == HF_R(0.0) && acc[2] == HF_R(0.0) ? HF_ERR_ZERO_ACCEL : HF_OK;
}

/* First-order low-pass step with the backward-Euler gain dt/(tau + dt) (no exp): lp += g (x - lp). */
static HF_INLINE void low_pass(hf_real lp[3], const hf_real x[3], hf_real gain)
{
    lp[0] += gain * (x[0] - lp[0]); /* written out: -Os keeps a loop (3 instructions a value more) */
    lp[1] += gain * (x[1] - lp[1]);
    lp[2] += gain * (x[2] - lp[2]);
}

static hf_real dist2(const hf_real a[3], const hf_real b[3])
{
    const hf_real d0 = a[0] - b[0], d1 = a[1] - b[1], d2 = a[2] - b[2];
    return d0 * d0 + d1 * d1 + d2 * d2;
}

static HfStatus start(HfBias *f, const hf_real acc[3], hf_real yaw, int keep)
{
    const HfBiasSettings *s = &f->settings;
    const int n = n_error(f);
    hf_real half[6], var[4], a_c[3];
    const int bias_rows = 3 * n - 3; /* where row 3 (the first bias row) of P's upper triangle starts */
    HfBiasState *x = &f->scratch.x;
    int i;
    HfStatus status;
    if (!isfinite(yaw)) {
        return HF_ERR_NONFINITE;
    }
    status = check_accel(f, acc); /* a non-finite acc: HF_ERR_NONFINITE before its range */
    if (status != HF_OK) {
        return status;
    }
    for (i = 0; i < 3; ++i) {
        a_c[i] = keep ? acc[i] - f->state.accel_bias[i] : acc[i];
    }
    hf_trig_sincos(HF_R(0.5) * hf_trig_atan2(acc[1], acc[2]), &half[1], &half[0]);
    hf_trig_sincos(HF_R(0.5) * hf_trig_atan2(-acc[0], hf_sqrt(acc[1] * acc[1] + acc[2] * acc[2])), &half[3], &half[2]);
    hf_trig_sincos(HF_R(0.5) * yaw, &half[5], &half[4]);
    var[0] = s->initial_tilt_sigma * s->initial_tilt_sigma;
    var[1] = s->initial_yaw_sigma * s->initial_yaw_sigma;
    var[2] = s->gyro_bias_sigma * s->gyro_bias_sigma;
    var[3] = s->accel_bias_sigma * s->accel_bias_sigma;
    KERNEL(f, init, half, a_c, var, x->q); /* every word of the model's state (structural zeros too) */
    if (keep) { /* the biases and their block of P; their correlations with the old attitude are dropped */
        memcpy(x->gyro_bias, f->state.gyro_bias, sizeof(x->gyro_bias));
        memcpy(x->accel_bias, f->state.accel_bias, sizeof(x->accel_bias));
        memcpy(x->P + bias_rows, f->state.P + bias_rows, (size_t)(n_upper(n) - bias_rows) * sizeof(hf_real));
    }
    if (commit(f, x, HF_R(0.0)) != HF_OK) {
        return HF_ERR_NUMERIC;
    }
    memset(&f->rest, 0, sizeof(f->rest));
    memcpy(f->rest.accel_lp, a_c, sizeof(a_c));
    f->last_dt = HF_R(0.0);
    f->dynamic2 = HF_R(0.0);
    f->spread2 = HF_R(0.0);
    f->gyro_spread2 = HF_R(0.0);
    f->gyro_count = 0u;
    memcpy(f->accel_prev, a_c, sizeof(a_c));
    f->level_elapsed = HF_R(0.0);
    f->level_sum2 = HF_R(0.0);
    f->level_count = s->level_time > HF_R(0.0) ? 1u : 0u; /* the init sample is the window's first */
    f->yaw_excitation = HF_R(0.0);
    f->accel_bias_learning = 0u;
    memset(&f->counters, 0, sizeof(f->counters));
    f->flags = HF_BIAS_FLAG_INITIALIZED | (f->level_count ? HF_BIAS_FLAG_LEVELLING : 0u);
    return HF_OK;
}

HfStatus hf_bias_init(HfBias *f, const hf_real acc[3], hf_real yaw)
{
    return f == NULL || acc == NULL ? HF_ERR_ARG : start(f, acc, yaw, 0);
}

HfStatus hf_bias_restart(HfBias *f, const hf_real acc[3], hf_real yaw)
{
    if (f == NULL || acc == NULL) {
        return HF_ERR_ARG;
    }
    return start(f, acc, yaw, initialized(f));
}

static HfStatus check_gyro(const HfBias *f, const hf_real gyro[3], hf_real dt)
{
    const HfStatus status = check3(gyro, f->settings.gyro_max);
    const int dt_ok = bits(dt) - 1u < bits(f->settings.dt_max); /* 0 < dt <= dt_max: false for a NaN */
    if (status == HF_OK && dt_ok) {
        return HF_OK;
    }
    if (status == HF_ERR_NONFINITE || !isfinite(dt)) {
        return HF_ERR_NONFINITE;
    }
    return dt_ok ? status : HF_ERR_DT;
}

/* The gyro half of the rest detector on the bias-corrected rate w: still only while w stays near its
 * low-pass and the low-pass near zero. */
static void rest_gyro(HfBiasRest *r, const HfBias *f, const hf_real w[3], hf_real dt)
{
    const hf_real th2 = f->constants.rest_gyro2;
    low_pass(r->gyro_lp, w, dt / (f->settings.rest_tau + dt));
    if (dist2(w, r->gyro_lp) >= th2 ||
        r->gyro_lp[0] * r->gyro_lp[0] + r->gyro_lp[1] * r->gyro_lp[1] + r->gyro_lp[2] * r->gyro_lp[2] >= th2) {
        /* still_time and at_rest 0 with one store pair (two stores beyond vstr's reach cost 5) */
        memset((unsigned char *)r + offsetof(HfBiasRest, still_time), 0, sizeof(r->still_time) + sizeof(r->at_rest));
    }
}

/* The accelerometer half: a (bias-corrected) near its low-pass for rest_time seconds means rest. */
static void rest_accel(HfBiasRest *r, const HfBias *f, const hf_real a[3], hf_real dt)
{
    const HfBiasSettings *s = &f->settings;
    low_pass(r->accel_lp, a, dt / (s->rest_tau + dt));
    if (dist2(a, r->accel_lp) >= f->constants.rest_accel2) {
        r->still_time = HF_R(0.0);
        r->at_rest = 0u;
        return;
    }
    if (r->still_time < s->rest_time) {
        r->still_time += dt;
    }
    if (r->still_time >= s->rest_time) {
        r->at_rest = 1u;
    }
}

/* Index of P[i][j], i <= j, in the upper triangle of the 9 x 9 P (row by row). */
static HF_INLINE int upper9(int i, int j) { return i * 9 - i * (i - 1) / 2 + (j - i); }

/* Row a of the unlearnt b_a axes' block of P (b >= a, both unlearnt) back to P_from's. */
static HF_INLINE void unlearnt_row_kept(uint32_t learning, int a, const hf_real *P_from, hf_real *P_to)
{
    int b;
    for (b = a; b < 3; ++b) {
        if (!(learning & (1u << b))) {
            P_to[upper9(6 + a, 6 + b)] = P_from[upper9(6 + a, 6 + b)];
        }
    }
}

/* A one-row update (the zero-rate's components, the heading) made a consider update of the b_a axes the
 * last accel update did not learn: for one row the Joseph form of the gain without those rows differs from
 * the row kernel's P - c c^T / s only in their block, which keeps P's; their correction stays. */
static HF_NOINLINE void unlearnt_kept(uint32_t learning, const hf_real *P_from, hf_real *P_to,
                                       const hf_real *delta_from, hf_real *delta_to)
{
    int a;
    for (a = 0; a < 3; ++a) {
        if (!(learning & (1u << a))) {
            delta_to[6 + a] = delta_from[6 + a];
            unlearnt_row_kept(learning, a, P_from, P_to);
        }
    }
}

/* The callers' test, inline: the gyro-bias model and an accel-bias model learning every axis pay only it. */
static HF_INLINE void keep_unlearnt(const HfBias *f, const hf_real *P_from, hf_real *P_to, const hf_real *delta_from,
                                    hf_real *delta_to)
{
    if (n_error(f) == 9 && f->accel_bias_learning != 7u) {
        unlearnt_kept(f->accel_bias_learning, P_from, P_to, delta_from, delta_to);
    }
}

/* Column k of the n x n symmetric P from its upper triangle (row by row): P[a][k] for a < k, then row k. */
static void gather_column(const hf_real *P, int n, int k, hf_real *c)
{
    int a, i = k;
    for (a = 0; a < k; ++a) {
        c[a] = P[i];
        i += n - a - 1; /* (a, k) to (a + 1, k) */
    }
    for (a = k; a < n; ++a) {
        c[a] = P[i++];
    }
}

/* The zero-rate update of the state into out, scratch.spare (z = gyro, h = b_g, H = [0, I, 0]): the generated
 * row kernel once per component on column 3 + i of P, P and the correction alternating between buffers
 * (scratch.x is free before the prediction; the kernels' arguments never overlap), then the correction
 * injected into q and the biases (docs/bias_filter.md). Cold (rest only): one kernel for the three rows
 * instead of a whole zero-rate kernel's text. */
static HF_NOINLINE void zero_rate(HfBias *f, const hf_real gyro[3], HfBiasState *out)
{
    const int n = n_error(f);
    hf_real c[HF_BIAS_N_MAX], delta[2][HF_BIAS_N_MAX] = {{HF_R(0.0)}};
    hf_real *const P_to[3] = {out->P, f->scratch.x.P, out->P}; /* ends in out */
    const hf_real *P = f->state.P;
    int i;
    for (i = 0; i < 3; ++i) {
        const hf_real *from = delta[i & 1];
        const hf_real nu = (gyro[i] - f->state.gyro_bias[i]) - from[3 + i];
        gather_column(P, n, 3 + i, c);
        KERNEL(f, row, P, c, c[3 + i], f->constants.rest_var, nu, from, P_to[i], delta[(i + 1) & 1]);
        keep_unlearnt(f, P, P_to[i], from, delta[(i + 1) & 1]);
        P = P_to[i];
    }
    KERNEL(f, inject, f->state.q, delta[1], out->q);
}

/* The prediction of a checked sample into the scratch: the rest detector's gyro half in scratch.detector,
 * at rest the zero-rate update (into scratch.spare), the prediction into scratch.x. */
static void propagate(HfBias *f, const hf_real gyro[3], hf_real dt)
{
    const HfBiasConstants *c = &f->constants;
    const hf_real *from = f->state.q;
    hf_real w[3];
    HfBiasRest *rest = &f->scratch.detector;
    w[0] = gyro[0] - f->state.gyro_bias[0];
    w[1] = gyro[1] - f->state.gyro_bias[1];
    w[2] = gyro[2] - f->state.gyro_bias[2];
    *rest = f->rest;
    rest_gyro(rest, f, w, dt);
    if (rest->at_rest) { /* still: the gyro reads its bias (the zero-rate update), then the prediction */
        zero_rate(f, gyro, &f->scratch.spare);
        from = f->scratch.spare.q;
    }
    KERNEL(f, predict, from, gyro, dt, c->gyro_density2 / dt + f->gyro_spread2, c->noise, f->scratch.x.q);
    /* the gyro's spread from its second difference (white noise s^2 per axis gives 18 s^2; a turn's rate
     * ramp nothing, where the first difference took BROAD's hand-held angular accelerations for noise) */
    f->scratch.gyro_spread2 = f->gyro_spread2;
    if (f->gyro_count >= 2u) {
        const hf_real e0 = gyro[0] - HF_R(2.0) * f->gyro_prev[0] + f->gyro_prev2[0];
        const hf_real e1 = gyro[1] - HF_R(2.0) * f->gyro_prev[1] + f->gyro_prev2[1];
        const hf_real e2 = gyro[2] - HF_R(2.0) * f->gyro_prev[2] + f->gyro_prev2[2];
        f->scratch.gyro_spread2 += dt / (f->settings.spread_tau + dt) *
                                   ((e0 * e0 + e1 * e1 + e2 * e2) / HF_R(18.0) - f->gyro_spread2);
    }
}

/* What an adopted prediction records besides the state and the rest detector: at_rest is the detector's
 * after the sample's gyro half (the one the prediction used). */
/* The gyro spread and the last two samples of an adopted prediction. */
static void gyro_recorded(HfBias *f, const hf_real gyro[3])
{
    f->gyro_spread2 = f->scratch.gyro_spread2;
    memcpy(f->gyro_prev2, f->gyro_prev, sizeof(f->gyro_prev2));
    memcpy(f->gyro_prev, gyro, sizeof(f->gyro_prev));
    f->gyro_count = f->gyro_count < 2u ? f->gyro_count + 1u : 2u;
}

static void predicted(HfBias *f, const hf_real gyro[3], hf_real dt, uint32_t at_rest)
{
    gyro_recorded(f, gyro);
    f->last_dt = dt;
    f->counters.rest_updates += at_rest;
    f->flags = at_rest ? (f->flags | HF_BIAS_FLAG_REST) : (f->flags & ~HF_BIAS_FLAG_REST);
}

static HfStatus predict(HfBias *f, const hf_real gyro[3], hf_real dt)
{
    HfStatus status = check_gyro(f, gyro, dt);
    if (status != HF_OK) {
        return status;
    }
    propagate(f, gyro, dt);
    status = commit(f, &f->scratch.x, HF_R(0.0));
    if (status != HF_OK) {
        return status;
    }
    f->rest = f->scratch.detector;
    predicted(f, gyro, dt, f->rest.at_rest);
    return HF_OK;
}

HfStatus hf_bias_predict(HfBias *f, const hf_real gyro[3], hf_real dt)
{
    if (f == NULL || gyro == NULL) {
        return HF_ERR_ARG;
    }
    return initialized(f) ? predict(f, gyro, dt) : HF_ERR_NOT_INITIALIZED;
}

/* Which b_a axes the accel update may learn (docs/bias_filter.md "Learning b_a where it is observable"):
 * only while the force is steady (the rest detector's fast low-pass within rest_accel_threshold of the
 * pre-filter), and there gravity tells a body-fixed b_a from a world-fixed tilt only along the vertical, so an axis within 15 deg
 * of it (|R(q)_2i| > cos 15 deg, as PX4 EKF2 without aiding), and every axis while the yaw turns the body
 * (the yaw excitation: |u . lp(w)| low-passed over accel_tau, u the body's vertical, at least
 * accel_bias_yaw_rate). Into w's excitation and learning bits; u out. Cold: the model with b_a only. */
static HF_NOINLINE void accel_bias_observable(const HfBias *f, HfBiasScratch *w, const HfBiasState *x, hf_real u[3])
{
    const hf_real *lp = w->detector.gyro_lp, *q = x->q;
    const int still = dist2(w->detector.accel_lp, x->gravity_lp) < f->constants.rest_accel2;
    hf_real rate, e;
    uint32_t learning = 0u;
    int i;
    u[0] = HF_R(2.0) * (q[1] * q[3] - q[0] * q[2]);
    u[1] = HF_R(2.0) * (q[2] * q[3] + q[0] * q[1]);
    u[2] = q[0] * q[0] - q[1] * q[1] - q[2] * q[2] + q[3] * q[3];
    rate = u[0] * lp[0] + u[1] * lp[1] + u[2] * lp[2];
    e = f->yaw_excitation + w->par[1] * (hf_fabs(rate) - f->yaw_excitation);
    for (i = 0; i < 3; ++i) {
        if (still && (e >= f->settings.accel_bias_yaw_rate || hf_fabs(u[i]) > HF_R(0.96592582628906831))) {
            learning |= 1u << i;
        }
    }
    w->yaw_excitation = e;
    w->accel_bias_learning = learning;
}

/* The accel update out of x, made a Schmidt consider update of the b_a axes not learnt as well: the gain
 * (I - Pi) K with Pi = w w^T + sum e_a e_a^T (w the kernel's vertical gyro bias [0, u, 0]) has the Joseph
 * form P+ = P - M + Pi M Pi (M = P - P+ off the w block), which differs from the kernel's (Pi = w w^T) by
 * restoring the unlearnt axes' block of P and adding w (w^T M e_a) to column a; the estimate keeps their b_a.
 * Exact, so the kernel stays as generated and the gyro-bias model pays nothing. */
static HF_NOINLINE void consider_accel_bias(const HfBiasState *x, HfBiasState *out, const hf_real u[3],
                                            uint32_t learning)
{
    int a, k;
    for (a = 0; a < 3; ++a) {
        hf_real t = HF_R(0.0);
        if (learning & (1u << a)) {
            continue;
        }
        out->accel_bias[a] = x->accel_bias[a];
        for (k = 0; k < 3; ++k) {
            t += u[k] * (x->P[upper9(3 + k, 6 + a)] - out->P[upper9(3 + k, 6 + a)]);
        }
        for (k = 0; k < 3; ++k) {
            out->P[upper9(3 + k, 6 + a)] += u[k] * t;
        }
        unlearnt_row_kept(learning, a, x->P, out->P);
    }
}

/* The accel update of x (its b_a corrects acc) with the filter step dt into scratch.spare, the innovation
 * and d^2 into the scratch w (f's: a parameter, so its words are addressed from it, not at offsets from f
 * beyond vldr's reach), the rest detector's accel half on scratch.detector. Returns the sum of the innovation's
 * words, finite exactly when they all are (the pre-filter in out is tested with the rest of out by the
 * health test, or where a gate keeps it alone). */
static hf_real correct_accel(const HfBias *f, HfBiasScratch *w, const HfBiasState *x, const hf_real acc[3],
                             hf_real dt)
{
    HfBiasState *out = &w->spare;
    const HfBiasSettings *s = &f->settings;
    hf_real a_c[3]; /* the bias-corrected acc, for the rest detector (in registers) */
    a_c[0] = acc[0] - x->accel_bias[0];
    a_c[1] = acc[1] - x->accel_bias[1];
    a_c[2] = acc[2] - x->accel_bias[2];
    rest_accel(&w->detector, f, a_c, dt);
    /* the spread: white noise of variance s^2 per axis gives E|a_k - a_k-1|^2 = 6 s^2, a smooth motion ~0 */
    w->spread2 = f->spread2 + dt / (s->spread_tau + dt) * (dist2(a_c, f->accel_prev) / HF_R(6.0) - f->spread2);
    memcpy(w->accel_prev, a_c, sizeof(a_c));
    w->par[0] = f->constants.accel_var + f->spread2; /* R_a: the setting plus the spread measured */
    w->par[1] = dt / (s->accel_tau + dt); /* the others are hf_bias_setup's */
    KERNEL(f, accel, x->q, acc, w->par, out->q, w->d, &w->dynamic2);
    if (n_error(f) == 9) {
        hf_real u[3];
        accel_bias_observable(f, w, x, u);
        if (w->accel_bias_learning != 7u) {
            consider_accel_bias(x, out, u, w->accel_bias_learning);
        }
    }
    return SUM3(w->d) + SUM3(w->d + 3) + SUM3(w->d + 6) + w->d[9];
}

static int accel_gated(const HfBias *f)
{
    return f->settings.accel_innovation_gate > HF_R(0.0) && f->scratch.d[9] > f->settings.accel_innovation_gate;
}

/* The accel update's spread and sample, adopted with it. */
static HF_INLINE void spread(HfBias *f)
{
    f->spread2 = f->scratch.spread2;
    memcpy(f->accel_prev, f->scratch.accel_prev, sizeof(f->accel_prev));
    if (n_error(f) == 9) {
        f->yaw_excitation = f->scratch.yaw_excitation;
        f->accel_bias_learning = f->scratch.accel_bias_learning;
    }
}

/* What an accel update records besides the state, adopted (HF_OK) or refused by the gate. */
static HfStatus accel_recorded(HfBias *f, HfStatus status)
{
    const HfBiasScratch *w = &f->scratch;
    spread(f);
    f->rest = w->detector;
    f->accel = *(const HfBiasAccelInnovation *)(const void *)w->d; /* a struct of the same words: ldm/stm */
    f->dynamic2 = w->dynamic2;
    f->flags &= ~(HF_BIAS_FLAG_DYNAMIC | HF_BIAS_FLAG_ACCEL_REJECTED);
    if (w->dynamic2 > f->constants.dynamic2_threshold) {
        f->flags |= HF_BIAS_FLAG_DYNAMIC;
        f->counters.dynamic++;
    }
    if (status == HF_REJECTED_GATE) {
        f->flags |= HF_BIAS_FLAG_ACCEL_REJECTED;
        f->counters.accel_rejected++;
    }
    return status;
}

/* cos and sin of half an angle from its cos c and sin s (c^2 + s^2 = 1), no trigonometry: the larger of
 * cos(x/2) = sqrt((1 + c)/2) and |sin(x/2)| = sqrt((1 - c)/2) by its root, the other from sin x = 2 sin cos. */
static void half_angle(hf_real c, hf_real s, hf_real *ch, hf_real *sh)
{
    if (c >= HF_R(0.0)) {
        *ch = hf_sqrt(HF_R(0.5) * (HF_R(1.0) + c));
        *sh = s / (HF_R(2.0) * *ch);
    } else {
        *sh = s < HF_R(0.0) ? -hf_sqrt(HF_R(0.5) * (HF_R(1.0) - c)) : hf_sqrt(HF_R(0.5) * (HF_R(1.0) - c));
        *ch = s / (HF_R(2.0) * *sh);
    }
}

/* q with the roll and pitch of the specific force v and its own Z-Y-X yaw (levelling must not move the
 * heading), as hf_bias_init builds it but from cosines: pitch cos = sqrt(v_y^2 + v_z^2)/|v|, sin = -v_x/|v|;
 * roll cos, sin = v_z, v_y over sqrt(v_y^2 + v_z^2); yaw cos, sin = R00, R10 over their norm. Within 0.6 deg
 * of a vertical body x axis (v_y^2 + v_z^2 < 1e-4 |v|^2: the yaw undefined) q stays. */
static void relevel(const hf_real q[4], const hf_real v[3], hf_real out[4])
{
    const hf_real yz2 = v[1] * v[1] + v[2] * v[2], vv = yz2 + v[0] * v[0];
    const hf_real r00 = q[0] * q[0] + q[1] * q[1] - q[2] * q[2] - q[3] * q[3];
    const hf_real r10 = HF_R(2.0) * (q[1] * q[2] + q[0] * q[3]);
    const hf_real rho = hf_sqrt(r00 * r00 + r10 * r10);
    hf_real yz, nv, h[6];
    memcpy(out, q, 4 * sizeof(hf_real));
    if (!(yz2 >= HF_R(1e-4) * vv) || !(rho > HF_R(0.0))) {
        return;
    }
    yz = hf_sqrt(yz2);
    nv = hf_sqrt(vv);
    half_angle(v[2] / yz, v[1] / yz, &h[0], &h[1]); /* roll */
    half_angle(yz / nv, -v[0] / nv, &h[2], &h[3]);  /* pitch */
    half_angle(r00 / rho, r10 / rho, &h[4], &h[5]); /* yaw */
    out[0] = h[0] * h[2] * h[4] + h[1] * h[3] * h[5];
    out[1] = h[1] * h[2] * h[4] - h[0] * h[3] * h[5];
    out[2] = h[0] * h[3] * h[4] + h[1] * h[2] * h[5];
    out[3] = h[0] * h[2] * h[5] - h[1] * h[3] * h[4];
}

/* The levelling window's tilt variance: the spread over its independent samples (one per
 * HF_BIAS_LEVEL_CORRELATION seconds), plus the accelerometer bias a mean cannot tell from a tilt, (sigma_ba/g)^2. */
#define HF_BIAS_LEVEL_CORRELATION HF_R(0.1)
static hf_real level_tilt_var(const HfBiasSettings *s, hf_real spread2, hf_real elapsed)
{
    const hf_real g2 = s->gravity * s->gravity, n_eff = elapsed / HF_BIAS_LEVEL_CORRELATION;
    return spread2 / (g2 * (n_eff > HF_R(1.0) ? n_eff : HF_R(1.0))) + s->accel_bias_sigma * s->accel_bias_sigma / g2;
}

/* A sample of the levelling window (docs/bias_filter.md "Levelling"): v the running mean of the
 * bias-corrected specific force in the gyro-propagated frame, q re-levelled onto it, the tilt rows of P
 * replaced by the variance the spread gives. Cold: the first level_time seconds only. */
static HF_NOINLINE HfStatus level(HfBias *f, const hf_real acc[3], hf_real dt)
{
    const int n = n_error(f);
    HfBiasScratch *w = &f->scratch;
    HfBiasState *x = &w->x;
    const hf_real count = (hf_real)(f->level_count + 1u);
    hf_real a_c[3], sum2, elapsed;
    int i;
    *x = f->state;
    for (i = 0; i < 3; ++i) {
        a_c[i] = acc[i] - f->state.accel_bias[i];
        x->gravity_lp[i] += (a_c[i] - x->gravity_lp[i]) / count;
    }
    sum2 = f->level_sum2 + dist2(a_c, x->gravity_lp) / HF_R(3.0);
    elapsed = f->level_elapsed + dt;
    relevel(f->state.q, x->gravity_lp, x->q);
    for (i = 0; i < 2 * n - 1; ++i) { /* rows 0 and 1 of the upper triangle: the tilt's */
        x->P[i] = HF_R(0.0);
    }
    x->P[0] = x->P[n] = level_tilt_var(&f->settings, sum2 / count, elapsed);
    w->detector = f->rest;
    rest_accel(&w->detector, f, a_c, dt);
    if (commit(f, x, HF_R(0.0)) != HF_OK) {
        return HF_ERR_NUMERIC;
    }
    f->rest = w->detector;
    memcpy(f->accel_prev, a_c, sizeof(a_c));
    f->level_sum2 = sum2;
    f->level_elapsed = elapsed;
    f->level_count++;
    /* levelled at the sample nearest level_time (half a step early: a float sum of dt must end the window
     * where a double one does), the pre-filter going on from the mean */
    if (elapsed + HF_R(0.5) * dt >= f->settings.level_time) {
        f->level_count = 0u;
        f->spread2 = sum2 / count;
        f->flags &= ~HF_BIAS_FLAG_LEVELLING;
    }
    return HF_OK;
}

static HfStatus update_accel(HfBias *f, const hf_real acc[3])
{
    const hf_real dt = f->last_dt > HF_R(0.0) ? f->last_dt : HF_R(1e-3);
    HfBiasScratch *w = &f->scratch;
    HfStatus status = check_accel(f, acc);
    if (status != HF_OK) {
        return status;
    }
    if (f->level_count != 0u) {
        return level(f, acc, dt);
    }
    w->detector = f->rest;
    if (!finite_sum(correct_accel(f, w, &f->state, acc, dt))) {
        return HF_ERR_NUMERIC;
    }
    if (accel_gated(f)) { /* the pre-filter moves on */
        if (!finite_sum(SUM3(w->spare.gravity_lp))) {
            return HF_ERR_NUMERIC;
        }
        memcpy(f->state.gravity_lp, w->spare.gravity_lp, sizeof(w->spare.gravity_lp));
        status = HF_REJECTED_GATE;
    } else {
        status = commit(f, &w->spare, HF_R(0.0));
    }
    return status == HF_OK || status == HF_REJECTED_GATE ? accel_recorded(f, status) : status;
}

HfStatus hf_bias_update_accel(HfBias *f, const hf_real acc[3])
{
    if (f == NULL || acc == NULL) {
        return HF_ERR_ARG;
    }
    return initialized(f) ? update_accel(f, acc) : HF_ERR_NOT_INITIALIZED;
}

/* The heading update of the state into scratch.x, its innovation into scratch.d: one informative component
 * (the generated heading_row kernel: c = P H^T, H c, the innovation), as a row update and an injection. */
static HF_NOINLINE void correct_heading(HfBias *f, const hf_real z[2], hf_real var)
{
    const int n = n_error(f);
    hf_real row[HF_BIAS_N_MAX + 2]; /* c, H c, nu */
    hf_real delta[2][HF_BIAS_N_MAX] = {{HF_R(0.0)}};
    HfBiasScratch *w = &f->scratch;
    KERNEL(f, heading_row, f->state.q, z, var, row, w->d);
    KERNEL(f, row, f->state.P, row, row[n], var, row[n + 1], delta[0], w->x.P, delta[1]);
    keep_unlearnt(f, f->state.P, w->x.P, delta[0], delta[1]);
    KERNEL(f, inject, f->state.q, delta[1], w->x.q);
}

static HfStatus update_heading(HfBias *f, hf_real yaw, hf_real sigma)
{
    hf_real z[2];
    HfBiasScratch *w = &f->scratch;
    int gated;
    if (!isfinite(yaw) || !isfinite(sigma)) {
        return HF_ERR_NONFINITE;
    }
    if (sigma <= HF_R(0.0)) {
        return HF_ERR_RANGE;
    }
    hf_trig_sincos(yaw, &z[1], &z[0]);
    correct_heading(f, z, sigma * sigma);
    if (!finite_sum(SUM3(w->d) + SUM3(w->d + 3))) {
        return HF_ERR_NUMERIC;
    }
    gated = f->settings.heading_innovation_gate > HF_R(0.0) && w->d[5] > f->settings.heading_innovation_gate;
    if (!gated && commit(f, &w->x, HF_R(0.0)) != HF_OK) {
        return HF_ERR_NUMERIC;
    }
    f->heading = *(const HfBiasHeadingInnovation *)(const void *)w->d; /* recorded, adopted or gated */
    if (gated) {
        f->flags |= HF_BIAS_FLAG_HEADING_REJECTED;
        f->counters.heading_rejected++;
        return HF_REJECTED_GATE;
    }
    f->flags &= ~HF_BIAS_FLAG_HEADING_REJECTED;
    return HF_OK;
}

HfStatus hf_bias_update_heading_sigma(HfBias *f, hf_real yaw, hf_real sigma)
{
    if (f == NULL) {
        return HF_ERR_ARG;
    }
    return initialized(f) ? update_heading(f, yaw, sigma) : HF_ERR_NOT_INITIALIZED;
}

HfStatus hf_bias_update_heading(HfBias *f, hf_real yaw)
{
    return f == NULL ? HF_ERR_ARG : hf_bias_update_heading_sigma(f, yaw, f->settings.heading_sigma);
}

/* check_gyro and check_accel both HF_OK, on the bits (no status to tell: a refused sample runs as the
 * separate calls, which give it). dt > 0 and dt <= dt_max is 1 <= bits(dt) <= bits(dt_max), a negative
 * dt's bits having the sign bit set; acc is not zero when one of its bits2 is not. */
static HF_INLINE int inputs_ok(const HfBias *f, const hf_real gyro[3], hf_real dt, const hf_real acc[3])
{
    const hf_bits g_max = bits2(f->settings.gyro_max), a_max = bits2(f->settings.accel_max);
    const hf_bits a0 = bits2(acc[0]), a1 = bits2(acc[1]), a2 = bits2(acc[2]);
    return bits2(gyro[0]) <= g_max && bits2(gyro[1]) <= g_max && bits2(gyro[2]) <= g_max && a0 <= a_max &&
           a1 <= a_max && a2 <= a_max && (a0 | a1 | a2) != 0u && bits(dt) - 1u < bits(f->settings.dt_max);
}

/* accel_gated on the words, as inputs_ok: a gate > 0 has positive signed bits (-0.0's are negative: off,
 * as in accel_gated), and for a non-NaN nis, nis > gate exactly when its signed bits are greater. A NaN nis
 * may count as gated here: the sample then runs as the separate calls, which refuse it. */
static HF_INLINE int fused_gated(const HfBias *f)
{
    hf_sbits gate, nis;
    memcpy(&gate, &f->settings.accel_innovation_gate, sizeof(gate));
    memcpy(&nis, &f->scratch.d[9], sizeof(nis));
    return gate > 0 && nis > gate;
}

/* predicted then accel_recorded(HF_OK), with one write of the flags. */
static HF_INLINE void fused_recorded(HfBias *f, const hf_real gyro[3], hf_real dt, uint32_t at_rest)
{
    const HfBiasScratch *w = &f->scratch;
    uint32_t flags = f->flags & ~(HF_BIAS_FLAG_REST | HF_BIAS_FLAG_DYNAMIC | HF_BIAS_FLAG_ACCEL_REJECTED);
    spread(f);
    gyro_recorded(f, gyro);
    f->last_dt = dt;
    f->counters.rest_updates += at_rest;
    f->rest = w->detector;
    f->accel = *(const HfBiasAccelInnovation *)(const void *)w->d;
    f->dynamic2 = w->dynamic2;
    if (at_rest) {
        flags |= HF_BIAS_FLAG_REST;
    }
    if (w->dynamic2 > f->constants.dynamic2_threshold) {
        flags |= HF_BIAS_FLAG_DYNAMIC;
        f->counters.dynamic++;
    }
    f->flags = flags;
}

/*
 * One sample of hf_bias_run_batch, prediction and accel update with one health test: of the state that is
 * adopted, the accel update of the prediction. The prediction needs none of its own: each word of the
 * state enters its own updated value as a summand (q + ..., b + K y, v + g (a - v), P - K S K^T), so a NaN
 * or Inf in the prediction stays in the update, which the health test refuses (tests/c/bias/test_bias_batch.py).
 * Returns 0, having changed nothing but the scratch, when the sample cannot be adopted so (an input or the
 * filter refused, an innovation not finite, the gate, a result refused by the health test): it then runs
 * as hf_bias_predict and hf_bias_update_accel, each with its test. So no state is adopted without the full
 * health test, and the results are those of the two calls, but for a finite prediction that the health
 * test would refuse (its pivot margin) whose update it accepts: the two calls would update the previous
 * state, the fused step adopts the update of the prediction (both healthy).
 */
static int fused_step(HfBias *f, const hf_real gyro[3], hf_real dt, const hf_real acc[3])
{
    HfBiasScratch *w = &f->scratch;
    uint32_t at_rest;
    hf_real innovation;
    if (!initialized(f) || f->level_count != 0u || !inputs_ok(f, gyro, dt, acc)) {
        return 0;
    }
    propagate(f, gyro, dt);
    at_rest = w->detector.at_rest; /* before the accel half moves the detector on */
    innovation = correct_accel(f, w, &w->x, acc, dt);
    if (fused_gated(f) || commit(f, &w->spare, innovation) != HF_OK) {
        return 0;
    }
    fused_recorded(f, gyro, dt, at_rest);
    return 1;
}

static void keep_first(uint8_t *status, HfStatus s)
{
    if (*status == (uint8_t)HF_OK) {
        *status = (uint8_t)s;
    }
}

/* hf_bias_run_batch's optional outputs of sample k (out of line: inlined, their pointers' setup would be
 * paid at every call's entry). */
static HF_NOINLINE void record_outputs(const HfBias *f, size_t k, uint8_t status, hf_real *q_out,
                                       hf_real *state_out, uint8_t *status_out)
{
    const size_t stride = sizeof(HfBiasState) / sizeof(hf_real);
    if (q_out != NULL) {
        memcpy(q_out + 4 * k, f->state.q, sizeof(f->state.q));
    }
    if (state_out != NULL) {
        memcpy(state_out + stride * k, &f->state, sizeof(f->state));
    }
    if (status_out != NULL) {
        status_out[k] = status;
    }
}

HfStatus hf_bias_run_batch(HfBias *f, size_t n, const hf_real *gyro, const hf_real *acc, const hf_real *dt,
                           const hf_real *yaw, hf_real *q_out, hf_real *state_out, uint8_t *status_out)
{
    /* one OR, no branches: a one-sample call pays the entry per sample (|| and record_outputs inlined cost
     * 12 instructions more). A null pointer is 0 as an integer on every ABI this builds for. */
    const int outputs = ((uintptr_t)q_out | (uintptr_t)state_out | (uintptr_t)status_out) != 0u;
    HfStatus first = HF_OK;
    size_t k;
    if (f == NULL || (n > 0 && (gyro == NULL || acc == NULL || dt == NULL))) {
        return HF_ERR_ARG;
    }
    for (k = 0; k < n; ++k) {
        uint8_t st = (uint8_t)HF_OK;
        if (!fused_step(f, gyro + 3 * k, dt[k], acc + 3 * k)) {
            keep_first(&st, hf_bias_predict(f, gyro + 3 * k, dt[k]));
            keep_first(&st, hf_bias_update_accel(f, acc + 3 * k));
        }
        if (yaw != NULL && !isnan(yaw[k])) {
            keep_first(&st, hf_bias_update_heading(f, yaw[k]));
        }
        if (outputs) {
            record_outputs(f, k, st, q_out, state_out, status_out);
        }
        if (first == HF_OK && st != (uint8_t)HF_OK) {
            first = (HfStatus)st;
        }
    }
    return first;
}

HfStatus hf_bias_get_quaternion(const HfBias *f, hf_real q[4])
{
    if (f == NULL || q == NULL) {
        return HF_ERR_ARG;
    }
    memcpy(q, f->state.q, sizeof(f->state.q));
    return HF_OK;
}

HfStatus hf_bias_get_euler(const HfBias *f, hf_real rpy[3])
{
    if (f == NULL || rpy == NULL) {
        return HF_ERR_ARG;
    }
    hf_trig_euler(f->state.q, rpy);
    return HF_OK;
}

HfStatus hf_bias_get_gyro_bias(const HfBias *f, hf_real b[3])
{
    if (f == NULL || b == NULL) {
        return HF_ERR_ARG;
    }
    memcpy(b, f->state.gyro_bias, sizeof(f->state.gyro_bias));
    return HF_OK;
}

HfStatus hf_bias_get_accel_bias(const HfBias *f, hf_real b[3])
{
    if (f == NULL || b == NULL) {
        return HF_ERR_ARG;
    }
    memcpy(b, f->state.accel_bias, sizeof(f->state.accel_bias));
    return HF_OK;
}

HfStatus hf_bias_get_attitude_sigma(const HfBias *f, hf_real sigma[3])
{
    int n;
    hf_real floor;
    if (f == NULL || sigma == NULL) {
        return HF_ERR_ARG;
    }
    n = n_error(f);
    /* the gyro-bias model leaves b_a out: a constant b_a tilts every gravity update alike, an error of
     * (accel_bias_sigma / g)^2 on each horizontal axis that no update removes (docs/bias_filter.md) */
    floor = n == 6 ? f->settings.accel_bias_sigma / f->settings.gravity : HF_R(0.0);
    sigma[0] = hf_sqrt(f->state.P[0] + floor * floor);
    sigma[1] = hf_sqrt(f->state.P[n] + floor * floor);
    sigma[2] = hf_sqrt(f->state.P[2 * n - 1]);
    return HF_OK;
}

HfStatus hf_bias_get_state(const HfBias *f, HfBiasState *state)
{
    if (f == NULL || state == NULL) {
        return HF_ERR_ARG;
    }
    *state = f->state;
    return HF_OK;
}

HfStatus hf_bias_set_state(HfBias *f, const HfBiasState *state)
{
    int n, i;
    if (f == NULL || state == NULL) {
        return HF_ERR_ARG;
    }
    n = n_error(f);
    if (!all_within(state->q, (int)(sizeof(*state) / sizeof(hf_real)), HF_BIAS_STATE_MAX) ||
        !within(state->gyro_bias, f->settings.gyro_max) || !within(state->accel_bias, f->settings.accel_max) ||
        !within(state->gravity_lp, f->settings.accel_max)) {
        return HF_ERR_NUMERIC;
    }
    for (i = n * (n + 1) / 2; i < HF_BIAS_P_MAX; ++i) {
        if (state->P[i] != HF_R(0.0)) {
            return HF_ERR_NUMERIC;
        }
    }
    if (n == 6 && !(state->accel_bias[0] == HF_R(0.0) && state->accel_bias[1] == HF_R(0.0) &&
                    state->accel_bias[2] == HF_R(0.0))) {
        return HF_ERR_NUMERIC;
    }
    if (commit(f, state, HF_R(0.0)) != HF_OK) {
        return HF_ERR_NUMERIC;
    }
    f->level_count = 0u; /* a saved state is a levelled one */
    /* the spreads are not saved: measured again from here, the pre-filter standing for the last sample */
    f->spread2 = HF_R(0.0);
    f->gyro_spread2 = HF_R(0.0);
    f->gyro_count = 0u;
    f->yaw_excitation = HF_R(0.0); /* not saved either: no horizontal b_a is learnt before a turn */
    f->accel_bias_learning = 0u;
    memcpy(f->accel_prev, state->gravity_lp, sizeof(f->accel_prev));
    f->flags = (f->flags | HF_BIAS_FLAG_INITIALIZED) & ~HF_BIAS_FLAG_LEVELLING;
    return HF_OK;
}

HfStatus hf_bias_get_rest(const HfBias *f, uint32_t *at_rest)
{
    if (f == NULL || at_rest == NULL) {
        return HF_ERR_ARG;
    }
    *at_rest = f->rest.at_rest;
    return HF_OK;
}

HfStatus hf_bias_get_accel_bias_learning(const HfBias *f, uint32_t *axes)
{
    if (f == NULL || axes == NULL) {
        return HF_ERR_ARG;
    }
    *axes = f->accel_bias_learning;
    return HF_OK;
}

HfStatus hf_bias_get_levelling(const HfBias *f, uint32_t *levelling)
{
    if (f == NULL || levelling == NULL) {
        return HF_ERR_ARG;
    }
    *levelling = f->level_count != 0u ? 1u : 0u;
    return HF_OK;
}

HfStatus hf_bias_get_counters(const HfBias *f, HfBiasCounters *counters)
{
    if (f == NULL || counters == NULL) {
        return HF_ERR_ARG;
    }
    *counters = f->counters;
    return HF_OK;
}

HfStatus hf_bias_get_flags(const HfBias *f, uint32_t *flags)
{
    if (f == NULL || flags == NULL) {
        return HF_ERR_ARG;
    }
    *flags = f->flags;
    return HF_OK;
}

HfStatus hf_bias_get_accel_innovation(const HfBias *f, HfBiasAccelInnovation *d)
{
    if (f == NULL || d == NULL) {
        return HF_ERR_ARG;
    }
    *d = f->accel;
    return HF_OK;
}
