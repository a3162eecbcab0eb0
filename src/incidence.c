/* Surfaces seen at a slant (docs/model.md section 3): a smooth surface met
 * beyond a critical incidence mirrors the pulse away, so for that beam its
 * cells are weak reflectors. The surface normal comes from the map: the
 * principal axes of the occupancy evidence in a window around the cell,
 * which a one-cell wall has although its gradient is zero. */
#include "sm_internal.h"

#ifndef __OPTIMIZE_SIZE__

#define SM_NORMAL_HALF 5          /* window half-width in cells: 11 x 11 */
#define SM_NORMAL_MASS_MIN 1.5f   /* evidence (in cells) below which no surface is seen */
#define SM_LINEAR_DIFFUSE 0.6f    /* linearity at or below: diffuse (minor axis >= 1/4 major) */
#define SM_SPECULAR_FLOOR 0.1f    /* p_hit factor of a clear surface well past the angle */
/* An echo came from some surface near its range: cells within this many
 * cells of it keep p_hit, so the echo keeps its explanation where it is. */
#define SM_ECHO_CELLS 3.0f
#define SM_SPECULAR_RAMP_RAD 0.1745329f /* 10 degrees from factor 1 to the floor */

/* Occupancy beyond the prior, in [0, 1]: cells the map knows nothing
 * about (or holds free) are no surface. */
static float evidence(float a, float a0, float r0)
{
    float r = 1.0f / (1.0f + sm_exp_neg(-fabsf(a)));
    r = a >= 0.0f ? r : 1.0f - r;
    return a > a0 ? (r - r0) / (1.0f - r0) : 0.0f;
}

int sm_surface_normal(const sm_grid *grid, int32_t cell, float prior_logit,
                      float *nx, float *ny, float *linearity)
{
    float r0, m = 0.0f, sx = 0.0f, sy = 0.0f, sxx = 0.0f, syy = 0.0f, sxy = 0.0f;
    float cxx, cyy, cxy, tr, diff, axis;
    int32_t col, row, dc, dr;
    if (!sm_grid_ready(grid) || nx == NULL || ny == NULL || linearity == NULL)
        return grid != NULL && grid->magic != SM_GRID_MAGIC ? SM_ERR_NOT_INIT : SM_ERR_NULL;
    if (cell < 0 || cell / grid->width >= grid->height || !sm_finite(prior_logit))
        return SM_ERR_ARG;
    *nx = *ny = *linearity = 0.0f;
    r0 = 1.0f / (1.0f + expf(-prior_logit));
    col = cell % grid->width;
    row = cell / grid->width;
    for (dr = -SM_NORMAL_HALF; dr <= SM_NORMAL_HALF; dr++) {
        for (dc = -SM_NORMAL_HALF; dc <= SM_NORMAL_HALF; dc++) {
            float w, x = (float)dc, y = (float)dr;
            if (col + dc < 0 || col + dc >= grid->width || row + dr < 0 || row + dr >= grid->height)
                continue;
            w = evidence(grid->cells[cell + dr * grid->width + dc], prior_logit, r0);
            m += w;
            sx += w * x;
            sy += w * y;
            sxx += w * x * x;
            syy += w * y * y;
            sxy += w * x * y;
        }
    }
    if (!(m >= SM_NORMAL_MASS_MIN))
        return SM_OK;   /* no surface here: no normal */
    sx /= m;
    sy /= m;
    cxx = sxx / m - sx * sx;
    cyy = syy / m - sy * sy;
    cxy = sxy / m - sx * sy;
    tr = cxx + cyy;
    diff = sqrtf((cxx - cyy) * (cxx - cyy) + 4.0f * cxy * cxy);
    if (!(tr > 1e-6f))
        return SM_OK;   /* a point: every direction alike */
    /* The major axis; the normal is perpendicular to it. */
    axis = 0.5f * atan2f(2.0f * cxy, cxx - cyy);
    *nx = -sinf(axis);
    *ny = cosf(axis);
    *linearity = sm_clampf(diff / tr, 0.0f, 1.0f);
    return SM_OK;
}

