/* The mapper: parameters, validation of a frame, and one sensor after
 * another through the chosen update. */
#include "sm_internal.h"

/* A method this build has: built with SM_NO_ISM, the forward model only. */
static int method_ok(int32_t method)
{
#ifdef SM_NO_ISM
    return method == SM_METHOD_FM;
#else
    return method == SM_METHOD_FM || method == SM_METHOD_ISM;
#endif
}

int sm_params_default(sm_params *params, int32_t method)
{
    if (params == NULL)
        return SM_ERR_NULL;
    if (!method_ok(method))
        return SM_ERR_METHOD;
    params->method = method;
    params->prior_logit = 0.0f;
    /* Well under a 0.1 m cell and under 2 degrees: every frame of a robot
     * at 0.5 m/s and 10 Hz (0.05 m apart) passes; a robot at rest does not
     * (docs/model.md). */
    params->min_travel_m = 0.03f;
    params->min_turn_rad = 0.03f;
    /* Tuned on world A and the real corridor log, frozen, then tested on
     * worlds never tuned on (docs/model.md section 6, docs/evaluation.md).
     * The paper's 0.05 erodes walls against a simulator at 0.1. */
    params->fm.sigma_m = 0.12f;
    params->fm.learning_rate = 18.7f;
    params->fm.grad_max = 0.16f;
    params->fm.logit_max = 9.0f;
    params->fm.failure_vs_evidence = 1;
    params->fm.shadow_logit = 6.0f;
    params->fm.shadow_free_logit = 4.0f;
#ifdef SM_NO_ISM
    memset(&params->ism, 0, sizeof params->ism);
#else
    /* Tuned by the same search and data as the forward model: it still
     * clears on no-echo and loses its walls to dropouts (docs/model.md);
     * OctoMap's would be 0.85 / -0.4 / -2 / 3.5. */
    params->ism.l_occ = 0.275f;
    params->ism.l_free = -0.32f;
    params->ism.hit_width_m = 0.123f;
    params->ism.logit_min = -4.7f;
    params->ism.logit_max = 1.94f;
    params->ism.clear_on_no_echo = 1;
    params->ism.no_echo_clear_m = INFINITY;
    params->ism.free_max_m = INFINITY;
#endif
    return SM_OK;
}

/* Every float field of sm_params and its range (sonarmap.h). */
#define PRM(field, open, lo, hi) SM_RANGE(sm_params, field, open, SM_ERR_PARAM, lo, hi)
static const sm_range params_ranges[] = {
    PRM(prior_logit, 0, SM_B_NEG_FLT_MAX, SM_B_FLT_MAX),
    PRM(min_travel_m, 0, SM_B_ZERO, SM_B_FLT_MAX),
    PRM(min_turn_rad, 0, SM_B_ZERO, SM_B_PI),
    PRM(fm.sigma_m, 0, SM_B_TINY, SM_B_FLT_MAX),
    PRM(fm.learning_rate, SM_OPEN_LO, SM_B_ZERO, SM_B_FLT_MAX),
    PRM(fm.grad_max, SM_OPEN_LO, SM_B_ZERO, SM_B_FLT_MAX),
    PRM(fm.logit_max, SM_OPEN_LO, SM_B_ZERO, SM_B_80),
    PRM(fm.shadow_logit, SM_OPEN_LO, SM_B_ZERO, SM_B_INF), /* +inf: off */
    PRM(fm.shadow_free_logit, SM_OPEN_LO, SM_B_ZERO, SM_B_INF),
#ifndef SM_NO_ISM
    PRM(ism.l_occ, SM_OPEN_LO, SM_B_ZERO, SM_B_FLT_MAX),
    PRM(ism.l_free, SM_OPEN_HI, SM_B_NEG_FLT_MAX, SM_B_ZERO),
    PRM(ism.hit_width_m, SM_OPEN_LO, SM_B_ZERO, SM_B_FLT_MAX),
    PRM(ism.logit_min, SM_OPEN_HI, SM_B_NEG_FLT_MAX, SM_B_ZERO),
    PRM(ism.logit_max, SM_OPEN_LO, SM_B_ZERO, SM_B_FLT_MAX),
    PRM(ism.no_echo_clear_m, SM_OPEN_LO, SM_B_ZERO, SM_B_INF), /* +inf: no cap */
    PRM(ism.free_max_m, SM_OPEN_LO, SM_B_ZERO, SM_B_INF),
#endif
};

