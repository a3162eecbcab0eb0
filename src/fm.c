/* The forward sensor model: likelihood of one reading given the cone's
 * logits, its exact O(N) gradient, and the gradient-ascent update. */
#include "sm_internal.h"


/* r = sigmoid(a) and s = 1 - r, each without cancellation: near the
 * logit clamp 1 - r in float32 would keep only a digit or two, and the
 * free-space term is a product of (1 - p r) = (1 - p) + p s. */
static void sigmoid2(float a, float *r, float *s)
{
    if (a >= 0.0f) {
        float e = expf(-a);
        *r = 1.0f / (1.0f + e);
        *s = e * *r;
    } else {
        float e = expf(a);
        *s = 1.0f / (1.0f + e);
        *r = e * *s;
    }
}

/* Forward pass first (U_i into dP_da[i]; r_i, s_i into the buffers if
 * given), then a backward pass that builds T_{i+1} and finishes
 * dP/da_i = p_i U_i (g_i - T_{i+1}) r_i s_i. No division by (1 - q_i),
 * so q_i = 1 is harmless. */
static float cone_passes(const float *logit, const float *p_hit,
                         const float *dist_m, int32_t n, float z_m,
                         int free_end, float sigma_m, float *dP_da,
                         float *r_buf, float *s_buf)
{
    const float eta = 1.0f / sqrtf(2.0f * SM_PI_F * sigma_m * sigma_m);
    const float k = 1.0f / (2.0f * sigma_m * sigma_m);
    float u = 1.0f, t = free_end ? 1.0f : 0.0f;
    int32_t i;
    for (i = 0; i < n; i++) {
        float r, s;
        sigmoid2(logit[i], &r, &s);
        if (r_buf != NULL) {
            r_buf[i] = r;
            s_buf[i] = s;
        }
        dP_da[i] = u;
        u *= (1.0f - p_hit[i]) + p_hit[i] * s;
    }
    for (i = n - 1; i >= 0; i--) {
        float r, s, dz, g, p = p_hit[i];
        if (r_buf != NULL) {
            r = r_buf[i];
            s = s_buf[i];
        } else {
            sigmoid2(logit[i], &r, &s);
        }
        dz = z_m - dist_m[i];
        g = eta * expf(-dz * dz * k); /* 0 for z = +inf */
        dP_da[i] = p * dP_da[i] * (g - t) * r * s;
        t = p * r * g + ((1.0f - p) + p * s) * t;
    }
    return t;
}

/* Below this the linear passes lose P to underflow: use logs. */
#define SM_P_LINEAR_MIN 1.0e-30f

/* r_i and 1 - r_i from the buffers of the linear passes, or afresh. */
static void cell_rs(const float *logit, const float *r_buf, const float *s_buf,
                    int32_t i, float *r, float *s)
{
    if (r_buf != NULL) {
        *r = r_buf[i];
        *s = s_buf[i];
    } else {
        sigmoid2(logit[i], r, s);
    }
}

/* The log-domain pass of sm_fm_cone_ratio (see the header). ratio[]
 * first holds the log of each cell's term of P, then the result.
 * Returns log P. */
static float ratio_in_logs(const float *logit, const float *p_hit,
                           const float *dist_m, int32_t n, float z_m,
                           int free_end, float sigma_m, const float *r_buf,
                           const float *s_buf, float *ratio)
{
    const float log_eta = -0.5f * logf(2.0f * SM_PI_F * sigma_m * sigma_m);
    const float k = 1.0f / (2.0f * sigma_m * sigma_m);
    const int echo = sm_finite(z_m);
    float log_u = 0.0f, top = -INFINITY, l_free, total = 0.0f, tail;
    int32_t i;
    for (i = 0; i < n; i++) {
        float p = p_hit[i], r, s, q, dz = z_m - dist_m[i];
        cell_rs(logit, r_buf, s_buf, i, &r, &s);
        q = p * r;
        ratio[i] = (echo && q > 0.0f) ? log_u + logf(q) + log_eta - dz * dz * k
                                      : -INFINITY;
        top = fmaxf(top, ratio[i]);
        log_u += logf((1.0f - p) + p * s);
    }
    l_free = free_end ? log_u : -INFINITY;
    top = fmaxf(top, l_free);
    if (top == -INFINITY) {
        for (i = 0; i < n; i++)
            ratio[i] = 0.0f;
        return -INFINITY;
    }
    for (i = 0; i < n; i++)
        total += expf(ratio[i] - top);
    total += expf(l_free - top);
    tail = expf(l_free - top) / total;
    for (i = n - 1; i >= 0; i--) {
        float p = p_hit[i], r, s, w = expf(ratio[i] - top) / total, keep;
        cell_rs(logit, r_buf, s_buf, i, &r, &s);
        keep = (1.0f - p) + p * s;
        ratio[i] = s * w - (keep > 0.0f ? p * r * s / keep : 0.0f) * tail;
        tail += w;
    }
    return top + logf(total);
}

