/* Sonar readings sampled from the forward model on the true world: the
 * cone's cells nearest first; each occupied one reflects with the
 * simulator's p_hit; the first reflection gives its distance plus
 * Gaussian noise; none gives no echo. */
#include <math.h>
#include "fwsim.h"

void fw_sonar_sample(const fw_world *w, const sm_rig *rig, const sm_pose *pose,
                     const fw_sonar_model *model, fw_rng *rng, sm_workspace *ws,
                     float *ranges_m)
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
                if (z < 0.0)
                    z = 0.0;
                if (z < (double)s.z_max_m)
                    ranges_m[k] = (float)z;
                break;
            }
        }
    }
}
