/* The cone rasteriser: the grid cells one sonar reading speaks about, in
 * beam order (nearest first). */
#include "sm_internal.h"

#if SM_MAX_CONE_CELLS > 65535
#error "SM_MAX_CONE_CELLS must fit the uint16_t bin counters"
#endif

/* Grid coordinate of a world coordinate, saturated so it converts to int. */
static int32_t to_index(float v)
{
    return (int32_t)sm_clampf(floorf(v), -1.0e9f, 1.0e9f);
}

/* Strict beam order: distance, then |bearing|, then cell index. */
static int before(float d_a, float b_a, int32_t c_a,
                  float d_b, float b_b, int32_t c_b)
{
    if (d_a != d_b)
        return d_a < d_b;
    if (b_a != b_b)
        return b_a < b_b;
    return c_a < c_b;
}

/* Counting sort by distance bin from the tmp_ arrays into the output
 * arrays, then an insertion pass that only moves cells within a bin. */
static void sort_cone(sm_workspace *ws, int32_t n, float z_max_m,
                      float resolution_m)
{
    int32_t nbins, i, b, total;
    float bin_m = resolution_m * 0.125f;
    float inv_bin;
    nbins = (int32_t)(z_max_m / bin_m) + 1;
    if (nbins > SM_MAX_DIST_BINS) {
        nbins = SM_MAX_DIST_BINS;
        bin_m = z_max_m / (float)(nbins - 1);
    }
    inv_bin = 1.0f / bin_m;
    for (b = 0; b <= nbins; b++)
        ws->bin_count[b] = 0;
    for (i = 0; i < n; i++) {
        b = (int32_t)(ws->tmp_dist_m[i] * inv_bin);
        if (b >= nbins)
            b = nbins - 1;
        ws->bin_count[b + 1]++;
    }
    for (b = 0, total = 0; b < nbins; b++) {
        total += ws->bin_count[b + 1];
        ws->bin_count[b + 1] = (uint16_t)total;
    }
    for (i = 0; i < n; i++) {
        int32_t at;
        b = (int32_t)(ws->tmp_dist_m[i] * inv_bin);
        if (b >= nbins)
            b = nbins - 1;
        at = ws->bin_count[b]++;
        ws->cell[at] = ws->tmp_cell[i];
        ws->dist_m[at] = ws->tmp_dist_m[i];
        ws->bearing_rad[at] = ws->tmp_bearing_rad[i];
    }
    for (i = 1; i < n; i++) {
        int32_t c = ws->cell[i], j = i;
        float d = ws->dist_m[i], br = ws->bearing_rad[i];
        while (j > 0 && before(d, br, c, ws->dist_m[j - 1],
                               ws->bearing_rad[j - 1], ws->cell[j - 1])) {
            ws->cell[j] = ws->cell[j - 1];
            ws->dist_m[j] = ws->dist_m[j - 1];
            ws->bearing_rad[j] = ws->bearing_rad[j - 1];
            j--;
        }
        ws->cell[j] = c;
        ws->dist_m[j] = d;
        ws->bearing_rad[j] = br;
    }
}

int sm_cone_rasterize(const sm_grid *grid, const sm_sensor *sensor,
                      const sm_pose *sensor_pose, sm_workspace *ws)
{
    float sx, sy, ax, ay, z, cos_half, half, res, min_x, max_x, min_y, max_y;
    float ex[2], ey[2];
    int32_t c0, c1, r0, r1, r, c, n = 0, e;
    if (grid == NULL || sensor == NULL || sensor_pose == NULL || ws == NULL)
        return SM_ERR_NULL;
    ws->n_cells = 0;
    if (!sm_grid_ready(grid))
        return SM_ERR_NOT_INIT;
    sx = sensor_pose->x_m;
    sy = sensor_pose->y_m;
    if (!sm_finite(sx) || !sm_finite(sy) || !sm_finite(sensor_pose->theta_rad))
        return SM_ERR_POSE;
    z = sensor->z_max_m;
    half = 0.5f * sensor->cone_rad;
    ax = cosf(sensor_pose->theta_rad);
    ay = sinf(sensor_pose->theta_rad);
    cos_half = cosf(half);
    res = grid->resolution_m;

    /* Bounding box: apex, both edge ends, and the arc's extreme points in
     * the axis directions the cone contains. */
    min_x = max_x = sx;
    min_y = max_y = sy;
    ex[0] = cosf(sensor_pose->theta_rad - half);
    ey[0] = sinf(sensor_pose->theta_rad - half);
    ex[1] = cosf(sensor_pose->theta_rad + half);
    ey[1] = sinf(sensor_pose->theta_rad + half);
    for (e = 0; e < 2; e++) {
        min_x = fminf(min_x, sx + z * ex[e]);
        max_x = fmaxf(max_x, sx + z * ex[e]);
        min_y = fminf(min_y, sy + z * ey[e]);
        max_y = fmaxf(max_y, sy + z * ey[e]);
    }
    if (ax >= cos_half)  max_x = sx + z;
    if (-ax >= cos_half) min_x = sx - z;
    if (ay >= cos_half)  max_y = sy + z;
    if (-ay >= cos_half) min_y = sy - z;

    /* Cells whose centres may lie in the box, one cell of slack each way
     * (the exact test below decides), clipped to the grid. */
    c0 = to_index((min_x - grid->origin_x_m) / res - 0.5f);
    c1 = to_index((max_x - grid->origin_x_m) / res - 0.5f) + 1;
    r0 = to_index((min_y - grid->origin_y_m) / res - 0.5f);
    r1 = to_index((max_y - grid->origin_y_m) / res - 0.5f) + 1;
    if (c0 < 0) c0 = 0;
    if (r0 < 0) r0 = 0;
    if (c1 > grid->width - 1) c1 = grid->width - 1;
    if (r1 > grid->height - 1) r1 = grid->height - 1;

    for (r = r0; r <= r1; r++) {
        float vy = grid->origin_y_m + ((float)r + 0.5f) * res - sy;
        for (c = c0; c <= c1; c++) {
            float vx = grid->origin_x_m + ((float)c + 0.5f) * res - sx;
            float d2 = vx * vx + vy * vy, d, along;
            if (d2 > z * z)
                continue;
            d = sqrtf(d2);
            along = vx * ax + vy * ay;
            if (along < d * cos_half)
                continue;
            if (n >= SM_MAX_CONE_CELLS)
                return SM_ERR_CONE_TOO_BIG;
            ws->tmp_cell[n] = r * grid->width + c;
            ws->tmp_dist_m[n] = d;
            ws->tmp_bearing_rad[n] = fabsf(atan2f(vy * ax - vx * ay, along));
            n++;
        }
    }
    sort_cone(ws, n, z, res);
    for (c = 0; c < n; c++)
        ws->p_hit[c] = sm_sensor_p_hit(sensor, ws->dist_m[c], ws->bearing_rad[c]);
    ws->n_cells = n;
    return n;
}