int sm_incidence_scale(const sm_grid *grid, const sm_pose *sensor_pose,
                       const int32_t *cell, const float *dist_m, float *p_hit,
                       int32_t n, float z_m, float critical_rad, float prior_logit)
{
    const float before_m = z_m - SM_ECHO_CELLS * grid->resolution_m;
    const float cos_c = cosf(critical_rad);
    float r0;
    int32_t i;
    if (!sm_grid_ready(grid))
        return grid != NULL ? SM_ERR_NOT_INIT : SM_ERR_NULL;
    if (sensor_pose == NULL || (n > 0 && (cell == NULL || dist_m == NULL || p_hit == NULL)))
        return SM_ERR_NULL;
    if (n < 0 || n > SM_MAX_CONE_CELLS || !sm_finite(sensor_pose->x_m) ||
        !sm_finite(sensor_pose->y_m) || !(critical_rad >= 0.0f && critical_rad <= 0.5f * SM_PI_F) ||
        !sm_finite(prior_logit) || isnan(z_m))
        return SM_ERR_ARG;
    for (i = 0; i < n; i++)
        if (cell[i] < 0 || cell[i] / grid->width >= grid->height)
            return SM_ERR_ARG;   /* before any p_hit moves */
    if (critical_rad == 0.0f)
        return SM_OK;   /* off */
    r0 = 1.0f / (1.0f + expf(-prior_logit));
    /* Cells sorted by distance: only those the beam passed before its echo. */
    for (i = 0; i < n && dist_m[i] < before_m; i++) {
        float own, nx, ny, lin, bx, by, len, cos_inc, inc, past, f;
        int32_t c = cell[i];
        own = evidence(grid->cells[c], prior_logit, r0);
        if (own <= 0.0f)
            continue;   /* free or unknown: no surface to mirror off */
        sm_surface_normal(grid, c, prior_logit, &nx, &ny, &lin);
        if (lin <= SM_LINEAR_DIFFUSE)
            continue;   /* corner, post, blob: echoes from any side */
        bx = grid->origin_x_m + ((float)(c % grid->width) + 0.5f) * grid->resolution_m - sensor_pose->x_m;
        by = grid->origin_y_m + ((float)(c / grid->width) + 0.5f) * grid->resolution_m - sensor_pose->y_m;
        len = sqrtf(bx * bx + by * by);
        cos_inc = len > 0.0f ? fabsf(bx * nx + by * ny) / len : 1.0f;
        if (cos_inc >= cos_c)
            continue;
        inc = acosf(sm_clampf(cos_inc, 0.0f, 1.0f));
        past = sm_clampf((inc - critical_rad) / SM_SPECULAR_RAMP_RAD, 0.0f, 1.0f);
        f = 1.0f - past * (1.0f - SM_SPECULAR_FLOOR);
        /* Weighted by how sure the map is that the cell is a surface. */
        f = 1.0f - own * (1.0f - f);
        p_hit[i] *= f;
    }
    return SM_OK;
}

#else
/* The size-optimised (microcontroller) build leaves the slant term out: off
 * by default and not paying (docs/model.md), it would take 1.3 KB of the
 * mapper's 13 KiB flash budget (mcu/budget.py). */
int sm_surface_normal(const sm_grid *grid, int32_t cell, float prior_logit,
                      float *nx, float *ny, float *linearity)
{
    (void)grid, (void)cell, (void)prior_logit, (void)nx, (void)ny, (void)linearity;
    return SM_ERR_ARG;
}

int sm_incidence_scale(const sm_grid *grid, const sm_pose *sensor_pose,
                       const int32_t *cell, const float *dist_m, float *p_hit,
                       int32_t n, float z_m, float critical_rad, float prior_logit)
{
    (void)grid, (void)sensor_pose, (void)cell, (void)dist_m, (void)p_hit, (void)n, (void)z_m;
    (void)critical_rad, (void)prior_logit;
    return SM_ERR_ARG;
}
#endif
