/* Texture-chosen key windows (see hf_texture.h). */
#include "hf_texture.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#if defined(__ARM_FEATURE_SIMD32) && defined(__ARM_FEATURE_UNALIGNED) && !defined(HF_FFT_PORTABLE)
#include <arm_acle.h>
#define HF_TEXTURE_SIMD32 1  /* cached_row's 2 x 2 sums two at a time (the same integers) */
#endif

typedef struct {
    const uint8_t *img;
    int stride, w2, h2;  /* half-resolution size */
} Half;

/* Column indices of one box row, relative to the cached q columns [lo, hi]. */
typedef struct {
    int lo, hi;
    int16_t left[HF_TEXTURE_MAX_P / 2], mid[HF_TEXTURE_MAX_P / 2], right[HF_TEXTURE_MAX_P / 2];
} Columns;

/* Three cached q rows, tagged with their half-resolution row index. */
typedef struct {
    int tag[3];
    int32_t q[3][HF_TEXTURE_MAX_P / 2 + 2];
} RowCache;

static int finite(float x) { return x - x == 0.0f; }

/* OpenCV's BORDER_REFLECT_101 (numpy's "reflect"): ... 2 1 | 0 1 2 ... n-1 | n-2 ... */
static int reflect101(int i, int n)
{
    const int period = 2 * n - 2;
    if (i >= 0 && i < n) {  /* the common case, without the division */
        return i;
    }
    if (n == 1) {
        return 0;
    }
    i %= period;
    if (i < 0) {
        i += period;
    }
    return i >= n ? period - i : i;
}

/* 2x2 block sum of half-resolution pixel (r, c): 4 times INTER_AREA's mean. */
static int32_t qsum(const Half *h, int r, int c)
{
    const uint8_t *p = h->img + (ptrdiff_t)(2 * r) * h->stride + 2 * c;
    return (int32_t)p[0] + (int32_t)p[1] + (int32_t)p[h->stride] + (int32_t)p[h->stride + 1];
}

/* The box's columns into cols; 1 when none reflects, so left, mid, right = j, j + 1, j + 2 (contiguous). */
static int box_columns(const Half *h, int c0, int k, Columns *cols)
{
    int j, lo = h->w2, hi = -1;
    if (c0 >= 1 && c0 + k < h->w2) {  /* no column reflects: what the loops below give, without reflect101 */
        cols->lo = c0 - 1;
        cols->hi = c0 + k;
        for (j = 0; j < k; ++j) {
            cols->left[j] = (int16_t)j;
            cols->mid[j] = (int16_t)(j + 1);
            cols->right[j] = (int16_t)(j + 2);
        }
        return 1;
    }
    for (j = 0; j < k; ++j) {
        const int g = reflect101(c0 + j, h->w2);
        lo = g < lo ? g : lo;
        hi = g > hi ? g : hi;
    }
    lo = lo > 0 ? lo - 1 : 0;
    hi = hi < h->w2 - 1 ? hi + 1 : h->w2 - 1;
    cols->lo = lo;
    cols->hi = hi;
    for (j = 0; j < k; ++j) {
        const int g = reflect101(c0 + j, h->w2);
        cols->left[j] = (int16_t)(reflect101(g - 1, h->w2) - lo);
        cols->mid[j] = (int16_t)(g - lo);
        cols->right[j] = (int16_t)(reflect101(g + 1, h->w2) - lo);
    }
    return 0;
}

