/* One mapping frame through Algorithm 1 (see alg1_map.h). */
#include <math.h>
#include "alg1.h"
#include "alg1_map.h"

/* Algorithm 1's arrays; the bench is single-threaded. */
static double a[SM_MAX_CONE_CELLS], p_hit[SM_MAX_CONE_CELLS],
    dist_m[SM_MAX_CONE_CELLS], dP_da[SM_MAX_CONE_CELLS],
    scratch[SM_MAX_CONE_CELLS];

int alg1_map_frame(sm_mapper *m, const sm_pose *robot, const float *ranges_m)
{
    const sm_fm_params *fm = &m->params.fm;
    float *cells = m->grid.cells;
    sm_workspace *ws = m->ws;
    int32_t k, i;
    for (k = 0; k < m->rig.n_sensors; k++) {
        const sm_sensor *s = &m->rig.sensor[k];
        double z = ranges_m[k], P;
        sm_pose sp;
        sm_cone cone;
        int n;
        if (z >= s->z_max_m)
            z = INFINITY;
        else if (z < s->z_min_m)
            z = s->z_min_m;
        sm_sensor_world_pose(s, robot, &sp);
        n = sm_cone_rasterize(&m->grid, s, &sp, ws);
        sm_workspace_cone(ws, &cone);
        if (n < 0)
            return n;
        for (i = 0; i < n; i++) {
            a[i] = cells[cone.cell[i]];
            p_hit[i] = cone.p_hit[i];
            dist_m[i] = cone.dist_m[i];
        }
        P = alg1_cone(a, p_hit, dist_m, n, z, s->z_max_m, fm->sigma_m, dP_da, scratch);
        if (!(P > 0.0))
            continue;
        for (i = 0; i < n; i++) {
            double step = fmax(-fm->grad_max, fmin(fm->grad_max, dP_da[i] / P));
            double v = a[i] + fm->learning_rate * step;
            cells[cone.cell[i]] = (float)fmax(-fm->logit_max, fmin(fm->logit_max, v));
        }
    }
    return SM_OK;
}
