/* The true world: an occupancy raster with the library's grid over it for
 * the cones, and the geometry the sonar needs (wall normals, rays). */
#include <stdio.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "sim.h"

int sim_world_alloc(sim_world *w, int32_t width, int32_t height, float resolution_m,
                    float origin_x_m, float origin_y_m, char *err, size_t err_len)
{
    size_t n = (size_t)(width > 0 ? width : 0) * (size_t)(height > 0 ? height : 0);
    memset(w, 0, sizeof *w);
    w->width = width;
    w->height = height;
    w->resolution_m = resolution_m;
    w->origin_x_m = origin_x_m;
    w->origin_y_m = origin_y_m;
    if (n == 0 || n > ((size_t)1 << 28)) {
        snprintf(err, err_len, "a world of %ld x %ld cells", (long)width, (long)height);
        return -1;
    }
    w->occupied = calloc(n, 1);
    w->cells = malloc(sizeof(float) * n);
    if (!w->occupied || !w->cells) {
        snprintf(err, err_len, "out of memory for a %ld x %ld world", (long)width, (long)height);
        sim_world_free(w);
        return -1;
    }
    if (sm_grid_init(&w->grid, &(sm_grid_config){.cells = w->cells, .n_cells = n,
            .width = width, .height = height, .resolution_m = resolution_m,
            .origin_x_m = origin_x_m, .origin_y_m = origin_y_m}, 0.0f) != SM_OK) {
        snprintf(err, err_len, "impossible world geometry (%ld x %ld cells of %g m from (%g, %g) m; "
                 "the library takes cells of %g to %g m, corners within %d cells of 0, 0)",
                 (long)width, (long)height, (double)resolution_m, (double)origin_x_m,
                 (double)origin_y_m, (double)SM_RESOLUTION_MIN_M, (double)SM_RESOLUTION_MAX_M,
                 SM_WORLD_MAX_CELLS);
        sim_world_free(w);
        return -1;
    }
    return 0;
}

void sim_world_free(sim_world *w)
{
    free(w->occupied);
    free(w->cells);
    w->occupied = NULL;
    w->cells = NULL;
}

static int occ_at(const sim_world *w, int32_t c, int32_t r)
{
    return c >= 0 && r >= 0 && c < w->width && r < w->height && w->occupied[r * w->width + c];
}

void sim_world_normal(const sim_world *w, int32_t cell, double *gx, double *gy)
{
    int32_t c = cell % w->width, r = cell / w->width;
    *gx = (occ_at(w, c + 1, r - 1) + 2 * occ_at(w, c + 1, r) + occ_at(w, c + 1, r + 1)) -
          (occ_at(w, c - 1, r - 1) + 2 * occ_at(w, c - 1, r) + occ_at(w, c - 1, r + 1));
    *gy = (occ_at(w, c - 1, r + 1) + 2 * occ_at(w, c, r + 1) + occ_at(w, c + 1, r + 1)) -
          (occ_at(w, c - 1, r - 1) + 2 * occ_at(w, c, r - 1) + occ_at(w, c + 1, r - 1));
}

void sim_world_cell_centre(const sim_world *w, int32_t cell, double *x_m, double *y_m)
{
    *x_m = (double)w->origin_x_m + (cell % w->width + 0.5) * (double)w->resolution_m;
    *y_m = (double)w->origin_y_m + (cell / w->width + 0.5) * (double)w->resolution_m;
}

double sim_world_march(const sim_world *w, double x_m, double y_m, double dx, double dy,
                      double max_m)
{
    double step = 0.25 * (double)w->resolution_m, s, n = hypot(dx, dy);
    int left = 0;
    if (!(n > 0.0))
        return INFINITY;
    dx /= n;
    dy /= n;
    for (s = step; s <= max_m; s += step) {
        double c = floor((x_m + s * dx - (double)w->origin_x_m) / (double)w->resolution_m);
        double r = floor((y_m + s * dy - (double)w->origin_y_m) / (double)w->resolution_m);
        int occ = c >= 0 && r >= 0 && c < w->width && r < w->height &&
                  w->occupied[(int32_t)r * w->width + (int32_t)c];
        if (c < 0 || r < 0 || c >= w->width || r >= w->height)
            return INFINITY;        /* left the world: nothing to echo */
        if (!occ)
            left = 1;
        else if (left)
            return s;
        else if (s > 2.0 * (double)w->resolution_m)
            return INFINITY;        /* still inside the wall: the mirror points into it */
    }
    return INFINITY;
}

int sim_world_wall_normal(const sim_world *w, int32_t cell, double *nx, double *ny)
{
    const int R = 2;                /* a 5 x 5 window: a one-cell wall is a line in it */
    int32_t c0 = cell % w->width, r0 = cell / w->width;
    double n = 0, sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0, a, b, h, l1, l2, th;
    int dc, dr;
    for (dr = -R; dr <= R; dr++)
        for (dc = -R; dc <= R; dc++)
            if (occ_at(w, c0 + dc, r0 + dr)) {
                n += 1;
                sx += dc;
                sy += dr;
                sxx += dc * dc;
                syy += dr * dr;
                sxy += dc * dr;
            }
    if (n < 3)
        return 0;
    a = sxx / n - (sx / n) * (sx / n);
    b = syy / n - (sy / n) * (sy / n);
    h = sxy / n - (sx / n) * (sy / n);
    l1 = 0.5 * (a + b) + sqrt(0.25 * (a - b) * (a - b) + h * h);
    l2 = 0.5 * (a + b) - sqrt(0.25 * (a - b) * (a - b) + h * h);
    if (!(l1 > 0.0) || l2 > 0.25 * l1)
        return 0;                   /* a corner or a blob: no one direction */
    th = 0.5 * atan2(2.0 * h, a - b);
    *nx = -sin(th);
    *ny = cos(th);
    return 1;
}
