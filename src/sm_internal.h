/* Private helpers shared by the library's source files. Not installed. */
#ifndef SM_INTERNAL_H
#define SM_INTERNAL_H

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <string.h>
#include "sonarmap.h"

/* Written by the _init functions; anything else in the field means the
 * caller skipped them (or the struct was overwritten). */
#define SM_GRID_MAGIC   0x534d4744u /* "SMGD" */
#define SM_MAPPER_MAGIC 0x534d4d50u /* "SMMP" */

#define SM_PI_F 3.14159265358979323846f

/* Helpers that several files call: inlined into their loops on a host;
 * under -Os (a microcontroller, where flash is dear) one out-of-line copy
 * serves every file instead of a local copy in each. It lives in fm.c, the
 * hottest caller, where gcc still sees its body (and its registers: the
 * update path's stack stays as it was). */
#ifdef __OPTIMIZE_SIZE__
#define SM_SHARED
int sm_finite(float v);
int sm_in_world(float v, float res_m);
float sm_exp_neg(float x);
void sm_count(uint64_t *stat);
int sm_resolution_ok(float res_m);
int sm_to_i32(float v, int32_t lo, int32_t hi, int32_t *out);
#else
#define SM_SHARED static inline
#endif
#if !defined(__OPTIMIZE_SIZE__) || defined(SM_KERNELS_HERE)
#define SM_SHARED_BODIES 1
#endif

#ifdef SM_SHARED_BODIES
SM_SHARED int sm_finite(float v) { return isfinite(v) != 0; }
/* ++ on an sm_stats counter: 64-bit, so 22 bytes a site on a 32-bit core. */
SM_SHARED void sm_count(uint64_t *stat) { ++*stat; }
#endif

/* The layout behind sm_workspace. The rasteriser's sort stages its cells
 * in `sort`; once a cone is in beam order the forward model keeps r_i and
 * 1 - r_i of its cells in `rs` over the same memory. */
typedef struct sm_ws {
    int32_t cell[SM_MAX_CONE_CELLS];      /* grid index of each cone cell, beam order */
    float dist_m[SM_MAX_CONE_CELLS];      /* distance from the sensor */
    float bearing_rad[SM_MAX_CONE_CELLS]; /* |angle| off the beam axis */
    float p_hit[SM_MAX_CONE_CELLS];       /* p_hit of the cell */
    float logit[SM_MAX_CONE_CELLS];       /* logits gathered from the grid */
    float grad[SM_MAX_CONE_CELLS];        /* d log P'/da of the last cone */
    union {
        struct {                          /* cells in scan order, while sorting */
            int32_t cell[SM_MAX_CONE_CELLS];
            float dist_m[SM_MAX_CONE_CELLS];
            float bearing_rad[SM_MAX_CONE_CELLS]; /* |offset| across the axis,
                                                     then the bearing */
            float along_m[SM_MAX_CONE_CELLS]; /* offset along the axis */
        } sort;
        struct {
            float r[SM_MAX_CONE_CELLS];   /* sigmoid(logit) */
            float s[SM_MAX_CONE_CELLS];   /* 1 - sigmoid(logit), without cancellation */
        } rs;
    } u;
    uint16_t bin_count[SM_MAX_DIST_BINS + 1]; /* counting sort's bins */
    sm_pose sensor_pose[SM_MAX_SENSORS];  /* world pose of each sensor, this frame */
    int32_t n_cells;                      /* cells of the last cone */
} sm_ws;

/* sm_workspace is this layout's storage; it must hold it exactly. */
typedef char sm_ws_fits[sizeof(sm_ws) == sizeof(sm_workspace) ? 1 : -1];

static inline sm_ws *sm_ws_of(sm_workspace *ws) { return (sm_ws *)(void *)ws; }

static inline int sm_grid_ready(const sm_grid *g)
{
    return g != NULL && g->magic == SM_GRID_MAGIC && g->cells != NULL;
}


/* Table-driven checks (check.c): a float field of a struct and its
 * accepted range [lo, hi], an end left out if flagged; NaN never passes.
 * The ends are named bounds (their values: check.c), 4 bytes a row. */
#define SM_OPEN_LO 1
#define SM_OPEN_HI 2
enum {
    SM_B_ZERO, SM_B_ONE, SM_B_PI, SM_B_TINY /* SM_SIGMA_MIN_M, 1e-6 */, SM_B_80, SM_B_MOUNT,
    SM_B_NEG_MOUNT, SM_B_RANGE, SM_B_FLT_MAX, SM_B_NEG_FLT_MAX, SM_B_INF, SM_B_COUNT
};
typedef struct sm_range {
    uint8_t offset;        /* offsetof the field */
    uint8_t open;          /* SM_OPEN_LO | SM_OPEN_HI */
    int8_t status;         /* what a value outside returns */
    uint8_t ends;          /* SM_B_ of lo | SM_B_ of hi << 4 */
} sm_range;
#define SM_RANGE(type, field, open, status, lo, hi) \
    {offsetof(type, field), open, status, (lo) | (hi) << 4}