/* The cached q row of half-res row t, filling a slot not needed now (tags need[3]) if it is missing. */
static const int32_t *cached_row(const Half *h, const Columns *cols, RowCache *rc, int t, const int need[3])
{
    int s, c;
    for (s = 0; s < 3; ++s) {
        if (rc->tag[s] == t) {
            return rc->q[s];
        }
    }
    for (s = 0; s < 2; ++s) {  /* at most 3 distinct rows are needed, so slot 2 is free if 0 and 1 are not */
        if (rc->tag[s] != need[0] && rc->tag[s] != need[1] && rc->tag[s] != need[2]) {
            break;
        }
    }
    rc->tag[s] = t;
    c = cols->lo;
#ifdef HF_TEXTURE_SIMD32
    {  /* two q values from a word of each of the two image rows: the same sums, two 16-bit lanes at a time */
        const uint8_t *p0 = h->img + (ptrdiff_t)(2 * t) * h->stride, *p1 = p0 + h->stride;
        for (; c + 1 <= cols->hi; c += 2) {
            uint32_t x, y, q2;
            memcpy(&x, p0 + 2 * c, sizeof x);
            memcpy(&y, p1 + 2 * c, sizeof y);
            q2 = __uadd16(__uadd16(__uxtb16(x), __uxtb16((x >> 8) | (x << 24))),
                          __uadd16(__uxtb16(y), __uxtb16((y >> 8) | (y << 24))));  /* lanes <= 1020 */
            rc->q[s][c - cols->lo] = (int32_t)(q2 & 0xffffu);
            rc->q[s][c + 1 - cols->lo] = (int32_t)(q2 >> 16);
        }
    }
#endif
    for (; c <= cols->hi; ++c) {
        rc->q[s][c - cols->lo] = qsum(h, t, c);
    }
    return rc->q[s];
}

/* Integer sums of the unscaled Sobel products of q: gx^2, gx gy, gy^2. */
typedef struct {
    int64_t xx, xy, yy;
} Tensor;

/* One box row's sums when its columns are contiguous (left, mid, right = j, j + 1, j + 2: no reflection):
 * per column the vertical sums a = up + 2 row + down and b = down - up, slid through registers, so
 * gx = a[r] - a[l] and gy = b[l] + 2 b[m] + b[r]: box_tensor's integers (the same sums regrouped, exact). */
static void row_contiguous(const int32_t *up, const int32_t *row, const int32_t *down, int k, int32_t *rxx,
                           int32_t *rxy, int32_t *ryy)
{
    int32_t a0 = up[0] + 2 * row[0] + down[0], a1 = up[1] + 2 * row[1] + down[1];
    int32_t b0 = down[0] - up[0], b1 = down[1] - up[1];
    int32_t sxx = 0, sxy = 0, syy = 0;
    int j;
    for (j = 2; j < k + 2; ++j) {
        const int32_t a2 = up[j] + 2 * row[j] + down[j], b2 = down[j] - up[j];
        const int32_t gx = a2 - a0, gy = (b0 + 2 * b1) + b2;
        sxx += gx * gx;
        sxy += gx * gy;
        syy += gy * gy;
        a0 = a1; a1 = a2; b0 = b1; b1 = b2;
    }
    *rxx = sxx;
    *rxy = sxy;
    *ryy = syy;
}

/* The sums over the k x k box rows cy - k/2 .. cy - k/2 + k - 1 (columns alike), reflect-101. */
static void box_tensor(const Half *h, int cy, int cx, int k, Tensor *out)
{
    Columns cols;
    RowCache rc;
    int64_t sxx = 0, sxy = 0, syy = 0;
    int i, j, fast;
    rc.tag[0] = rc.tag[1] = rc.tag[2] = -1;
    fast = box_columns(h, cx - k / 2, k, &cols);
    for (i = 0; i < k; ++i) {
        const int g = reflect101(cy - k / 2 + i, h->h2);
        const int need[3] = {reflect101(g - 1, h->h2), g, reflect101(g + 1, h->h2)};
        const int32_t *up = cached_row(h, &cols, &rc, need[0], need);
        const int32_t *row = cached_row(h, &cols, &rc, need[1], need);
        const int32_t *down = cached_row(h, &cols, &rc, need[2], need);
        int32_t rxx = 0, rxy = 0, ryy = 0;  /* |g| <= 4 * 1020: a row of <= 64 products fits in int32 */
        if (fast) {
            row_contiguous(up, row, down, k, &rxx, &rxy, &ryy);
        }
        for (j = 0; !fast && j < k; ++j) {
            const int l = cols.left[j], m = cols.mid[j], r = cols.right[j];
            const int32_t gx = (up[r] - up[l]) + 2 * (row[r] - row[l]) + (down[r] - down[l]);
            const int32_t gy = (down[l] + 2 * down[m] + down[r]) - (up[l] + 2 * up[m] + up[r]);
            rxx += gx * gx;
            rxy += gx * gy;
            ryy += gy * gy;
        }
        sxx += rxx;
        sxy += rxy;
        syy += ryy;
    }
    out->xx = sxx;
    out->xy = sxy;
    out->yy = syy;
}

