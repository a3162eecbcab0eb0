/* The forward sensor model: likelihood of one reading given the cone's
 * logits, its exact O(N) gradient, and the gradient-ascent update. */
#define SM_KERNELS_HERE   /* the -Os copy of the shared helpers */
#include "sm_internal.h"


/* Below this the linear passes lose P to underflow: use logs. */
#define SM_P_LINEAR_MIN 1.0e-20f

/* sm_fm_cone_log_ratio's flush level (see cone_passes): what it drops moves the
 * ratio (1/P) dP/da by under n eta 1e-30 / P <= n eta 1e-10. The passes'
 * only other level is 0 (no flush), so -log of it is a constant. */
#define SM_RATIO_TINY 1.0e-30f
#define SM_NEG_LOG_TINY 69.0775528f   /* -log(SM_RATIO_TINY), as float */

/* r = sigmoid(a) and s = 1 - r, each without cancellation: near the
 * logit clamp 1 - r in float32 would keep only a digit or two, and the
 * free-space term is a product of (1 - p r) = (1 - p) + p s. */
static void sigmoid2(float a, float *r, float *s)
{
    float e = sm_exp_neg(-fabsf(a)), big = 1.0f / (1.0f + e), small = e * big;
    *r = a >= 0.0f ? big : small;
    *s = a >= 0.0f ? small : big;
}

/* The per-cell kernels of cone_passes on m <= SM_BLOCK cells, written
 * into local arrays (nothing else can alias them, so with m == SM_BLOCK
 * gcc -O2 vectorises the loops; see cells()). */
static void sigmoid_cells(const float *a, float *r, float *s, int32_t m)
{
    int32_t j;
    for (j = 0; j < m; j++)
        sigmoid2(a[j], &r[j], &s[j]);
}

/* g = eta exp(-(z - d)^2 k), 0 where the exponent reaches g_arg_max. */
static void gauss_cells(const float *d, float *g, float z_m, float k, float eta,
                        float g_arg_max, int32_t m)
{
    int32_t j;
    for (j = 0; j < m; j++) {
        float dz = z_m - d[j], e = dz * dz * k;
        g[j] = sm_keep_if(e < g_arg_max, eta * sm_exp_neg(-e));
    }
}

/* p_hit and g given: pg = p r g, and in place r -> p r s, s -> (1 - p)
 * + p s (the cell's factor of U). */
static void terms_cells(const float *p, float *pg, float *r, float *s, const float *g,
                        int32_t m)
{
    int32_t j;
    for (j = 0; j < m; j++) {
        float pr = p[j] * r[j];
        r[j] = pr * s[j];
        s[j] = (1.0f - p[j]) + p[j] * s[j];
        pg[j] = pr * g[j];
    }
}

static void copy_cells(float *to, const float *from, int32_t m)
{
    int32_t j;
    for (j = 0; j < m; j++)
        to[j] = from[j];
}

static void scale_cells(float *restrict v, float f, int32_t m)
{
    int32_t j;
    for (j = 0; j < m; j++)
        v[j] *= f;
}

void sm_fm_cone_gauss(sm_fm_cone *c, float sigma_m)
{
    const float two_pi_var = 2.0f * SM_PI_F * sigma_m * sigma_m;
    c->k = 1.0f / (2.0f * sigma_m * sigma_m);
    c->eta = 1.0f / sqrtf(two_pi_var);
    c->log_eta = -0.5f * logf(two_pi_var);
}

/* Forward pass first (U_i into dP_da[i]; r_i, s_i into the buffers if
 * given), then a backward pass that builds T_{i+1} and finishes
 * dP/da_i = U_i (g_i - T_{i+1}) p_i r_i s_i. No division by (1 - q_i),
 * so q_i = 1 is harmless. Both go SM_BLOCK cells at a time: the
 * sigmoids, Gaussians and per-cell products of a block first (vectorised),
 * then the serial recurrence over it.
 *
 * U, T and exp(-(z - d)^2 / 2 sigma^2) below `tiny` (0: none) are flushed
 * to 0, or float32 would crawl through subnormals (ten to a hundred times
 * slower per operation on x86); that moves P and each dP/da by under
 * n eta tiny. The passes stop early where the rest of the cone cannot
 * move P or the gradient: past the cell where U reaches 0, or, for an
 * echo, past the distance where g does (every later g and T is 0). Those
 * cells get dP/da = 0; *n_live (may be NULL) gets the cells before the
 * stop, the only ones whose r_buf, s_buf are sure to be set. */
