/* The forward sensor model: likelihood of one reading given the cone's
 * logits, its exact O(N) gradient, and the gradient-ascent update. */
#include "sm_internal.h"


static float sigmoidf(float a) { return 1.0f / (1.0f + expf(-a)); }

/* Forward pass first (U_i into dP_da[i], r_i into r_buf), then a backward
 * pass that builds T_{i+1} and finishes dP/da_i = p_i U_i (g_i - T_{i+1})
 * r_i (1 - r_i). No division by (1 - q_i), so q_i = 1 is harmless. */
static float cone_passes(const float *logit, const float *p_hit,
                         const float *dist_m, int32_t n, float z_m,
                         int free_end, float sigma_m, float *dP_da,
                         float *r_buf)
{
    const float eta = 1.0f / sqrtf(2.0f * SM_PI_F * sigma_m * sigma_m);
    const float k = 1.0f / (2.0f * sigma_m * sigma_m);
    float u = 1.0f, t = free_end ? 1.0f : 0.0f;
    int32_t i;
    for (i = 0; i < n; i++) {
        float r = sigmoidf(logit[i]);
        if (r_buf != NULL)
            r_buf[i] = r;
        dP_da[i] = u;
        u *= 1.0f - p_hit[i] * r;
    }
    for (i = n - 1; i >= 0; i--) {
        float r = r_buf != NULL ? r_buf[i] : sigmoidf(logit[i]);
        float dz = z_m - dist_m[i];
        float g = eta * expf(-dz * dz * k); /* 0 for z = +inf */
        float q = p_hit[i] * r;
        dP_da[i] = p_hit[i] * dP_da[i] * (g - t) * r * (1.0f - r);
        t = q * g + (1.0f - q) * t;
    }
    return t;
}

int sm_fm_cone_gradient(const float *logit, const float *p_hit,
                        const float *dist_m, int32_t n, float z_m,
                        float z_max_m, float sigma_m, float *dP_da,
                        float *likelihood)
{
    int32_t i;
    if (logit == NULL || p_hit == NULL || dist_m == NULL ||
        dP_da == NULL || likelihood == NULL)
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
    *likelihood = cone_passes(logit, p_hit, dist_m, n, z_m, z_m >= z_max_m,
                              sigma_m, dP_da, NULL);
    return SM_OK;
}

void sm_fm_apply(sm_grid *grid, const sm_fm_params *fm, float z_m,
                 float z_max_m, sm_workspace *ws, sm_stats *stats)
{
    const int32_t n = ws->n_cells;
    const float lim = fm->logit_max;
    float p, inv_p;
    int32_t i;
    for (i = 0; i < n; i++)
        ws->logit[i] = grid->cells[ws->cell[i]];
    /* tmp_dist_m is free once the cone is sorted: it holds r_i. */
    p = cone_passes(ws->logit, ws->p_hit, ws->dist_m, n, z_m,
                    z_m >= z_max_m, fm->sigma_m, ws->grad, ws->tmp_dist_m);
    if (!(p >= fm->p_min) || !sm_finite(p)) {
        /* All evidence shadowed: 1/P would blow up; skip the reading. */
        stats->underflow++;
        return;
    }
    inv_p = 1.0f / p;
    for (i = 0; i < n; i++) {
        float step = sm_clampf(ws->grad[i] * inv_p, -fm->grad_max, fm->grad_max);
        grid->cells[ws->cell[i]] =
            sm_clampf(ws->logit[i] + fm->learning_rate * step, -lim, lim);
    }
}