/* pyref texture.min_eigenvalue of the mean tensor, operation by operation (|xy|: only b^2 is used, and
 * the conversion rounds symmetrically; unsigned, so no signed 64-bit conversion routine is needed). */
static float min_eigenvalue(const Tensor *s, float scale)
{
    const float a = (float)(uint64_t)s->xx * scale, c = (float)(uint64_t)s->yy * scale;
    const float b = (float)(uint64_t)(s->xy < 0 ? -s->xy : s->xy) * scale;
    const float d = a - c;
    return 0.5f * (a + c) - sqrtf(0.25f * (d * d) + b * b);
}

typedef struct {
    int nx, n, margin, step;
} Grid;

static Grid grid(int width, int height, int P)
{
    Grid g;
    const int ny = height - P - 2 * (P / 4) >= 0 ? (height - P - 2 * (P / 4)) / (P / 2) + 1 : 0;
    g.margin = P / 4;
    g.step = P / 2;
    g.nx = width - P - 2 * g.margin >= 0 ? (width - P - 2 * g.margin) / g.step + 1 : 0;
    g.n = g.nx * ny;
    return g;
}

static void corner(const Grid *g, int i, int xy[2])
{
    xy[0] = g->margin + (i % g->nx) * g->step;
    xy[1] = g->margin + (i / g->nx) * g->step;
}

static float mean_scale(int P)
{
    const int k = P / 2;
    return 1.0f / (float)(1024 * k * k);  /* (32 gradient)^2 over k^2 pixels -> mean */
}

/* Every candidate's box on its own (any P). */
static void score_direct(const Half *h, const Grid *g, int P, float *score)
{
    const float scale = mean_scale(P);
    int i, xy[2];
    Tensor s;
    for (i = 0; i < g->n; ++i) {
        int cx, cy;
        corner(g, i, xy);
        cx = (xy[0] + P / 2) / 2;
        cy = (xy[1] + P / 2) / 2;
        box_tensor(h, cy < h->h2 ? cy : h->h2 - 1, cx < h->w2 ? cx : h->w2 - 1, P / 2, &s);
        score[i] = min_eigenvalue(&s, scale);
    }
}

/* P % 8 == 0: candidate (i, j)'s box (start P/8 + i P/4, size P/2) is exactly tiles i, i+1 of size P/4
 * starting at P/8 in each direction, all inside the image (no reflection), so each tile is summed once
 * (not four times) and a candidate adds its 4 tiles: the same integers, so the same scores. Tile rows
 * stream: only the previous and the current row of tiles are kept. */
static void score_tiled(const Half *h, const Grid *g, int P, float *score)
{
    const float scale = mean_scale(P);
    const int t = P / 4, off = P / 8, ny = g->n / g->nx;
    Tensor rows[2][HF_TEXTURE_MAX_TILE_COLS];
    int tr, tc, j;
    for (tr = 0; tr <= ny; ++tr) {
        Tensor *cur = rows[tr & 1];
        const Tensor *prev = rows[(tr + 1) & 1];
        for (tc = 0; tc <= g->nx; ++tc) {
            box_tensor(h, off + tr * t + t / 2, off + tc * t + t / 2, t, &cur[tc]);
        }
        for (j = 0; tr > 0 && j < g->nx; ++j) {
            Tensor s;
            s.xx = prev[j].xx + prev[j + 1].xx + cur[j].xx + cur[j + 1].xx;
            s.xy = prev[j].xy + prev[j + 1].xy + cur[j].xy + cur[j + 1].xy;
            s.yy = prev[j].yy + prev[j + 1].yy + cur[j].yy + cur[j + 1].yy;
            score[(tr - 1) * g->nx + j] = min_eigenvalue(&s, scale);
        }
    }
}

static int tiles_fit(const Half *h, const Grid *g, int P)
{
    const int t = P / 4, off = P / 8, ny = g->n / g->nx;
    return P % 8 == 0 && g->nx + 1 <= HF_TEXTURE_MAX_TILE_COLS && off + (g->nx + 1) * t + 1 <= h->w2 &&
           off + (ny + 1) * t + 1 <= h->h2;
}

/* Candidate a before b: higher score, then lower index (a total order: the stable descending sort). */
static int before(const float *score, int a, int b)
{
    return score[a] > score[b] || (score[a] == score[b] && a < b);
}

