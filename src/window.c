/* The window: a grid that scrolls by whole cells to follow the robot, by
 * moving its view inside the caller's larger buffer (see the header for
 * the cost argument). */
#include <stdint.h>
#include <string.h>
#include "sm_internal.h"

/* Cells of the view [view, view + n) that lie in buffer[0 .. n_buffer),
 * as an offset, or -1. Compared as addresses: the grid may have been
 * bound to any memory. */
static int64_t view_offset(const float *buffer, size_t n_buffer,
                           const float *view, size_t n)
{
    uintptr_t b = (uintptr_t)buffer, v = (uintptr_t)view;
    size_t off;
    if (v < b || (v - b) % sizeof *view != 0)
        return -1;
    off = (v - b) / sizeof *view;
    if (off > n_buffer || n_buffer - off < n)
        return -1;
    return (int64_t)off;
}

/* Origin after a shift of d cells: from the lattice index when the
 * origin is on the world's cell lattice, so repeated shifts never drift. */
static float shifted_origin(float origin_m, float res_m, int32_t d)
{
    float k = floorf(origin_m / res_m + 0.5f);
    if (fabsf(origin_m / res_m - k) <= 0.01f && fabsf(k) < 8388608.0f)
        return (k + (float)d) * res_m;
    return origin_m + (float)d * res_m;
}

/* Hands the cells of the old view that have no place in the new one to
 * the callback, one run per row. Out of line: its frame sits beside
 * sm_grid_recenter's, not on top of it. */
SM_NOINLINE static void scroll_out(const sm_grid *g, int32_t d_col, int32_t d_row,
                       sm_scroll_out_fn fn, void *user)
{
    const int32_t w = g->width, h = g->height;
    /* Surviving old cells: col in [keep_c0, keep_c1), row likewise. */
    int32_t keep_c0 = d_col > 0 ? d_col : 0, keep_c1 = d_col < 0 ? w + d_col : w;
    int32_t keep_r0 = d_row > 0 ? d_row : 0, keep_r1 = d_row < 0 ? h + d_row : h;
    int32_t r;
    for (r = 0; r < h; r++) {
        const float *row = g->cells + (size_t)r * (size_t)w;
        if (r < keep_r0 || r >= keep_r1 || keep_c0 >= keep_c1) {
            fn(user, g, 0, r, w, row);
            continue;
        }
        if (keep_c0 > 0)
            fn(user, g, 0, r, keep_c0, row);
        if (keep_c1 < w)
            fn(user, g, keep_c1, r, w - keep_c1, row + keep_c1);
    }
}

/* Writes the prior into the cells of the new view that have no source:
 * whole rows for d_row, a band of columns in the others for d_col. */
static void scroll_in(sm_grid *g, int32_t d_col, int32_t d_row, float prior)
{
    const int32_t w = g->width, h = g->height;
    int32_t new_r0 = d_row < 0 ? -d_row : 0, new_r1 = d_row > 0 ? h - d_row : h;
    int32_t band_c0 = d_col > 0 ? w - d_col : 0, band_n = d_col < 0 ? -d_col : d_col;
    int32_t r, c;
    for (r = 0; r < h; r++) {
        float *row = g->cells + (size_t)r * (size_t)w;
        int32_t c0 = 0, n = w;
        if (r >= new_r0 && r < new_r1) {
            c0 = band_c0;
            n = band_n;
        }
        for (c = c0; c < c0 + n; c++)
            row[c] = prior;
    }
}

int sm_grid_recenter(sm_grid *grid, float *buffer, size_t n_buffer,
                     int32_t d_col, int32_t d_row, float prior_logit,
                     sm_scroll_out_fn on_scroll_out, void *user)
{
    size_t n;
    int64_t off, moved, slack;
    int32_t c, r;
    float new_x, new_y;
    int rc = sm_grid_args(grid, buffer, buffer);
    if (rc != SM_OK)
        return rc;
    n = (size_t)grid->width * (size_t)grid->height;
    if ((off = view_offset(buffer, n_buffer, grid->cells, n)) < 0)
        return SM_ERR_BUFFER;
    if (!sm_finite(prior_logit) || d_col <= -(1 << 30) || d_col >= (1 << 30) ||
        d_row <= -(1 << 30) || d_row >= (1 << 30))
        return SM_ERR_ARG;
    if (d_col == 0 && d_row == 0)
        return SM_OK;
    new_x = shifted_origin(grid->origin_x_m, grid->resolution_m, d_col);
    new_y = shifted_origin(grid->origin_y_m, grid->resolution_m, d_row);
    if (!sm_grid_corners_ok(new_x, new_y, grid->width, grid->height, grid->resolution_m))
        return SM_ERR_ARG;
    /* Beyond a whole window everything scrolls; the shift is then the same
     * as by one window, which keeps the view arithmetic small. */
    c = sm_clamp_i32(d_col, -grid->width, grid->width);
    r = sm_clamp_i32(d_row, -grid->height, grid->height);
    if (on_scroll_out != NULL)
        scroll_out(grid, c, r, on_scroll_out, user);
    if (c == grid->width || c == -grid->width || r == grid->height || r == -grid->height) {
        for (size_t i = 0; i < n; i++)
            grid->cells[i] = prior_logit;
    } else {
        moved = off + (int64_t)d_row * grid->width + d_col;
        slack = (int64_t)(n_buffer - n);
        if (moved < 0 || moved > slack) {
            /* Off the buffer: copy the view to the middle, once. Every
             * survivor goes from old index i to new index i - shift, so
             * one memmove of the span from the first survivor to the last
             * moves them all (the seams in between are refilled below). */
            int64_t to = slack / 2;
            int64_t first = (int64_t)(d_row > 0 ? d_row : 0) * grid->width +
                            (d_col > 0 ? d_col : 0);
            int64_t last = (int64_t)(d_row < 0 ? grid->height + d_row : grid->height) *
                               grid->width - (d_col < 0 ? -d_col : 0);
            memmove(buffer + to + first - ((int64_t)d_row * grid->width + d_col),
                    buffer + off + first, (size_t)(last - first) * sizeof *buffer);
            moved = to;
        }
        grid->cells = buffer + moved;
        scroll_in(grid, d_col, d_row, prior_logit);
    }
    grid->origin_x_m = new_x;
    grid->origin_y_m = new_y;
    return SM_OK;
}

/* Shift along one axis that brings `cell` back to `centre`, or 0 while it
 * is within the margin. */
static int32_t follow_shift(int32_t cell, int32_t centre, int32_t margin)
{
    int32_t d = cell - centre;
    return (d > margin || d < -margin) ? d : 0;
}

int sm_grid_follow(sm_grid *grid, float *buffer, size_t n_buffer,
                   float x_m, float y_m, int32_t margin_cells,
                   float prior_logit, sm_scroll_out_fn on_scroll_out,
                   void *user)
{
    int32_t col, row;
    int rc = sm_grid_args(grid, buffer, buffer);
    if (rc != SM_OK)
        return rc;
    if (!sm_finite(x_m) || !sm_finite(y_m) || margin_cells < 0)
        return SM_ERR_ARG;
    if (!sm_grid_point_cell(grid, x_m, y_m, &col, &row))
        return SM_ERR_ARG;
    return sm_grid_recenter(grid, buffer, n_buffer,
                            follow_shift(col, grid->width / 2, margin_cells),
                            follow_shift(row, grid->height / 2, margin_cells),
                            prior_logit, on_scroll_out, user);
}
