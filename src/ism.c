/* The inverse sensor model: classic log-odds update on the same cone. */
#include "sm_internal.h"

#ifndef SM_NO_ISM

/* How far a reading's l_free reaches: to the echo arc, or for a no-echo
 * to the clearing cap (never beyond free_max_m). */
static float free_end_m(const sm_ism_params *ism, float z_m, float z_max_m)
{
    float end = z_m >= z_max_m ? fminf(ism->no_echo_clear_m, z_max_m)
                               : z_m - 0.5f * ism->hit_width_m;
    return fminf(end, ism->free_max_m);
}

void sm_ism_apply(sm_grid *grid, const sm_ism_params *ism,
                  const sm_sensor *sensor, float z_m, sm_ws *ws)
{
    const int32_t n = ws->n_cells;
    const int no_echo = z_m >= sensor->z_max_m;
    const float near_m = free_end_m(ism, z_m, sensor->z_max_m);
    const float occ_from_m = z_m - 0.5f * ism->hit_width_m;
    const float far_m = z_m + 0.5f * ism->hit_width_m;
    const float k_phi = sm_k_phi(sensor);
    int32_t i;
    if (no_echo && !ism->clear_on_no_echo)
        return;
    for (i = 0; i < n; i++) {
        float d = ws->dist_m[i], b = ws->bearing_rad[i], l;
        float *a = &grid->cells[ws->cell[i]];
        if (no_echo ? d <= near_m : d < near_m)
            l = ism->l_free;
        else if (!no_echo && d >= occ_from_m && d <= far_m)
            l = ism->l_occ;
        else if (no_echo || d > far_m)
            break; /* beam order: every later cell is farther still */
        else
            continue; /* capped free space before the echo arc: untouched */
        *a = sm_clampf(*a + l * sm_lobe(b, k_phi), ism->logit_min, ism->logit_max);
    }
}

float sm_ism_reach_m(const sm_ism_params *ism, float z_m, float z_max_m)
{
    if (z_m >= z_max_m)
        return ism->clear_on_no_echo ? free_end_m(ism, z_m, z_max_m) : -1.0f;
    /* sm_ism_apply stops at the far edge of the echo arc. */
    return z_m + 0.5f * ism->hit_width_m < z_max_m ? z_m + 0.5f * ism->hit_width_m : z_max_m;
}
#else
typedef int sm_no_ism; /* ISO C wants a declaration in every file */
#endif
