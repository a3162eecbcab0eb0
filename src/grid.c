/* The grid: caller-owned logits and world <-> cell conversion. */
#include "sm_internal.h"

int sm_grid_corners_ok(float origin_x_m, float origin_y_m, int32_t width,
                       int32_t height, float resolution_m)
{
    /* Both sides at most 2 * SM_WORLD_MAX_CELLS, so the far corner's
     * float arithmetic stays small and finite. */
    if (width > 2 * SM_WORLD_MAX_CELLS || height > 2 * SM_WORLD_MAX_CELLS)
        return 0;
    return sm_in_world(origin_x_m, resolution_m) && sm_in_world(origin_y_m, resolution_m) &&
           sm_in_world(origin_x_m + (float)width * resolution_m, resolution_m) &&
           sm_in_world(origin_y_m + (float)height * resolution_m, resolution_m);
}

int sm_grid_args(const sm_grid *grid, const void *a, const void *b)
{
    if (grid == NULL || a == NULL || b == NULL)
        return SM_ERR_NULL;
    return sm_grid_ready(grid) ? SM_OK : SM_ERR_NOT_INIT;
}

int sm_grid_init(sm_grid *grid, const sm_grid_config *cfg, float prior_logit)
{
    if (grid == NULL || cfg == NULL || cfg->cells == NULL)
        return SM_ERR_NULL;
    if (cfg->width < 1 || cfg->height < 1 || !sm_resolution_ok(cfg->resolution_m) ||
        !sm_finite(prior_logit) || (int64_t)cfg->width * cfg->height > INT32_MAX ||
        !sm_grid_corners_ok(cfg->origin_x_m, cfg->origin_y_m, cfg->width, cfg->height,
                            cfg->resolution_m))
        return SM_ERR_GRID;
    if ((size_t)cfg->width * (size_t)cfg->height > cfg->n_cells)
        return SM_ERR_BUFFER;
    grid->cells = cfg->cells;
    grid->width = cfg->width;
    grid->height = cfg->height;
    grid->resolution_m = cfg->resolution_m;
    grid->origin_x_m = cfg->origin_x_m;
    grid->origin_y_m = cfg->origin_y_m;
    grid->magic = SM_GRID_MAGIC;
    return sm_grid_fill(grid, prior_logit);
}

int sm_grid_fill(sm_grid *grid, float prior_logit)
{
    size_t i, n;
    int rc = sm_grid_args(grid, grid, grid);
    if (rc != SM_OK)
        return rc;
    if (!sm_finite(prior_logit))
        return SM_ERR_ARG;
    n = (size_t)grid->width * (size_t)grid->height;
    for (i = 0; i < n; i++)
        grid->cells[i] = prior_logit;
    return SM_OK;
}

int sm_pose_in_world(const sm_pose *p, float res_m)
{
    return sm_in_world(p->x_m, res_m) && sm_in_world(p->y_m, res_m) && sm_finite(p->theta_rad);
}

int sm_floor_cell(float v_m, float origin_m, float res_m, float less, int32_t *out)
{
    return sm_to_i32(floorf((v_m - origin_m) / res_m - less), -SM_I32_SAFE, SM_I32_SAFE, out);
}

int sm_grid_point_cell(const sm_grid *grid, float x_m, float y_m, int32_t *col, int32_t *row)
{
    int32_t c, r;
    if (!sm_floor_cell(x_m, grid->origin_x_m, grid->resolution_m, 0.0f, &c) ||
        !sm_floor_cell(y_m, grid->origin_y_m, grid->resolution_m, 0.0f, &r))
        return 0;
    *col = c;
    *row = r;
    return 1;
}

/* Cell (c, r) lies on the grid: one unsigned compare per axis, as a
 * ready grid's sides are >= 1. */
static int on_grid(const sm_grid *grid, int32_t c, int32_t r)
{
    return (uint32_t)c < (uint32_t)grid->width && (uint32_t)r < (uint32_t)grid->height;
}

int sm_grid_world_to_cell(const sm_grid *grid, float x_m, float y_m,
                          int32_t *col, int32_t *row)
{
    int32_t c, r;
    int rc = sm_grid_args(grid, col, row);
    if (rc != SM_OK)
        return rc;
    if (!sm_grid_point_cell(grid, x_m, y_m, &c, &r) ||
        !on_grid(grid, c, r))
        return SM_ERR_ARG;
    *col = c;
    *row = r;
    return SM_OK;
}

int sm_grid_cell_to_world(const sm_grid *grid, int32_t col, int32_t row,
                          float *x_m, float *y_m)
{
    int rc = sm_grid_args(grid, x_m, y_m);
    if (rc != SM_OK)
        return rc;
    if (!on_grid(grid, col, row))
        return SM_ERR_ARG;
    *x_m = grid->origin_x_m + ((float)col + 0.5f) * grid->resolution_m;
    *y_m = grid->origin_y_m + ((float)row + 0.5f) * grid->resolution_m;
    return SM_OK;
}

int sm_grid_probability(const sm_grid *grid, float *out, size_t n_out)
{
    size_t i, n;
    int rc = sm_grid_args(grid, out, out);
    if (rc != SM_OK)
        return rc;
    n = (size_t)grid->width * (size_t)grid->height;
    if (n_out < n)
        return SM_ERR_BUFFER;
    for (i = 0; i < n; i++)
        out[i] = 1.0f / (1.0f + expf(-grid->cells[i]));
    return SM_OK;
}