static void sift_down(const float *score, uint16_t *order, int root, int n)
{
    for (;;) {
        int child = 2 * root + 1;
        uint16_t t;
        if (child >= n) {
            return;
        }
        if (child + 1 < n && before(score, order[child], order[child + 1])) {
            ++child;  /* the later one in the final order: a max-heap of "later" */
        }
        if (!before(score, order[root], order[child])) {
            return;
        }
        t = order[root];
        order[root] = order[child];
        order[child] = t;
        root = child;
    }
}

/* order[0..n) = candidates best first (heapsort: in place, O(n log n)). */
static void sort_order(const float *score, uint16_t *order, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        order[i] = (uint16_t)i;
    }
    for (i = n / 2 - 1; i >= 0; --i) {
        sift_down(score, order, i, n);
    }
    for (i = n - 1; i > 0; --i) {
        const uint16_t t = order[0];
        order[0] = order[i];
        order[i] = t;
        sift_down(score, order, 0, i);
    }
}

static int far_from_chosen(const Grid *g, int i, const int *chosen, int n_chosen, float spacing)
{
    int j, a[2], b[2];
    corner(g, i, a);
    for (j = 0; j < n_chosen; ++j) {
        int dx, dy;
        if (chosen[j] == i) {
            return 0;
        }
        corner(g, chosen[j], b);
        dx = a[0] - b[0];
        dy = a[1] - b[1];
        if (!(sqrtf((float)(dx * dx + dy * dy)) >= spacing)) {
            return 0;
        }
    }
    return 1;
}

/* The greedy spaced choice along order[0..m); returns the count, chosen[] the candidate indices. */
static int spaced(const Grid *g, const uint16_t *order, int m, int width, int height, int P, int n_windows,
                  int *chosen)
{
    int n_chosen = 0, o;
    float spacing = 0.4f * sqrtf((float)(width * width + height * height)) / sqrtf((float)n_windows);
    while (n_chosen < n_windows && spacing >= (float)P * 0.5f) {
        for (o = 0; o < m && n_chosen < n_windows; ++o) {
            if (far_from_chosen(g, order[o], chosen, n_chosen, spacing)) {
                chosen[n_chosen++] = order[o];
            }
        }
        spacing = spacing * 0.7f;
    }
    return n_chosen;
}

static int bad_arguments(const uint8_t *img, int width, int height, int stride, int P, int n_windows,
                         float min_score, float rel_score, int origins[][2])
{
    return img == NULL || origins == NULL || width <= 0 || height <= 0 || width > 32767 || height > 32767 ||
           stride < width || P < 4 || P > HF_TEXTURE_MAX_P || n_windows < 0 ||
           n_windows > HF_TEXTURE_MAX_WINDOWS || !finite(min_score) || !finite(rel_score);
}

int hf_texture_select(const uint8_t *img, int width, int height, int stride, int P, int n_windows,
                      float min_score, float rel_score, int origins[][2])
{
    float score[HF_TEXTURE_MAX_CANDIDATES], thr;
    uint16_t order[HF_TEXTURE_MAX_CANDIDATES];
    int chosen[HF_TEXTURE_MAX_WINDOWS], m, n_chosen, i;
    Half h;
    const Grid g = grid(width, height, P);
    if (bad_arguments(img, width, height, stride, P, n_windows, min_score, rel_score, origins) ||
        g.n > HF_TEXTURE_MAX_CANDIDATES) {
        return -1;
    }
    if (g.n == 0 || n_windows == 0) {
        return 0;
    }
    h.img = img;
    h.stride = stride;
    h.w2 = width / 2;
    h.h2 = height / 2;
    if (tiles_fit(&h, &g, P)) {
        score_tiled(&h, &g, P, score);
    } else {
        score_direct(&h, &g, P, score);
    }
    sort_order(score, order, g.n);
    thr = rel_score * score[order[0]];
    thr = thr < min_score ? min_score : thr;
    for (m = 0; m < g.n && score[order[m]] >= thr; ++m) {
    }
    n_chosen = spaced(&g, order, m, width, height, P, n_windows, chosen);
    for (i = 0; i < n_chosen; ++i) {
        corner(&g, chosen[i], origins[i]);
    }
    return n_chosen;
}
