/* Table-driven range checks: one loop instead of a comparison chain per
 * field (the validation of sm_sensor and sm_params). */
#include "sm_internal.h"

static const float bounds[SM_B_COUNT] = {
    0.0f, 1.0f, SM_PI_F, SM_SIGMA_MIN_M, 80.0f, SM_MOUNT_MAX_M, -SM_MOUNT_MAX_M, SM_RANGE_MAX_M,
    FLT_MAX, -FLT_MAX, INFINITY
};

int sm_check_ranges(const void *obj, const sm_range *table, int32_t n)
{
    int32_t i;
    for (i = 0; i < n; i++) {
        const sm_range *t = &table[i];
        float v, lo = bounds[t->ends & 15], hi = bounds[t->ends >> 4];
        memcpy(&v, (const char *)obj + t->offset, sizeof v);
        if (!((t->open & SM_OPEN_LO ? v > lo : v >= lo) &&
              (t->open & SM_OPEN_HI ? v < hi : v <= hi)))
            return t->status;
    }
    return SM_OK;
}
