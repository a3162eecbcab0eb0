/* The sonar ring: sensor mounts, their validation, world poses (the p_hit
 * lobe itself is sm_lobe in sm_internal.h, shared by cone.c and ism.c). */
#include "sm_internal.h"

int sm_rig_paper12(sm_rig *rig)
{
    int32_t k;
    if (rig == NULL)
        return SM_ERR_NULL;
    /* Unused slots are zeroed so copies compare equal. */
    memset(rig, 0, sizeof *rig);
    rig->n_sensors = 12;
    for (k = 0; k < rig->n_sensors; k++) {
        sm_sensor *s = &rig->sensor[k];
        float yaw = (float)k * (SM_PI_F / 6.0f);
        s->x_m = 0.25f * cosf(yaw);
        s->y_m = 0.25f * sinf(yaw);
        s->yaw_rad = yaw;
        s->cone_rad = SM_PI_F / 2.0f;
        s->z_min_m = 0.1f;
        s->z_max_m = 3.0f;
        /* The forward model's p_hit and failure terms, tuned with its
         * parameters on world A and the real corridor log (docs/model.md);
         * the paper's simulator samples with 0.8 and 0.5 rad and no
         * failures. No falloff: no simulator has one. */
        s->p_max = 0.59f;
        s->sigma_phi_rad = 0.464f;
        s->falloff_per_m = 0.0f;
        /* p_miss from the follow-up scan of docs/model.md section 6 (world
         * A and the corridor only): the largest value that kept A's clean F1
         * within 0.005, every door of A open, and the corridor's beam
         * interiors 99 % free. */
        s->p_miss = 0.5f;
        s->p_random = 0.012f;
    }
    return SM_OK;
}

int sm_cone_cells_bound(float cone_rad, float z_max_m, float resolution_m)
{
    float rho, area;
    int32_t n;
    /* The ranges keep every term below finite: area <= 1.6e4 m^2 over a
     * cell of at least 1e-6 m^2. */
    if (!(cone_rad > 0.0f && cone_rad <= SM_PI_F) ||
        !(z_max_m > 0.0f && z_max_m <= SM_RANGE_MAX_M) ||
        !sm_resolution_ok(resolution_m))
        return SM_ERR_ARG;
    /* A cell whose centre is in the sector S lies inside S grown by half
     * a cell diagonal rho; cells do not overlap, so the count is at most
     * area(S + B_rho) / res^2, with Steiner's formula for a convex S. */
    rho = resolution_m * 0.70710678f;
    area = 0.5f * cone_rad * z_max_m * z_max_m +
           (2.0f + cone_rad) * z_max_m * rho + SM_PI_F * rho * rho;
    area = area / (resolution_m * resolution_m) + 1.0f;
    /* Over 2^30 cells no workspace holds it: report the most there is. */
    return sm_to_i32(area, 0, SM_I32_SAFE, &n) ? n : INT32_MAX;
}

/* The float fields of sm_sensor and their ranges (sonarmap.h), in the
 * order the codes are reported: mount, cone, range limits, then p_hit. */
#define SEN(field, open, status, lo, hi) SM_RANGE(sm_sensor, field, open, status, lo, hi)
static const sm_range sensor_ranges[] = {
    SEN(x_m, 0, SM_ERR_ARG, SM_B_NEG_MOUNT, SM_B_MOUNT),
    SEN(y_m, 0, SM_ERR_ARG, SM_B_NEG_MOUNT, SM_B_MOUNT),
    SEN(yaw_rad, 0, SM_ERR_ARG, SM_B_NEG_FLT_MAX, SM_B_FLT_MAX),
    SEN(cone_rad, SM_OPEN_LO, SM_ERR_CONE_ANGLE, SM_B_ZERO, SM_B_PI),
    SEN(z_min_m, 0, SM_ERR_Z_RANGE, SM_B_ZERO, SM_B_FLT_MAX),
    SEN(z_max_m, 0, SM_ERR_Z_RANGE, SM_B_NEG_FLT_MAX, SM_B_RANGE),
};
static const sm_range p_hit_ranges[] = {
    SEN(p_max, SM_OPEN_LO, SM_ERR_P_HIT, SM_B_ZERO, SM_B_ONE),
    /* Below 1e-6 rad, 1 / (2 sigma^2) overflows and p_hit would be 0. */
    SEN(sigma_phi_rad, 0, SM_ERR_P_HIT, SM_B_TINY, SM_B_FLT_MAX),
    SEN(falloff_per_m, 0, SM_ERR_P_HIT, SM_B_ZERO, SM_B_FLT_MAX),
};
/* The failure terms (sm_failure_ok): p_random < 1 follows from the sum's
 * check, and keeps it finite. */