static float cone_passes(const sm_fm_cone *c, float tiny, float *dP_da,
                         float *r_buf, float *s_buf, int32_t *n_live)
{
    const float *logit = c->logit, *p_hit = c->p_hit, *dist_m = c->dist_m;
    const float z_m = c->z_m, k = c->k, eta = c->eta;
    const int32_t n = c->n;
    const int free_end = c->free_end, echo = sm_finite(z_m);
    /* sm_exp_neg is 0 below -87.34 anyway. */
    const float g_arg_max = tiny > 0.0f ? SM_NEG_LOG_TINY : 87.4f;
    const float far_m = echo && !free_end ? z_m + sqrtf(g_arg_max / k) : INFINITY;
    float u = 1.0f, t = free_end ? 1.0f : 0.0f;
    /* b_r, b_s zeroed for gcc -fanalyzer (make lint), which loses track
     * of m between the kernels that fill them and the loops that read. */
    float b_p[SM_BLOCK], b_r[SM_BLOCK] = {0}, b_s[SM_BLOCK] = {0}, b_d[SM_BLOCK];
    int32_t i, j, m, b, live = n;
    for (b = 0; b < live; b += SM_BLOCK) {
        m = sm_block_len(n - b);
        cells(sigmoid_cells, m, logit + b, b_r, b_s);
        if (r_buf != NULL) {
            cells(copy_cells, m, r_buf + b, b_r);
            cells(copy_cells, m, s_buf + b, b_s);
        }
        for (j = 0; j < m; j++) {
            i = b + j;
            if (dist_m[i] > far_m) {
                live = i;
                break;
            }
            dP_da[i] = u;
            u *= (1.0f - p_hit[i]) + p_hit[i] * b_s[j];
            if (u < tiny) {
                live = i + 1;
                t = 0.0f;   /* weighted by U = 0 in P */
                break;
            }
        }
    }
    if (n_live != NULL)
        *n_live = live;
    memset(dP_da + live, 0, (size_t)(n - live) * sizeof *dP_da);
    for (b = (live - 1) / SM_BLOCK * SM_BLOCK; live > 0 && b >= 0; b -= SM_BLOCK) {
        m = sm_block_len(live - b);
        if (r_buf != NULL) {
            cells(copy_cells, m, b_r, r_buf + b);
            cells(copy_cells, m, b_s, s_buf + b);
        } else {
            cells(sigmoid_cells, m, logit + b, b_r, b_s);
        }
        if (echo)
            cells(gauss_cells, m, dist_m + b, b_d, z_m, k, eta, g_arg_max);
        else
            memset(b_d, 0, sizeof b_d);
        cells(terms_cells, m, p_hit + b, b_p, b_r, b_s, b_d);
        for (j = m - 1; j >= 0; j--) {
            i = b + j;
            dP_da[i] = dP_da[i] * (b_d[j] - t) * b_r[j];
            t = b_p[j] + b_s[j] * t;
            if (t < tiny)
                t = 0.0f;
        }
    }
    return t;
}


/* The log-domain pass of sm_fm_cone_ratio (see the header). ratio[]
 * first holds the log of each cell's term of P, then the result.
 * Returns log P. */
