/* Sonar readings sampled from the forward model on the true world: the
 * cone's cells nearest first; each occupied one reflects with the
 * simulator's p_hit; the first reflection gives its distance plus
 * Gaussian noise; none gives no echo. Optionally harder: specular walls,
 * cross-talk spikes and dropped readings; or the realistic layer
 * (realsonar.c). */
#include <math.h>
#include <string.h>
#include "fwsim.h"

/* 1 if the beam from (sx, sy) meets occupied cell `cell` further than
 * max_rad from the wall's normal (the occupancy gradient): a smooth wall
 * at a grazing angle mirrors the pulse away. An isolated cell echoes. */
static int grazing(const fw_world *w, int32_t cell, double sx, double sy, double max_rad)
{
    double gx, gy, cx, cy, dx, dy, g, d;
    fw_world_normal(w, cell, &gx, &gy);
    fw_world_cell_centre(w, cell, &cx, &cy);
    dx = cx - sx;
    dy = cy - sy;
    g = hypot(gx, gy);
    d = hypot(dx, dy);
    if (g == 0.0 || d == 0.0)
        return 0;
    return fabs(gx * dx + gy * dy) / (g * d) < cos(max_rad);
}

/* The realistic ping: as the paper's, but a reflecting cell seen far off
 * its normal mirrors its part of the beam away and the walk goes on; the
 * first mirrored part may come back via a second surface (multipath),
 * and the earlier of that and a direct echo is heard. */
static float real_ping(const fw_world *w, const sm_sensor *s, const sm_pose *sp,
                       const fw_sonar_model *model, fw_rng *rng, fw_real_state *real,
                       const sm_workspace *ws, int n, double u_multipath)
{
    double z = INFINITY, noise;
    int i, mirrored = 0;
    sm_cone cone;
    (void)sm_workspace_cone(ws, &cone);
    for (i = 0; i < n; i++) {
        double d = (double)cone.dist_m[i];
        if (!w->occupied[cone.cell[i]] || !(fw_rng_uniform(rng) < (double)cone.p_hit[i]))
            continue;
        noise = (double)model->sigma_m * fw_rng_normal(rng);
        if (fw_real_escapes(real, w, sp, cone.cell[i], fw_rng_uniform(&real->escape_rng))) {
            if (!mirrored++ && u_multipath < real->p.multipath)
                z = d + noise + fw_real_mirror_m(w, sp, cone.cell[i], (double)s->z_max_m - d);
            continue;
        }
        z = fmin(z, d + noise);
        break;
    }
    if (z < 0.0)
        z = 0.0;
    return z < (double)s->z_max_m ? (float)z : INFINITY;
}

void fw_sonar_sample(const fw_world *w, const sm_rig *rig, const sm_pose *pose,
                     const fw_sonar_model *model, fw_rng *rng, fw_rng *fault_rng,
                     fw_real_state *real, sm_workspace *ws, float *ranges_m)
{
    double u_frame[SM_MAX_SENSORS][4];
    int32_t k, i;
    for (k = 0; k < rig->n_sensors; k++) {
        sm_sensor s = rig->sensor[k];
        sm_pose sp;
        double u_multipath = 0.0;
        sm_cone cone;
        int n, j;
        ranges_m[k] = INFINITY;
        s.p_max = model->p_max;
        s.sigma_phi_rad = model->sigma_phi_rad;
        if (real) {
            /* A fixed number of draws per sensor and frame: turning one
             * effect off does not shift another's stream. */
            u_multipath = fw_rng_uniform(&real->rng);
            for (j = 0; j < 4; j++)
                u_frame[k][j] = fw_rng_uniform(&real->rng);
        }
        if (sm_sensor_world_pose(&s, pose, &sp) != SM_OK)
            continue;
        n = sm_cone_rasterize(&w->grid, &s, &sp, ws);
        (void)sm_workspace_cone(ws, &cone);
        if (real) {
            ranges_m[k] = real_ping(w, &s, &sp, model, rng, real, ws, n, u_multipath);
            n = 0;
        }
        for (i = 0; i < n; i++) {
            if (!w->occupied[cone.cell[i]])
                continue;
            if (fw_rng_uniform(rng) < (double)cone.p_hit[i]) {
                double z = (double)cone.dist_m[i] + (double)model->sigma_m * fw_rng_normal(rng);
                if (model->specular_rad > 0.0f &&
                    grazing(w, cone.cell[i], (double)sp.x_m, (double)sp.y_m, (double)model->specular_rad))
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
    if (real) {
        float own[SM_MAX_SENSORS];
        memcpy(own, ranges_m, sizeof(float) * (size_t)rig->n_sensors);
        fw_real_frame(real, rig, own, (const double (*)[4])u_frame, ranges_m);
    }
}