/* (1/P) dP/da into ratio[], log P returned; r_buf, s_buf, ratio: n floats. */
static float cone_ratio(const float *logit, const float *p_hit,
                        const float *dist_m, int32_t n, float z_m,
                        int free_end, float sigma_m, float *ratio,
                        float *r_buf, float *s_buf)
{
    float p = cone_passes(logit, p_hit, dist_m, n, z_m, free_end, sigma_m,
                          ratio, r_buf, s_buf);
    int32_t i;
    if (p >= SM_P_LINEAR_MIN && sm_finite(p)) {
        float inv_p = 1.0f / p;
        for (i = 0; i < n; i++)
            ratio[i] *= inv_p;
        return logf(p);
    }
    return ratio_in_logs(logit, p_hit, dist_m, n, z_m, free_end, sigma_m,
                         r_buf, s_buf, ratio);
}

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

int sm_fm_cone_gradient(const float *logit, const float *p_hit,
                        const float *dist_m, int32_t n, float z_m,
                        float z_max_m, float sigma_m, float *dP_da,
                        float *likelihood)
{
    int rc = check_cone(logit, p_hit, dist_m, n, z_m, z_max_m, sigma_m,
                        dP_da, likelihood);
    if (rc == SM_OK)
        *likelihood = cone_passes(logit, p_hit, dist_m, n, z_m, z_m >= z_max_m,
                                  sigma_m, dP_da, NULL, NULL);
    return rc;
}

int sm_fm_cone_ratio(const float *logit, const float *p_hit,
                     const float *dist_m, int32_t n, float z_m,
                     float z_max_m, float sigma_m, float *ratio,
                     float *log_likelihood)
{
    int rc = check_cone(logit, p_hit, dist_m, n, z_m, z_max_m, sigma_m,
                        ratio, log_likelihood);
    if (rc == SM_OK)
        *log_likelihood = cone_ratio(logit, p_hit, dist_m, n, z_m, z_m >= z_max_m,
                                     sigma_m, ratio, NULL, NULL);
    return rc;
}

void sm_fm_apply(sm_grid *grid, const sm_fm_params *fm, float z_m,
                 float z_max_m, sm_workspace *ws, sm_stats *stats)
{
    const int32_t n = ws->n_cells;
    const float lim = fm->logit_max;
    float log_p;
    int32_t i;
    for (i = 0; i < n; i++)
        ws->logit[i] = grid->cells[ws->cell[i]];
    /* The sort's staging arrays are free now: they hold r_i and 1 - r_i. */
    log_p = cone_ratio(ws->logit, ws->p_hit, ws->dist_m, n, z_m, z_m >= z_max_m,
                       fm->sigma_m, ws->grad, ws->tmp_dist_m, ws->tmp_bearing_rad);
    if (log_p == -INFINITY) {
        /* Nothing in the cone can explain the reading. */
        stats->underflow++;
        return;
    }
    for (i = 0; i < n; i++) {
        float step = sm_clampf(ws->grad[i], -fm->grad_max, fm->grad_max);
        grid->cells[ws->cell[i]] =
            sm_clampf(ws->logit[i] + fm->learning_rate * step, -lim, lim);
    }
}