SM_NOINLINE static float ratio_in_logs(const sm_fm_cone *c, float *ratio, float *r_buf,
                                      float *s_buf)
{
    const float *logit = c->logit, *p_hit = c->p_hit, *dist_m = c->dist_m;
    const float z_m = c->z_m, k = c->k, log_eta = c->log_eta;
    const int32_t n = c->n;
    const int free_end = c->free_end, echo = sm_finite(z_m);
    float log_u = 0.0f, top = -INFINITY, l_free, total = 0.0f, tail;
    int32_t i;
    for (i = 0; i < n; i++) {
        float p = p_hit[i], r, s, dz = z_m - dist_m[i];
        sigmoid2(logit[i], &r, &s);
        if (r_buf != NULL) {
            r_buf[i] = r;
            s_buf[i] = s;
        }
        /* log p + log r, not log q: p r underflows to 0 for a subnormal p. */
        ratio[i] = (echo && p > 0.0f && r > 0.0f)
                       ? log_u + sm_log(p) + sm_log(r) + log_eta - dz * dz * k
                       : -INFINITY;
        top = fmaxf(top, ratio[i]);
        log_u += sm_log((1.0f - p) + p * s);
    }
    l_free = free_end ? log_u : -INFINITY;
    top = fmaxf(top, l_free);
    if (top == -INFINITY) {
        memset(ratio, 0, (size_t)n * sizeof *ratio);
        return -INFINITY;
    }
    for (i = 0; i < n; i++) {
        ratio[i] = sm_exp_neg(ratio[i] - top);  /* now the unscaled share */
        total += ratio[i];
    }
    total += sm_exp_neg(l_free - top);
    tail = sm_exp_neg(l_free - top) / total;
    for (i = n - 1; i >= 0; i--) {
        float p = p_hit[i], r, s, w = ratio[i] / total, keep;
        sigmoid2(logit[i], &r, &s);
        keep = (1.0f - p) + p * s;
        ratio[i] = s * w - (keep > 0.0f ? p * r * s / keep : 0.0f) * tail;
        tail += w;
    }
    return top + logf(total);
}

float sm_fm_cone_log_ratio(const sm_fm_cone *c, float *ratio, float *r_buf, float *s_buf,
                          int32_t *n_live)
{
    int32_t i, live;
    float p = cone_passes(c, SM_RATIO_TINY, ratio, r_buf, s_buf, &live);
    if (p >= SM_P_LINEAR_MIN && sm_finite(p)) {
        float inv_p = 1.0f / p;
        for (i = 0; i < live; i += SM_BLOCK)
            cells(scale_cells, sm_block_len(live - i), ratio + i, inv_p);
        if (n_live != NULL)
            *n_live = live;
        return logf(p);
    }
    if (n_live != NULL)
        *n_live = c->n;
    /* The buffers hold only the passes' live cells: sigmoids afresh, into
     * them too, for every cell (*n_live). */
    return ratio_in_logs(c, ratio, r_buf, s_buf);
}

float sm_fm_cone_likelihood(const sm_fm_cone *c, float *dP_da)
{
    return cone_passes(c, 0.0f, dP_da, NULL, NULL, NULL);
}

/* The failure mixture P' = c + w P of a reading (docs/model.md), in logs:
 * log c (-inf when c = 0) and log w. */
static void mixture_logs(const sm_sensor *s, float z_m, float *log_c, float *log_w)
{
    /* The density's division in logs: a tiny p_random over the range would
     * underflow to 0 in float32 and drop a term that still counts against
     * a P far below 1e-38. */
    float c = z_m >= s->z_max_m ? s->p_miss : s->p_random;
    *log_c = c > 0.0f ? logf(c) : -INFINITY;
    if (z_m < s->z_max_m)
        *log_c -= logf(s->z_max_m - s->z_min_m);
    *log_w = logf(1.0f - s->p_miss - s->p_random);
}

/* ratio[0 .. live) (the base model's (1/P) dP/da) scaled by lambda =
 * w P / (c + w P), the chance that the cone model, not a failure,
 * produced the reading; P given as log_p. Never 0/0: lambda = 0 when
 * P = 0. Returns log(c + w P) (-inf only if both terms are 0). */
