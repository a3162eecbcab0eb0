/* The forward model on one cone given as arrays: the public entry points
 * that tests and hosts call to check the gradient against references
 * (finite differences, Algorithm 1). The mapper's update does not use
 * them; the passes themselves are fm.c's. */
#include "sm_internal.h"

/* Validation shared by the two public cone functions. */
static int check_cone(const float *logit, const float *p_hit,
                      const float *dist_m, int32_t n, float z_m,
                      float z_max_m, float sigma_m, const float *out,
                      const float *scalar_out)
{
    int32_t i;
    if (logit == NULL || p_hit == NULL || dist_m == NULL || out == NULL ||
        scalar_out == NULL)
        return SM_ERR_NULL;
    if (n < 0 || n > SM_MAX_CONE_CELLS)
        return SM_ERR_BUFFER;
    if (isnan(z_m) || z_m < 0.0f)
        return SM_ERR_READING;
    if (!sm_finite(z_max_m) || !(z_max_m > 0.0f) || !sm_finite(sigma_m) ||
        !(sigma_m >= SM_SIGMA_MIN_M))
        return SM_ERR_ARG;
    for (i = 0; i < n; i++)
        if (!sm_finite(logit[i]) || !sm_finite(dist_m[i]) ||
            !(p_hit[i] >= 0.0f && p_hit[i] <= 1.0f))
            return SM_ERR_ARG;
    return SM_OK;
}


/* The two arrays-in calls: P and dP/da, or log P and (1/P) dP/da. */
static int cone_call(const float *logit, const float *p_hit, const float *dist_m, int32_t n,
                     float z_m, float z_max_m, float sigma_m, float *out, float *scalar,
                     int in_logs)
{
    sm_fm_cone c = {logit, p_hit, dist_m, n, z_m, z_m >= z_max_m, 0.0f, 0.0f, 0.0f};
    int rc = check_cone(logit, p_hit, dist_m, n, z_m, z_max_m, sigma_m, out, scalar);
    if (rc != SM_OK)
        return rc;
    sm_fm_cone_gauss(&c, sigma_m);
    *scalar = in_logs ? sm_fm_cone_log_ratio(&c, out, NULL, NULL, NULL)
                      : sm_fm_cone_likelihood(&c, out);
    return SM_OK;
}

int sm_fm_cone_gradient(const float *logit, const float *p_hit,
                        const float *dist_m, int32_t n, float z_m,
                        float z_max_m, float sigma_m, float *dP_da,
                        float *likelihood)
{
    return cone_call(logit, p_hit, dist_m, n, z_m, z_max_m, sigma_m, dP_da, likelihood, 0);
}

int sm_fm_cone_ratio(const float *logit, const float *p_hit,
                     const float *dist_m, int32_t n, float z_m,
                     float z_max_m, float sigma_m, float *ratio,
                     float *log_likelihood)
{
    return cone_call(logit, p_hit, dist_m, n, z_m, z_max_m, sigma_m, ratio, log_likelihood, 1);
}

int sm_fm_cone_mixture(const float *logit, const float *p_hit,
                       const float *dist_m, int32_t n, float z_m,
                       const sm_sensor *sensor, float sigma_m, float *ratio,
                       float *log_likelihood)
{
    sm_fm_cone c = {logit, p_hit, dist_m, n, z_m, 0, 0.0f, 0.0f, 0.0f};
    float log_p;
    int32_t live;
    int rc;
    if (sensor == NULL)
        return SM_ERR_NULL;
    if (!(sensor->z_min_m >= 0.0f && sensor->z_max_m > sensor->z_min_m &&
          sm_finite(sensor->z_max_m)))
        return SM_ERR_Z_RANGE;
    if (!sm_failure_ok(sensor))
        return SM_ERR_P_HIT;
    rc = check_cone(logit, p_hit, dist_m, n, z_m, sensor->z_max_m, sigma_m,
                    ratio, log_likelihood);
    if (rc != SM_OK)
        return rc;
    c.free_end = z_m >= sensor->z_max_m;
    sm_fm_cone_gauss(&c, sigma_m);
    log_p = sm_fm_cone_log_ratio(&c, ratio, NULL, NULL, &live);
    *log_likelihood = sm_fm_mixture(sensor, z_m, log_p, ratio, live);
    return SM_OK;
}
