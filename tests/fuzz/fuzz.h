/* Shared by the libFuzzer harnesses: a reader that turns the fuzzer's bytes
 * into the values of a call, and the assertion that ends a run.
 *
 * Byte format (tests/fuzz/seeds.py writes the same): every value is taken
 * in order; past the end of the input every byte reads as 0. A float is
 * one tag byte and then
 *   tag 0x00-0x7f: 2 bytes, u16 / 65535 mapped onto [lo, hi] (the range the
 *                  caller expects: most runs then get past the validation);
 *   tag 0x80-0xbf: no bytes, entry (tag & 0x3f) of EDGE (infinities, NaN,
 *                  the extremes of float32, the library's range edges);
 *   tag 0xc0-0xff: 4 bytes, the raw IEEE bits, little-endian (any float).
 * So a seed can hold a finding's exact values and the fuzzer can still
 * reach every float. */
#ifndef SM_FUZZ_H
#define SM_FUZZ_H

#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sonarmap.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/* A failed property: print it and abort, which libFuzzer reports as a
 * crash and saves the input. Plain assert() would vanish under NDEBUG. */
#define FUZZ_CHECK(cond, ...)                                              \
    do {                                                                   \
        if (!(cond)) {                                                     \
            fprintf(stderr, "FUZZ_CHECK %s:%d: %s: ", __FILE__, __LINE__,  \
                    #cond);                                                \
            fprintf(stderr, __VA_ARGS__);                                  \
            fprintf(stderr, "\n");                                         \
            abort();                                                       \
        }                                                                  \
    } while (0)

typedef struct fz {
    const uint8_t *p;
    size_t n;
} fz;

static inline uint8_t fz_u8(fz *f)
{
    uint8_t v = 0;
    if (f->n > 0) {
        v = *f->p++;
        f->n--;
    }
    return v;
}

static inline uint16_t fz_u16(fz *f)
{
    uint16_t lo = fz_u8(f);
    return (uint16_t)(lo | (fz_u8(f) << 8));
}

static inline uint32_t fz_u32(fz *f)
{
    uint32_t lo = fz_u16(f);
    return lo | ((uint32_t)fz_u16(f) << 16);
}

/* An int in [lo, hi] (hi - lo < 2^32). */
static inline int64_t fz_int(fz *f, int64_t lo, int64_t hi)
{
    uint64_t span = (uint64_t)(hi - lo) + 1u;
    uint64_t v = hi - lo < 256 ? fz_u8(f) : hi - lo < 65536 ? fz_u16(f) : fz_u32(f);
    return lo + (int64_t)(v % span);
}

/* A window shift: mostly within two windows of side `side`, sometimes any
 * int32 (2^29, INT32_MIN, ...). */
static inline int32_t fz_shift(fz *f, int32_t side)
{
    uint8_t tag = fz_u8(f);
    if (tag < 0xe0)
        return (int32_t)(tag % (4 * side + 1)) - 2 * side;
    return (int32_t)fz_u32(f);
}

static const float FZ_EDGE[] = {
    0.0f, -0.0f, INFINITY, -INFINITY, NAN, FLT_MAX, -FLT_MAX, FLT_MIN,
    1.0e-45f, -1.0e-45f, 1.0f, -1.0f, 1.0e20f, 1.0e30f, 3.0e38f, -1.0e20f,
    SM_RESOLUTION_MIN_M, SM_RESOLUTION_MAX_M, SM_RANGE_MAX_M, SM_MOUNT_MAX_M,
    (float)SM_WORLD_MAX_CELLS, 3.14159265f, 3.14159274f, 1.5707964f,
    1.0e-6f, 1.0e-38f, 1.0e-29f, 2.1e37f, 4.25e37f, 1.06e37f, 5.0e19f, 16777216.0f,
    1073741824.0f, 2147483648.0f, 0.1f, 0.05f, 3.0f, 80.0f, 9.0f, 65.535f,
    26214.4f, 26214.5f, -26214.4f, 1.0e6f, 0.5f, 1.0e-3f, 0.099999994f, 100.00001f,
};
#define FZ_N_EDGE ((int)(sizeof FZ_EDGE / sizeof FZ_EDGE[0]))

static inline float fz_float(fz *f, float lo, float hi)
{
    uint8_t tag = fz_u8(f);
    if (tag < 0x80)
        return lo + (hi - lo) * ((float)fz_u16(f) / 65535.0f);
    if (tag < 0xc0)
        return FZ_EDGE[(tag & 0x3f) % FZ_N_EDGE];
    {
        uint32_t bits = fz_u32(f);
        float v;
        memcpy(&v, &bits, sizeof v);
        return v;
    }
}

static inline int fz_all_finite(const float *v, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++)
        if (!isfinite(v[i]))
            return 0;
    return 1;
}

/* Whether a sensor is inside the ranges sonarmap.h documents for
 * sm_rig_check (the cone's size in cells aside), written out here. */
static inline int fz_sensor_in_ranges(const sm_sensor *s)
{
    return fabsf(s->x_m) <= SM_MOUNT_MAX_M && fabsf(s->y_m) <= SM_MOUNT_MAX_M &&
           isfinite(s->yaw_rad) && s->cone_rad > 0.0f && s->cone_rad <= 3.14159265f &&
           s->z_min_m >= 0.0f && s->z_max_m > s->z_min_m && s->z_max_m <= SM_RANGE_MAX_M &&
           s->p_max > 0.0f && s->p_max <= 1.0f && s->sigma_phi_rad >= 1.0e-6f &&
           isfinite(s->sigma_phi_rad) && s->falloff_per_m >= 0.0f && isfinite(s->falloff_per_m) &&
           s->p_miss >= 0.0f && s->p_miss < 1.0f && s->p_random >= 0.0f &&
           s->p_miss + s->p_random < 1.0f;
}

/* Fills a rig's sensor k from the input, starting from its current
 * (paper12) values so that fields added to sm_sensor later keep their
 * defaults. Each field is overwritten only if a flag bit says so. */
static inline void fz_sensor(fz *f, sm_sensor *s)
{
    uint16_t which = fz_u16(f);
    if (which & 0x001) s->x_m = fz_float(f, -SM_MOUNT_MAX_M, SM_MOUNT_MAX_M);
    if (which & 0x002) s->y_m = fz_float(f, -SM_MOUNT_MAX_M, SM_MOUNT_MAX_M);
    if (which & 0x004) s->yaw_rad = fz_float(f, -7.0f, 7.0f);
    if (which & 0x008) s->cone_rad = fz_float(f, 0.0f, 3.2f);
    if (which & 0x010) s->z_min_m = fz_float(f, 0.0f, 1.0f);
    if (which & 0x020) s->z_max_m = fz_float(f, 0.0f, 12.0f);
    if (which & 0x040) s->p_max = fz_float(f, 0.0f, 1.0f);
    if (which & 0x080) s->sigma_phi_rad = fz_float(f, 0.0f, 2.0f);
    if (which & 0x100) s->falloff_per_m = fz_float(f, 0.0f, 2.0f);
}

#endif