static float responsibility(float log_p, float log_c, float log_w, float *ratio, int32_t live)
{
    float log_wp = log_w + log_p, top = fmaxf(log_c, log_wp), log_mix, lambda;
    int32_t i;
    if (top == -INFINITY)
        return -INFINITY;
    log_mix = top + logf(sm_exp_neg(log_c - top) + sm_exp_neg(log_wp - top));
    lambda = log_p == -INFINITY ? 0.0f : sm_exp_neg(log_wp - log_mix);
    if (lambda != 1.0f)
        for (i = 0; i < live; i++)
            ratio[i] *= lambda;
    return log_mix;
}

float sm_fm_mixture(const sm_sensor *sensor, float z_m, float log_p, float *ratio, int32_t live)
{
    float log_c, log_w;
    mixture_logs(sensor, z_m, &log_c, &log_w);
    return responsibility(log_p, log_c, log_w, ratio, live);
}

/* log P of the cone with each cell's blocking occupancy cut to its
 * evidence beyond the prior r0 = sigmoid(a0), max(0, r - r0) / (1 - r0),
 * while echoes are explained by the full r (fm_params.failure_vs_evidence):
 * cells the map knows nothing about neither block the beam nor contradict
 * it. Only the mixture weight lambda = w P / (c + w P) is taken from it, so
 * it is summed linearly, not in logs: every term is at most eta, and P
 * underflows only below float32's 1e-38, where lambda < 1e-38 / c (with
 * no failure terms, c = 0, lambda is 1 for any P, 0 included). No flush
 * of U: a legal p_miss of 1e-30 still weighs a P of 1e-32. Hit terms more
 * than 10 sigma from z (under e^-50 of a peak) are left out, and an
 * echo's cone ends past them; cells at or below the prior block nothing;
 * U at 0 (or a rounding below it) ends it. r: the passes' (r_buf, cells
 * before `live`), else afresh. */
static float evidence_log_p(const sm_fm_cone *c, float a0, const float *r_buf, int32_t live)
{
    const float *logit = c->logit, *p_hit = c->p_hit, *dist_m = c->dist_m;
    const float z_m = c->z_m, k = c->k;
    const int32_t n = c->n;
    const int echo = sm_finite(z_m);
    float u = 1.0f, hits = 0.0f, r0, s0, inv_s0;
    int32_t i;
    sigmoid2(a0, &r0, &s0);
    inv_s0 = 1.0f / s0;
    for (i = 0; i < n && u > 0.0f; i++) {
        float p = p_hit[i], r, s, dz = z_m - dist_m[i], e = dz * dz * k;
        int hit = echo && e < 50.0f, blocks = logit[i] > a0;
        if (!hit && !c->free_end && dz < 0.0f)
            break;   /* past the echo's window: no later cell counts */
        if (!(hit || blocks))
            continue;
        if (i < live)
            r = r_buf[i];   /* the passes' own sigmoid */
        else
            sigmoid2(logit[i], &r, &s);
        if (hit)
            hits += u * p * r * sm_exp_neg(-e);
        if (blocks) {
            u *= 1.0f - p * ((r - r0) * inv_s0);
            u = sm_keep_if(u > 0.0f, u);
        }
    }
    return logf(c->eta * hits + (c->free_end ? u : 0.0f));
}

/* One gradient step on a cell: Algorithm 1's clipped ratio, then the clamp. */
static float fm_step(const sm_fm_params *fm, float a, float ratio)
{
    float step = sm_clampf(ratio, -fm->grad_max, fm->grad_max);
    return sm_clampf(a + fm->learning_rate * step, -fm->logit_max, fm->logit_max);
}

float sm_fm_reach_m(const sm_fm_params *fm, float z_m, float z_max_m)
{
    /* cone_passes stops at z + sqrt(-log(tiny) / k): past it every g and T
     * is flushed to 0, so cells there get no step; rasterising them would
     * be wasted. No echo: the free term reaches the whole cone. */
    const float k = 1.0f / (2.0f * fm->sigma_m * fm->sigma_m);
    float reach;
    if (!sm_finite(z_m) || z_m >= z_max_m)
        return z_max_m;
    reach = z_m + sqrtf(SM_NEG_LOG_TINY / k);
    return reach < z_max_m ? reach : z_max_m;
}

