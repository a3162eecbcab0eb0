/* Sonar readings sampled from the forward model on the true world: the
 * cone's cells nearest first; each occupied one reflects with the
 * simulator's p_hit; the first reflection gives its distance plus
 * Gaussian noise; none gives no echo. Optionally harder: specular walls,
 * cross-talk spikes and dropped readings. */
#include <math.h>
#include "fwsim.h"

static int occ_at(const fw_world *w, int32_t c, int32_t r)
{
    return c >= 0 && r >= 0 && c < w->width && r < w->height && w->occupied[r * w->width + c];
}

/* 1 if the beam from (sx, sy) meets occupied cell `cell` further than
 * max_rad from the wall's normal, which is estimated from the occupancy
 * gradient (Sobel, 3 x 3) around the cell: a smooth wall at a grazing
 * angle mirrors the pulse away. An isolated cell (no gradient) echoes. */
static int grazing(const fw_world *w, int32_t cell, double sx, double sy, double max_rad)
{
    int32_t c = cell % w->width, r = cell / w->width;
    double gx = (occ_at(w, c + 1, r - 1) + 2 * occ_at(w, c + 1, r) + occ_at(w, c + 1, r + 1)) -
                (occ_at(w, c - 1, r - 1) + 2 * occ_at(w, c - 1, r) + occ_at(w, c - 1, r + 1));
    double gy = (occ_at(w, c - 1, r + 1) + 2 * occ_at(w, c, r + 1) + occ_at(w, c + 1, r + 1)) -
                (occ_at(w, c - 1, r - 1) + 2 * occ_at(w, c, r - 1) + occ_at(w, c + 1, r - 1));
    double dx = (double)w->origin_x_m + (c + 0.5) * (double)w->resolution_m - sx;
    double dy = (double)w->origin_y_m + (r + 0.5) * (double)w->resolution_m - sy;
    double g = hypot(gx, gy), d = hypot(dx, dy);
    if (g == 0.0 || d == 0.0)
        return 0;
    return fabs(gx * dx + gy * dy) / (g * d) < cos(max_rad);
}

void fw_sonar_sample(const fw_world *w, const sm_rig *rig, const sm_pose *pose,
                     const fw_sonar_model *model, fw_rng *rng, fw_rng *fault_rng,
                     sm_workspace *ws, float *ranges_m)
{
    int32_t k, i;
    for (k = 0; k < rig->n_sensors; k++) {
        sm_sensor s = rig->sensor[k];
        sm_pose sp;
        int n;
        ranges_m[k] = INFINITY;
        s.p_max = model->p_max;
        s.sigma_phi_rad = model->sigma_phi_rad;
        if (sm_sensor_world_pose(&s, pose, &sp) != SM_OK)
            continue;
        n = sm_cone_rasterize(&w->grid, &s, &sp, ws);
        for (i = 0; i < n; i++) {
            if (!w->occupied[ws->cell[i]])
                continue;
            if (fw_rng_uniform(rng) < (double)ws->p_hit[i]) {
                double z = (double)ws->dist_m[i] + (double)model->sigma_m * fw_rng_normal(rng);
                if (model->specular_rad > 0.0f &&
                    grazing(w, ws->cell[i], (double)sp.x_m, (double)sp.y_m, (double)model->specular_rad))
                    break;  /* mirrored away: no echo */
                if (z < 0.0)
                    z = 0.0;
                if (z < (double)s.z_max_m)
                    ranges_m[k] = (float)z;
                break;
            }
        }
        /* Both draws always happen, so one option does not shift the other's stream. */
        {
            double drop = fw_rng_uniform(fault_rng), spike = fw_rng_uniform(fault_rng);
            double u = fw_rng_uniform(fault_rng);
            float top = fminf(ranges_m[k], s.z_max_m);
            if (drop < model->dropout)
                ranges_m[k] = INFINITY;
            else if (spike < model->crosstalk && top > s.z_min_m)
                ranges_m[k] = s.z_min_m + (float)u * (top - s.z_min_m);
        }
    }
}