#define SM_COUNT(a) ((int32_t)(sizeof(a) / sizeof((a)[0])))

/* SM_OK, or the status of the first field of obj outside its range. */
int sm_check_ranges(const void *obj, const sm_range *table, int32_t n);

/* The checks a grid call starts with: SM_ERR_NULL if grid, a or b is NULL
 * (pass one twice for fewer), SM_ERR_NOT_INIT if the grid is not ready,
 * else SM_OK (grid.c). */
int sm_grid_args(const sm_grid *grid, const void *a, const void *b);

/* A sensor's p_hit lobe (p_max, sigma_phi, falloff) is as sm_rig_check
 * accepts it (rig.c); sm_cone_rasterize checks it for callers' sensors. */
int sm_lobe_ok(const sm_sensor *s);

/* A sensor's failure probabilities are a valid mixture weight
 * (sm_sensor): rig.c and fm_cone.c check them alike. */
#define SM_FAILURE_ROWS 2
extern const sm_range sm_failure_ranges[SM_FAILURE_ROWS];   /* rig.c */
static inline int sm_failure_ok(const sm_sensor *s)
{
    return sm_check_ranges(s, sm_failure_ranges, SM_FAILURE_ROWS) == SM_OK &&
           s->p_miss + s->p_random < 1.0f;
}