int sm_params_check(const sm_params *params)
{
    if (params == NULL)
        return SM_ERR_NULL;
    if (!method_ok(params->method))
        return SM_ERR_METHOD;
    if (sm_check_ranges(params, params_ranges, SM_COUNT(params_ranges)) != SM_OK ||
        (params->fm.failure_vs_evidence & ~1) != 0)
        return SM_ERR_PARAM;
    /* The prior must lie inside the chosen method's clamp. */
#ifndef SM_NO_ISM
    if ((params->ism.clear_on_no_echo & ~1) != 0)
        return SM_ERR_PARAM;
    if (params->method != SM_METHOD_FM)
        return params->prior_logit < params->ism.logit_min ||
               params->prior_logit > params->ism.logit_max ? SM_ERR_PARAM : SM_OK;
#endif
    return fabsf(params->prior_logit) > params->fm.logit_max ? SM_ERR_PARAM : SM_OK;
}

int sm_mapper_init(sm_mapper *mapper, const sm_grid_config *grid, const sm_rig *rig,
                   const sm_params *params, sm_workspace *ws)
{
    sm_grid g;
    int32_t k;
    int rc;
    if (mapper == NULL || grid == NULL || rig == NULL || params == NULL || ws == NULL)
        return SM_ERR_NULL;
    if ((rc = sm_params_check(params)) != SM_OK)
        return rc;
    if (!sm_resolution_ok(grid->resolution_m))
        return SM_ERR_GRID;
    if ((rc = sm_rig_check(rig, grid->resolution_m, NULL)) != SM_OK)
        return rc;
    if ((rc = sm_grid_init(&g, grid, params->prior_logit)) != SM_OK)
        return rc;
    mapper->grid = g;
    mapper->rig = *rig;
    mapper->params = *params;
    mapper->ws = ws;
    mapper->stats = (sm_stats){0};
    for (k = 0; k < SM_MAX_SENSORS; k++)
        mapper->last_pose[k] = (sm_pose){NAN, NAN, NAN};
    mapper->magic = SM_MAPPER_MAGIC;
    sm_ws_of(ws)->n_cells = 0;
    return SM_OK;
}

/* Everything a frame can get wrong is found here, before any cell moves.
 * Sensor world poses land in ws->sensor_pose[k]. */
static int check_frame(sm_mapper *m, const sm_pose *robot,
                       const int32_t *index, const float *ranges_m, int32_t n)
{
    int32_t k;
    sm_pose *sp = sm_ws_of(m->ws)->sensor_pose;
    for (k = 0; k < n; k++) {
        int32_t s = index != NULL ? index[k] : k;
        int rc;
        if (s < 0 || s >= m->rig.n_sensors)
            return SM_ERR_SENSOR_COUNT;
        if (isnan(ranges_m[k]) || ranges_m[k] < 0.0f)
            return SM_ERR_READING;
        rc = sm_sensor_world_pose(&m->rig.sensor[s], robot, &sp[k]);
        if (rc != SM_OK)
            return rc;
        if (!sm_pose_in_world(&sp[k], m->grid.resolution_m))
            return SM_ERR_POSE;
    }
    return SM_OK;
}

/* The motion gate of sm_params: has the robot moved enough since sensor
 * s's last applied reading? Records the pose when it has. Out of line:
 * its frame stays off the deepest chain of the update. */
