/* Table-driven range checks: one loop instead of a comparison chain per
 * field (the validation of sm_sensor and sm_params). */
#include "sm_internal.h"

int sm_check_ranges(const void *obj, const sm_range *table, int32_t n)
{
    int32_t i;
    for (i = 0; i < n; i++) {
        const sm_range *t = &table[i];
        float v;
        memcpy(&v, (const char *)obj + t->offset, sizeof v);
        if (!((t->open & SM_OPEN_LO ? v > t->lo : v >= t->lo) &&
              (t->open & SM_OPEN_HI ? v < t->hi : v <= t->hi)))
            return t->status;
    }
    return SM_OK;
}
