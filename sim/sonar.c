/* Sonar readings sampled from the forward model on the true world (the
 * contract is in sim.h): the paper's ping, its harder effects, and the
 * realistic layer's ping (realsonar.c has the rest of that layer). */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "sim.h"

/* The cells of the cone just rasterised, nearest first, with their
 * distances and the lobe's p_hit: the one place the workspace is read. */
static sm_cone cone_of(const sm_workspace *ws, int n)
{
    sm_cone c;
    (void)sm_workspace_cone(ws, &c);
    if (n <= 0)
        c.n_cells = 0;
    return c;
}

/* 1 if the beam from (sx, sy) meets occupied cell `cell` further than
 * max_rad from the wall's normal (the occupancy gradient): a smooth wall
 * at a grazing angle mirrors the pulse away. An isolated cell echoes. */
static int grazing(const sim_world *w, int32_t cell, double sx, double sy, double max_rad)
{
    double gx, gy, cx, cy, dx, dy, g, d;
    sim_world_normal(w, cell, &gx, &gy);
    sim_world_cell_centre(w, cell, &cx, &cy);
    dx = cx - sx;
    dy = cy - sy;
    g = hypot(gx, gy);
    d = hypot(dx, dy);
    if (g == 0.0 || d == 0.0)
        return 0;
    return fabs(gx * dx + gy * dy) / (g * d) < cos(max_rad);
}

/* The paper's ping: the first reflecting cell's distance plus noise,
 * unless (specular_rad) that wall mirrors the pulse away. */
static float paper_ping(const sim_world *w, const sm_sensor *s, const sm_pose *sp,
                        const sim_sonar_model *model, sim_rng *rng, const sm_cone *cone)
{
    int i;
    for (i = 0; i < cone->n_cells; i++) {
        double z;
        if (!w->occupied[cone->cell[i]] || !(sim_rng_uniform(rng) < (double)cone->p_hit[i]))
            continue;
        z = (double)cone->dist_m[i] + (double)model->sigma_m * sim_rng_normal(rng);
        if (model->specular_rad > 0.0f &&
            grazing(w, cone->cell[i], (double)sp->x_m, (double)sp->y_m, (double)model->specular_rad))
            return INFINITY;    /* mirrored away: no echo */
        if (z < 0.0)
            z = 0.0;
        return z < (double)s->z_max_m ? (float)z : INFINITY;
    }
    return INFINITY;
}

/* The realistic ping: as the paper's, but a reflecting cell seen far off
 * its normal mirrors its part of the beam away and the walk goes on; the
 * first mirrored part may come back via a second surface (multipath),
 * and the earlier of that and a direct echo is heard. */
static float real_ping(const sim_world *w, const sm_sensor *s, const sm_pose *sp,
                       const sim_sonar_model *model, sim_rng *rng, sim_real_state *real,
                       const sm_cone *cone, double u_multipath)
{
    double z = INFINITY, noise;
    int i, mirrored = 0;
    for (i = 0; i < cone->n_cells; i++) {
        double d = (double)cone->dist_m[i];
        if (!w->occupied[cone->cell[i]] || !(sim_rng_uniform(rng) < (double)cone->p_hit[i]))
            continue;
        noise = (double)model->sigma_m * sim_rng_normal(rng);
        if (sim_real_escapes(real, w, sp, cone->cell[i], sim_rng_uniform(&real->escape_rng))) {
            if (!mirrored++ && u_multipath < real->p.multipath)
                z = d + noise + sim_real_mirror_m(w, sp, cone->cell[i], (double)s->z_max_m - d);
            continue;
        }
        z = fmin(z, d + noise);
        break;
    }
    if (z < 0.0)
        z = 0.0;
    return z < (double)s->z_max_m ? (float)z : INFINITY;
}

void sim_sonar_paper(sim_sonar_model *m)
{
    static const sim_sonar_model paper = {.sigma_m = 0.1f, .p_max = 0.8f, .sigma_phi_rad = 0.5f};
    *m = paper;
}

int sim_sonar_init(sim_sonar *s, const sim_sonar_model *model, const sim_real_params *real,
                   const sm_rig *rig, uint64_t seed, char *err, size_t err_len)
{
    memset(s, 0, sizeof *s);
    s->model = *model;
    s->realistic = real != NULL;
    if (real && (model->specular_rad != 0.0f || model->crosstalk != 0.0 || model->dropout != 0.0)) {
        snprintf(err, err_len, "the realistic sonar has its own specular, cross-talk and dropout");
        return -1;
    }
    sim_rng_seed(&s->rng, seed);
    sim_rng_seed(&s->fault_rng, seed * 0xD1B54A32D192ED03ull + 7u);
    return real ? sim_real_init(&s->real, real, rig, seed, err, err_len) : 0;
}

int64_t sim_sonar_sample(sim_sonar *so, const sim_world *w, const sm_rig *rig,
                         const sm_pose *pose, sm_workspace *ws, float *ranges_m)
{
    const sim_sonar_model *model = &so->model;
    sim_rng *rng = &so->rng, *fault_rng = &so->fault_rng;
    sim_real_state *real = so->realistic ? &so->real : NULL;
    double u_frame[SM_MAX_SENSORS][4];
    int64_t visited = 0;
    int32_t k;
    for (k = 0; k < rig->n_sensors; k++) {
        sm_sensor s = rig->sensor[k];
        sm_pose sp;
        double u_multipath = 0.0;
        sm_cone cone;
        int j;
        ranges_m[k] = INFINITY;
        s.p_max = model->p_max;
        s.sigma_phi_rad = model->sigma_phi_rad;
        if (real) {
            /* A fixed number of draws per sensor and frame: turning one
             * effect off does not shift another's stream. */
            u_multipath = sim_rng_uniform(&real->rng);
            for (j = 0; j < 4; j++)
                u_frame[k][j] = sim_rng_uniform(&real->rng);
        }
        if (sm_sensor_world_pose(&s, pose, &sp) != SM_OK)
            continue;
        cone = cone_of(ws, sm_cone_rasterize(&w->grid, &s, &sp, ws));
        visited += cone.n_cells;
        ranges_m[k] = real ? real_ping(w, &s, &sp, model, rng, real, &cone, u_multipath)
                           : paper_ping(w, &s, &sp, model, rng, &cone);
        /* Both draws always happen, so one option does not shift the other's stream. */
        {
            double drop = sim_rng_uniform(fault_rng), spike = sim_rng_uniform(fault_rng);
            double u = sim_rng_uniform(fault_rng);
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
        sim_real_frame(real, rig, own, (const double (*)[4])u_frame, ranges_m);
    }
    return visited;
}