const sm_range sm_failure_ranges[SM_FAILURE_ROWS] = {
    SEN(p_miss, SM_OPEN_HI, SM_ERR_P_HIT, SM_B_ZERO, SM_B_ONE),
    SEN(p_random, SM_OPEN_HI, SM_ERR_P_HIT, SM_B_ZERO, SM_B_ONE),
};

int sm_lobe_ok(const sm_sensor *s)
{
    return sm_check_ranges(s, p_hit_ranges, SM_COUNT(p_hit_ranges)) == SM_OK;
}

static int check_sensor(const sm_sensor *s, float resolution_m)
{
    int rc = sm_check_ranges(s, sensor_ranges, SM_COUNT(sensor_ranges));
    if (rc != SM_OK)
        return rc;
    if (!(s->z_max_m > s->z_min_m))
        return SM_ERR_Z_RANGE;
    if (!sm_lobe_ok(s) || !sm_failure_ok(s))
        return SM_ERR_P_HIT;
    /* Every argument checked above, so this is a count, not an error. */
    return sm_cone_cells_bound(s->cone_rad, s->z_max_m, resolution_m) > SM_MAX_CONE_CELLS
               ? SM_ERR_CONE_TOO_BIG : SM_OK;
}

int sm_rig_check(const sm_rig *rig, float resolution_m, int32_t *bad_sensor)
{
    int32_t k;
    if (bad_sensor != NULL)
        *bad_sensor = -1;
    if (rig == NULL)
        return SM_ERR_NULL;
    if (!sm_resolution_ok(resolution_m))
        return SM_ERR_ARG;
    if (rig->n_sensors < 1 || rig->n_sensors > SM_MAX_SENSORS)
        return SM_ERR_SENSOR_COUNT;
    for (k = 0; k < rig->n_sensors; k++) {
        int rc = check_sensor(&rig->sensor[k], resolution_m);
        if (rc != SM_OK) {
            if (bad_sensor != NULL)
                *bad_sensor = k;
            return rc;
        }
    }
    return SM_OK;
}

/* An angle in [-pi, pi], exactly itself when it already is. cosf and
 * sinf beyond about 201 rad switch to newlib's long argument reduction,
 * which needs 416 bytes of stack on a Cortex-M4: the headings of every
 * update are wrapped here first (unwrapped odometry reaches that in 32
 * turns). fmodf is exact, so the wrap costs only 2 pi's float rounding. */
static float wrap_angle(float a)
{
    if (a >= -SM_PI_F && a <= SM_PI_F)
        return a;
    a = fmodf(a, 2.0f * SM_PI_F);
    if (a > SM_PI_F)
        a -= 2.0f * SM_PI_F;
    else if (a < -SM_PI_F)
        a += 2.0f * SM_PI_F;
    return a;
}

int sm_sensor_world_pose(const sm_sensor *sensor, const sm_pose *robot,
                         sm_pose *out)
{
    float c, s, theta;
    if (sensor == NULL || robot == NULL || out == NULL)
        return SM_ERR_NULL;
    if (!sm_finite(robot->x_m) || !sm_finite(robot->y_m) ||
        !sm_finite(robot->theta_rad))
        return SM_ERR_POSE;
    if (!sm_finite(sensor->x_m) || !sm_finite(sensor->y_m) || !sm_finite(sensor->yaw_rad))
        return SM_ERR_ARG;
    theta = wrap_angle(robot->theta_rad);
    c = cosf(theta);
    s = sinf(theta);
    out->x_m = robot->x_m + c * sensor->x_m - s * sensor->y_m;
    out->y_m = robot->y_m + s * sensor->x_m + c * sensor->y_m;
    out->theta_rad = wrap_angle(theta + sensor->yaw_rad);
    return SM_OK;
}
