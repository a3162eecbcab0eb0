/* --sonar realistic: how a real sonar ring fails, on top of the forward
 * model's ping (docs/sonar.md has the why and where each number comes
 * from). Every draw comes from the layer's own seeded stream. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "sim.h"

#define PI 3.14159265358979323846

void sim_real_preset(sim_real_params *p)
{
    static const sim_real_params preset = {
        .escape_mid_rad = 20.0 * (PI / 180.0), .escape_width_rad = 3.0 * (PI / 180.0),
        .multipath = 0.2, .crosstalk = 0.003, .dropout = 0.002,
        .streak_fraction = 0.03, .streak_frames = 6.0, .quantum_m = 0.01, .bias_sd_m = 0.01};
    *p = preset;
}

static double wrap_pi(double a)
{
    return atan2(sin(a), cos(a));
}

int sim_real_init(sim_real_state *st, const sim_real_params *p, const sm_rig *rig,
                 uint64_t seed, char *err, size_t err_len)
{
    int32_t k, j;
    memset(st, 0, sizeof *st);
    if (!(p->escape_mid_rad >= 0.0 && p->escape_mid_rad <= PI / 2) ||
        !(p->escape_width_rad >= 0.0 && p->escape_width_rad <= PI / 2)) {
        snprintf(err, err_len, "specular escape angles must lie in [0, 90] degrees");
        return -1;
    }
    if (!(p->streak_fraction >= 0.0 && p->streak_fraction < 1.0) || !(p->streak_frames >= 1.0) ||
        !isfinite(p->streak_frames)) {
        snprintf(err, err_len, "streaks need a fraction in [0, 1) and a mean length >= 1 frame");
        return -1;
    }
    if (p->streak_fraction > p->streak_frames / (p->streak_frames + 1.0)) {
        /* p_enter below would pass 1: streaks that short cannot fill that share */
        snprintf(err, err_len, "a streak share of %g needs streaks of at least %g frames",
                 p->streak_fraction, p->streak_fraction / (1.0 - p->streak_fraction));
        return -1;
    }
    if (!(p->quantum_m >= 0.0 && p->quantum_m <= 1.0) || !(p->bias_sd_m >= 0.0 && p->bias_sd_m <= 1.0)) {
        snprintf(err, err_len, "quantum and bias must lie in [0, 1] m");
        return -1;
    }
    st->p = *p;
    sim_rng_seed(&st->rng, seed * 0x94D049BB133111EBull + 13u);
    sim_rng_seed(&st->escape_rng, seed * 0xBF58476D1CE4E5B9ull + 29u);
    /* The two-state chain: leave a streak with 1/L per frame, enter one so
     * that the stationary share of streak frames is f. */
    st->p_stay = 1.0 - 1.0 / p->streak_frames;
    st->p_enter = p->streak_fraction / (1.0 - p->streak_fraction) / p->streak_frames;
    for (k = 0; k < rig->n_sensors; k++) {
        double best[2] = {INFINITY, INFINITY};
        st->in_streak[k] = sim_rng_uniform(&st->rng) < p->streak_fraction;
        st->bias_m[k] = (float)(p->bias_sd_m * sim_rng_normal(&st->rng));
        /* Neighbours: the nearest yaw on either side, within 90 degrees
         * (a sensor facing away hears nothing of the other's echo). */
        st->neighbour[k][0] = st->neighbour[k][1] = -1;
        for (j = 0; j < rig->n_sensors; j++) {
            double d = wrap_pi((double)rig->sensor[j].yaw_rad - (double)rig->sensor[k].yaw_rad);
            int side = d > 0.0;
            if (j == k || fabs(d) > PI / 2 || fabs(d) == 0.0)
                continue;
            if (fabs(d) < best[side]) {
                best[side] = fabs(d);
                st->neighbour[k][side] = j;
            }
        }
    }
    return 0;
}

/* Beam direction and wall normal at a cell, both unit; 0 if either is
 * undefined (an isolated cell, or the sensor inside it). */
static int geometry(const sim_world *w, const sm_pose *sp, int32_t cell, double u[2], double n[2],
                    double *cx, double *cy)
{
    double dx, dy, d;
    if (!sim_world_wall_normal(w, cell, &n[0], &n[1]))
        return 0;
    sim_world_cell_centre(w, cell, cx, cy);
    dx = *cx - (double)sp->x_m;
    dy = *cy - (double)sp->y_m;
    d = hypot(dx, dy);
    if (d == 0.0)
        return 0;
    u[0] = dx / d;
    u[1] = dy / d;
    return 1;
}

int sim_real_escapes(const sim_real_state *st, const sim_world *w, const sm_pose *sp,
                    int32_t cell, double u_draw)
{
    const sim_real_params *p = &st->p;
    double u[2], n[2], cx, cy, c, incidence;
    if (!geometry(w, sp, cell, u, n, &cx, &cy))
        return 0;               /* a post or a corner cell: diffuse, it echoes */
    c = fabs(u[0] * n[0] + u[1] * n[1]);
    incidence = acos(c < 1.0 ? c : 1.0);
    if (p->escape_width_rad > 0.0)
        return u_draw < 1.0 / (1.0 + exp(-(incidence - p->escape_mid_rad) / p->escape_width_rad));
    return incidence > p->escape_mid_rad;
}

double sim_real_mirror_m(const sim_world *w, const sm_pose *sp, int32_t cell, double max_m)
{
    double u[2], n[2], cx, cy, un;
    if (!geometry(w, sp, cell, u, n, &cx, &cy) || !(max_m > 0.0))
        return INFINITY;
    un = u[0] * n[0] + u[1] * n[1];
    return sim_world_march(w, cx, cy, u[0] - 2.0 * un * n[0], u[1] - 2.0 * un * n[1], max_m);
}

void sim_real_frame(sim_real_state *st, const sm_rig *rig, const float *own_m,
                   const double (*u)[4], float *ranges_m)
{
    const sim_real_params *p = &st->p;
    int32_t k;
    for (k = 0; k < rig->n_sensors; k++) {
        double z = own_m[k];
        int32_t nb = st->neighbour[k][u[k][3] < 0.5];
        if (nb < 0)
            nb = st->neighbour[k][u[k][3] >= 0.5];
        st->in_streak[k] = u[k][0] < (st->in_streak[k] ? st->p_stay : st->p_enter);
        if (st->in_streak[k] || u[k][1] < p->dropout)
            z = INFINITY;
        else if (u[k][2] < p->crosstalk && nb >= 0 && isfinite(own_m[nb]))
            z = own_m[nb];      /* the neighbour's echo, heard first */
        if (isfinite(z)) {
            z += (double)st->bias_m[k];
            if (p->quantum_m > 0.0)
                z = p->quantum_m * floor(z / p->quantum_m + 0.5);
            if (z < 0.0)
                z = 0.0;
            if (z >= (double)rig->sensor[k].z_max_m)
                z = INFINITY;
        }
        ranges_m[k] = (float)z;
    }
}