/* Turns the base model's (1/P) dP/da of a reading, in ws->grad with log P
 * given, into d log P'/da under the sensor's failure mixture. Kept out of
 * line: its frame sits beside the passes', not on top of them. */
SM_NOINLINE static void weigh(const sm_fm_params *fm, float prior_logit,
                              const sm_sensor *sensor, const sm_fm_cone *c, sm_ws *ws,
                              float log_p, int32_t live)
{
    if (fm->failure_vs_evidence)
        log_p = evidence_log_p(c, prior_logit, ws->u.rs.r, live);
    (void)sm_fm_mixture(sensor, c->z_m, log_p, ws->grad, live);
}

/* Writes the steps of ws->grad (cells past `live` have ratio 0: they keep
 * their logits), backward for the shadow rules (sonarmap.h, docs/model.md
 * section 7): an echo's credit (step > 0) goes to 0 where a cell later in
 * the cone at shadow_logit or above, the nearest such to z so far
 * (`owner`), is nearer to z than this one plus sigma; it owns its echo. A
 * cell the map holds free (below the prior) is shadowed so by a cell at
 * shadow_free_logit or above too, if that lies 0.75 sigma or more farther
 * along the beam (`front`, over the cells j > i the lagging index has
 * passed): an echo that a fairly sure reflector behind the cell explains
 * as well is no evidence against the free space the map holds there,
 * while cells beside the reflector on its arc and cells at or above the
 * prior (a wall still being learnt) keep their credit. No test for a
 * no-echo (no step > 0, g = 0) or thresholds of +inf (no owner). Out of
 * line, so its frame sits beside the passes', not on top of them. */
SM_NOINLINE static void shadow_steps(sm_grid *grid, const sm_fm_params *fm, float prior_logit,
                                     float z_m, const sm_ws *ws, int32_t live)
{
    const float behind_m = 0.75f * fm->sigma_m;
    float owner = INFINITY, front = INFINITY;
    int32_t i, j;
    for (i = live, j = live - 1; i-- > 0;) {
        float off = fabsf(z_m - ws->dist_m[i]), step = ws->grad[i], a = ws->logit[i];
        for (; j > i && ws->dist_m[j] >= ws->dist_m[i] + behind_m; j--)
            if (ws->logit[j] >= fm->shadow_free_logit && fabsf(z_m - ws->dist_m[j]) < front)
                front = fabsf(z_m - ws->dist_m[j]);
        if (step > 0.0f && (a < prior_logit && front < owner ? front : owner) < off + fm->sigma_m)
            step = 0.0f;
        if (a >= fm->shadow_logit && off < owner)
            owner = off;
        grid->cells[ws->cell[i]] = fm_step(fm, a, step);
    }
}

void sm_fm_apply(sm_grid *grid, const sm_fm_params *fm, float prior_logit,
                 const sm_sensor *sensor, float z_m, sm_ws *ws, sm_stats *stats)
{
    sm_fm_cone c = {ws->logit, ws->p_hit, ws->dist_m, ws->n_cells, z_m,
                    z_m >= sensor->z_max_m, 0.0f, 0.0f, 0.0f};
    int32_t i, live;
    float log_p;
    sm_fm_cone_gauss(&c, fm->sigma_m);
    for (i = 0; i < c.n; i++)
        ws->logit[i] = grid->cells[ws->cell[i]];
    log_p = sm_fm_cone_log_ratio(&c, ws->grad, ws->u.rs.r, ws->u.rs.s, &live);
    if (log_p == -INFINITY) {
        /* Nothing in the cone can explain the reading. */
        sm_count(&stats->underflow);
        return;
    }
    weigh(fm, prior_logit, sensor, &c, ws, log_p, live);
    shadow_steps(grid, fm, prior_logit, z_m, ws, live);
}