static inline float sm_clampf(float v, float lo, float hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

static inline int32_t sm_clamp_i32(int32_t v, int32_t lo, int32_t hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* Largest |bound| sm_to_i32 takes: 2^30 is exact in float32, so a float
 * at or below it converts to int32 without overflow. */
#define SM_I32_SAFE 1073741824

/* The one float -> int32 conversion for values derived from input: truncates
 * v into *out and returns 1 if v lies in [lo, hi] (|lo|, |hi| <= SM_I32_SAFE),
 * else returns 0 and leaves *out alone. NaN fails both comparisons, so no
 * NaN or infinity can ever become an index. */
#ifdef SM_SHARED_BODIES
SM_SHARED int sm_to_i32(float v, int32_t lo, int32_t hi, int32_t *out)
{
    if (!(v >= (float)lo && v <= (float)hi))
        return 0;
    *out = (int32_t)v;
    return 1;
}
#endif

#ifdef SM_SHARED_BODIES
/* |v| within the world range of a grid at res_m (SM_WORLD_MAX_CELLS), and
 * finite. */
SM_SHARED int sm_in_world(float v, float res_m)
{
    return sm_finite(v) && fabsf(v) <= (float)SM_WORLD_MAX_CELLS * res_m;
}
#endif

/* A resolution the library accepts. */
#ifdef SM_SHARED_BODIES
SM_SHARED int sm_resolution_ok(float res_m)
{
    return res_m >= SM_RESOLUTION_MIN_M && res_m <= SM_RESOLUTION_MAX_M;
}
#endif

/* A pose the library can map from: position within the world range of a
 * grid at res_m (SM_WORLD_MAX_CELLS), heading finite (grid.c). */
int sm_pose_in_world(const sm_pose *p, float res_m);

/* floor((v - origin) / res - less) into *out, the index of the cell
 * (less = 0) or of the cell centre at or below v (less = 0.5) along one
 * axis: 0 if it is not finite or beyond 2^30 (grid.c). */
int sm_floor_cell(float v_m, float origin_m, float res_m, float less, int32_t *out);

/* The cell of a world point, inside the grid or not: 0 if the point is
 * not finite or more than 2^30 cells away (grid.c). */
int sm_grid_point_cell(const sm_grid *grid, float x_m, float y_m, int32_t *col, int32_t *row);

/* 1 if a width x height grid at origin (x, y) has both corners in the
 * world range (grid.c); sm_grid_init and sm_grid_recenter hold to it. */
int sm_grid_corners_ok(float origin_x_m, float origin_y_m, int32_t width,
                       int32_t height, float resolution_m);

/* ---- float32 kernels for the per-cell loops ----
 * glibc's expf, logf and atan2f cost a call and a double-precision core
 * each; these inline ones stay in float and within about 2 ulp, which is
 * far inside every tolerance the tests hold the library to. */

/* exp(x) for x <= 0 (x = -inf gives 0; never NaN): Cody-Waite reduction to
 * |r| <= ln2/2 and Cephes' expf polynomial. Results below FLT_MIN (x <
 * -87.34) are flushed to 0 rather than made subnormal. */
/* c ? v : 0 by masking the bits, so no compiler turns it into a branch
 * (gcc will not vectorise a loop whose float arithmetic sits in one). */
static inline float sm_keep_if(int c, float v)
{
    uint32_t bits;
    memcpy(&bits, &v, sizeof bits);
    bits &= 0u - (uint32_t)(c != 0);
    memcpy(&v, &bits, sizeof v);
    return v;
}

#ifdef SM_SHARED_BODIES
SM_SHARED float sm_exp_neg(float x)
{
    /* Branch-free, so gcc can vectorise the loops that call it: round(x /
     * ln2) by the 1.5 * 2^23 trick (no float-to-int conversion, so no
     * range to guard), the exponent built in unsigned arithmetic, and the
     * out-of-range case (where those hold garbage) a select at the end. */
    float k, r, p, scale, t = x * 1.44269504f + 12582912.0f;
    uint32_t bits;
    memcpy(&bits, &t, sizeof bits);
    k = t - 12582912.0f;
    bits = (bits - 0x4b400000u + 127u) << 23;
    memcpy(&scale, &bits, sizeof scale);
    r = x - k * 0.693359375f;
    r = r - k * -2.12194440e-4f;
    p = 1.9875691500e-4f;
    p = p * r + 1.3981999507e-3f;
    p = p * r + 8.3334519073e-3f;
    p = p * r + 4.1665795894e-2f;
    p = p * r + 1.6666665459e-1f;
    p = p * r + 5.0000001201e-1f;
    p = p * r * r + r + 1.0f;
    return sm_keep_if(x >= -87.33654f, p * scale);
}
#endif

/* The angular lobe of a sensor's p_hit, exp(-phi^2 k_phi) with k_phi =
 * sm_k_phi() = 1 / (2 sigma_phi^2) (sm_sensor): the rasteriser's p_hit is
 * p_max times it (and the falloff), the inverse model weighs by it. */
static inline float sm_k_phi(const sm_sensor *s)
{
    return 1.0f / (2.0f * s->sigma_phi_rad * s->sigma_phi_rad);
}

static inline float sm_lobe(float bearing_rad, float k_phi)
{
    return sm_exp_neg(-bearing_rad * bearing_rad * k_phi);
}

/* log(x): Cephes' logf on the float's own exponent and mantissa for
 * normal positive x; anything else (0, subnormal, inf, NaN) goes to logf. */
static inline float sm_log(float x)
{
    int32_t bits, e;
    float m, z, y;
    if (!(x >= 1.17549435e-38f && x <= 3.40282347e+38f))
        return logf(x);
    memcpy(&bits, &x, sizeof bits);
    e = ((bits >> 23) & 0xff) - 126;
    bits = (bits & 0x007fffff) | 0x3f000000;   /* mantissa in [0.5, 1) */
    memcpy(&m, &bits, sizeof m);
    if (m < 0.707106781f) {
        e -= 1;
        m = m + m - 1.0f;
    } else {
        m = m - 1.0f;
    }
    z = m * m;
    y = 7.0376836292e-2f;
    y = y * m - 1.1514610310e-1f;
    y = y * m + 1.1676998740e-1f;
    y = y * m - 1.2420140846e-1f;
    y = y * m + 1.4249322787e-1f;
    y = y * m - 1.6668057665e-1f;
    y = y * m + 2.0000714765e-1f;
    y = y * m - 2.4999993993e-1f;
    y = y * m + 3.3333331174e-1f;
    y = y * m * z;
    y += -2.12194440e-4f * (float)e;
    y += -0.5f * z;
    return m + y + 0.693359375f * (float)e;
}

/* atan2(y, x) for y >= 0, in [0, pi]: one division to [0, 1] and an odd
 * degree-15 fit of atan there (error 1.4e-7 rad in float). */
static inline float sm_atan2_pos(float y, float x)
{
    /* Branch-free like sm_exp_neg. hi = 0 (the apex) gives 0 / 1e-30 = 0;
     * any hi above 1e-22 is unchanged by the 1e-30. */
    float ax = fabsf(x), lo = ax < y ? ax : y, hi = ax < y ? y : ax, t, z, p;
    t = lo / (hi + 1.0e-30f);
    z = t * t;
    p = -4.054564051e-03f;
    p = p * z + 2.186294645e-02f;
    p = p * z - 5.591231212e-02f;
    p = p * z + 9.642196447e-02f;
    p = p * z - 1.390862912e-01f;
    p = p * z + 1.994656622e-01f;
    p = p * z - 3.332985938e-01f;
    p = p * z + 9.999993443e-01f;
    p *= t;
    /* y > ax ? pi/2 - p : p, then x < 0 ? pi - p : p; exact (0 + p = p,
     * -1 * p = -p) and free of branches. */
    p = (float)(y > ax) * (0.5f * SM_PI_F) + (1.0f - 2.0f * (float)(y > ax)) * p;
    return (float)(x < 0.0f) * SM_PI_F + (1.0f - 2.0f * (float)(x < 0.0f)) * p;
}

/* Keeps a helper out of its caller, so that its stack frame is not added
 * to the caller's (the update path's stack is budgeted, docs/limits.md). */
#if defined(__GNUC__)
#define SM_NOINLINE __attribute__((noinline))
#else
#define SM_NOINLINE
#endif

/* Cells per block of the kernels' loops: a constant trip count that gcc
 * -O2 (the very-cheap cost model) vectorises without an epilogue; 32
 * spreads each block's fixed cost best, for 4 x 128 bytes of stack in
 * cone_passes. Under -Os (a microcontroller: no vectors, flash and stack
 * are dear) a block is one cell. */
#ifdef __OPTIMIZE_SIZE__
#define SM_USE_BLOCKS 0
#define SM_BLOCK 1
#else
#define SM_USE_BLOCKS 1
#define SM_BLOCK 32
#endif

/* A kernel fn(..., m) on a block of m <= SM_BLOCK cells: called with the
 * constant SM_BLOCK where the block is whole, so gcc -O2 compiles the
 * vectorised loop there. The one idiom of the blocked loops, with
 * sm_block_len(left), the cells of the block that starts `left` (>= 1)
 * cells before the end: under -Os the constant 1, so every loop over a
 * block folds away. */
#if SM_USE_BLOCKS
#define cells(fn, m, ...) \
    ((m) == SM_BLOCK ? fn(__VA_ARGS__, SM_BLOCK) : fn(__VA_ARGS__, (m)))
#define sm_block_len(left) ((left) < SM_BLOCK ? (left) : SM_BLOCK)
#else
#define cells(fn, m, ...) fn(__VA_ARGS__, (m))
#define sm_block_len(left) 1
#endif

/* Smallest model noise accepted: below it the Gaussian's 1/sigma^2
 * overflows float32. */
#define SM_SIGMA_MIN_M 1.0e-6f

/* How far along the beam a reading can move any cell: sm_cone_within()
 * needs no cells beyond it (fm.c, ism.c). The ISM's returns a negative
 * reach when the reading moves nothing (no echo without clearing). */
float sm_fm_reach_m(const sm_fm_params *fm, float z_m, float z_max_m);
float sm_ism_reach_m(const sm_ism_params *ism, float z_m, float z_max_m);

/* sm_cone_rasterize() cut at reach_m (>= 0; at or above z_max: no cut):
 * the same cells in the same order, without those farther than reach_m
 * (cone.c). */
int sm_cone_within(const sm_grid *grid, const sm_sensor *sensor,
                   const sm_pose *sensor_pose, float reach_m, sm_ws *ws);

/* One reading's cone for the forward model, in beam order (fm.c), with
 * its range Gaussian's constants worked out once for every pass. */
typedef struct sm_fm_cone {
    const float *logit;    /* a_i */
    const float *p_hit;
    const float *dist_m;
    int32_t n;             /* cells */
    float z_m;             /* the reading; +inf: no echo */
    int free_end;          /* z >= z_max: the beam may run out free */
    float k;               /* 1 / (2 sigma^2), sigma the model's range noise */
    float eta;             /* the Gaussian's peak, 1 / sqrt(2 pi sigma^2) */
    float log_eta;
} sm_fm_cone;

/* Sets k, eta and log_eta for range noise sigma_m (fm.c). */
void sm_fm_cone_gauss(sm_fm_cone *c, float sigma_m);

/* P and dP/da of the cone (sm_fm_cone_gradient). */
float sm_fm_cone_likelihood(const sm_fm_cone *c, float *dP_da);
/* log P and (1/P) dP/da (sm_fm_cone_ratio); r_buf, s_buf (may be NULL)
 * keep r and 1 - r of the cells before *n_live (may be NULL), past which
 * ratio[] is 0. */
float sm_fm_cone_log_ratio(const sm_fm_cone *c, float *ratio, float *r_buf, float *s_buf,
                           int32_t *n_live);
/* ratio[0 .. live) scaled to d log P'/da under the sensor's failure
 * mixture, P given as log_p; returns log P' (sm_fm_cone_mixture). */
float sm_fm_mixture(const sm_sensor *sensor, float z_m, float log_p, float *ratio, int32_t live);

/* One reading of one sensor into the grid, cone already in ws (fm.c,
 * ism.c). Inputs assumed valid; z_m may be +inf. */
void sm_fm_apply(sm_grid *grid, const sm_fm_params *fm, float prior_logit,
                 const sm_sensor *sensor, float z_m, sm_ws *ws, sm_stats *stats);
void sm_ism_apply(sm_grid *grid, const sm_ism_params *ism,
                  const sm_sensor *sensor, float z_m, sm_ws *ws);

#endif