SM_NOINLINE static int moved(sm_mapper *m, const sm_sensor *s, const sm_pose *robot)
{
    const sm_params *p = &m->params;
    sm_pose *last = &m->last_pose[s - m->rig.sensor];
    float dx, dy, turn;
    int go;
    if (isnan(last->x_m) || (p->min_travel_m <= 0.0f && p->min_turn_rad <= 0.0f)) {
        go = 1;
    } else {
        dx = robot->x_m - last->x_m;
        dy = robot->y_m - last->y_m;
        /* Headings may be unwrapped odometry: compare them modulo 2 pi. */
        turn = fabsf(remainderf(robot->theta_rad - last->theta_rad, 2.0f * SM_PI_F));
        go = (p->min_travel_m > 0.0f &&
              dx * dx + dy * dy >= p->min_travel_m * p->min_travel_m) ||
             (p->min_turn_rad > 0.0f && turn >= p->min_turn_rad);
    }
    if (go)
        *last = *robot;
    return go;
}

/* A frame of the sensors index[0 .. n) (subset), or of all n in rig order
 * (index NULL). */
static int update(sm_mapper *m, const sm_pose *robot, int subset, const int32_t *index,
                  const float *ranges_m, int32_t n)
{
    sm_ws *ws;
    int32_t k;
    int rc;
    if (m == NULL)
        return SM_ERR_NULL;
    if (m->magic != SM_MAPPER_MAGIC || !sm_grid_ready(&m->grid) || m->ws == NULL)
        return SM_ERR_NOT_INIT;
    if (robot == NULL || (n > 0 && ranges_m == NULL) || (subset && index == NULL))
        rc = SM_ERR_NULL;
    else if (!sm_pose_in_world(robot, m->grid.resolution_m))
        rc = SM_ERR_POSE;
    else if (index == NULL ? n != m->rig.n_sensors : (n < 0 || n > SM_MAX_SENSORS))
        rc = SM_ERR_SENSOR_COUNT;
    else
        rc = check_frame(m, robot, index, ranges_m, n);
    if (rc != SM_OK) {
        sm_count(&m->stats.rejected);
        return rc;
    }
    ws = sm_ws_of(m->ws);
    for (k = 0; k < n; k++) {
        const sm_sensor *s = &m->rig.sensor[index != NULL ? index[k] : k];
        float z = ranges_m[k], reach;
        if (!moved(m, s, robot)) {
            sm_count(&m->stats.stationary);
            continue;
        }
        if (z >= s->z_max_m) {
            /* No echo. +inf drops the Gaussian term, leaving eq. 11's
             * free case alone. */
            z = INFINITY;
            sm_count(&m->stats.no_echo);
        } else if (z < s->z_min_m) {
            z = s->z_min_m;
            sm_count(&m->stats.short_reads);
        }
        sm_count(&m->stats.readings);
        /* Only as far along the beam as the update can move a cell: for a
         * wall at 1 m that is a quarter of a 3 m cone. */
#ifdef SM_NO_ISM
        reach = sm_fm_reach_m(&m->params.fm, z, s->z_max_m);
#else
        reach = m->params.method == SM_METHOD_FM
                    ? sm_fm_reach_m(&m->params.fm, z, s->z_max_m)
                    : sm_ism_reach_m(&m->params.ism, z, s->z_max_m);
#endif
        if (reach < 0.0f)
            continue; /* this reading moves nothing */
        /* rig_check bounded every cone, so this cannot fail here. */
        if (sm_cone_within(&m->grid, s, &ws->sensor_pose[k], reach, ws) <= 0) {
            sm_count(&m->stats.empty_cones);
            continue;
        }
#ifndef SM_NO_ISM
        if (m->params.method != SM_METHOD_FM)
            sm_ism_apply(&m->grid, &m->params.ism, s, z, ws);
        else
#endif
            sm_fm_apply(&m->grid, &m->params.fm, m->params.prior_logit, s, z,
                        ws, &m->stats);
    }
    sm_count(&m->stats.frames);
    return SM_OK;
}

int sm_mapper_update(sm_mapper *mapper, const sm_pose *robot_pose,
                     const float *ranges_m, int32_t n_ranges)
{
    return update(mapper, robot_pose, 0, NULL, ranges_m, n_ranges);
}

int sm_mapper_update_subset(sm_mapper *mapper, const sm_pose *robot_pose,
                            const int32_t *sensor_index,
                            const float *ranges_m, int32_t n)
{
    return update(mapper, robot_pose, 1, sensor_index, ranges_m, n);
}
