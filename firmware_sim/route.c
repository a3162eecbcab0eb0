/* Routes: CSV waypoints "x,y" in metres, one per line; '#' comments and
 * one non-numeric header line before the first waypoint are skipped. */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fwsim.h"

/* Whether a pose at (x, y) can be sent: the frame codec's own rule, so
 * every pose of the route (between its waypoints) can. */
static int fits_a_frame(double x_m, double y_m)
{
    sm_frame frame;
    sm_pose pose;
    float no_echo = INFINITY;
    pose.x_m = (float)x_m;
    pose.y_m = (float)y_m;
    pose.theta_rad = 0.0f;
    return sm_frame_pack(&frame, &pose, &no_echo, 1) == SM_OK;
}

int fw_route_load(fw_route *r, const char *path, char *err, size_t err_len)
{
    FILE *fp = fopen(path, "r");
    char line[256];
    int cap = 64, lineno = 0, flags, header = 0;
    memset(r, 0, sizeof *r);
    if (fp == NULL) {
        snprintf(err, err_len, "route %s: cannot open", path);
        return -1;
    }
    r->x = malloc(sizeof(double) * (size_t)cap);
    r->y = malloc(sizeof(double) * (size_t)cap);
    while (r->x && r->y && sim_read_line(fp, line, sizeof line, &flags) >= 0) {
        double x, y;
        lineno++;
        if (line[0] == '#' || strspn(line, " \t\r") == strlen(line))
            continue;   /* a comment of any length: the reader skipped its rest */
        if (flags & SIM_LINE_LONG) {
            snprintf(err, err_len, "route %s:%d: a line longer than %d characters", path, lineno,
                     (int)sizeof line - 1);
            goto fail;
        }
        if (sscanf(line, " %lf , %lf", &x, &y) != 2 || !isfinite(x) || !isfinite(y)) {
            if (r->n == 0 && !header++)
                continue; /* one header line, such as "x,y" */
            snprintf(err, err_len, "route %s:%d: expected x,y in metres, comma-separated", path,
                     lineno);
            goto fail;
        }
        if (!fits_a_frame(x, y)) {
            snprintf(err, err_len, "route %s:%d: waypoint (%.10g, %.10g) lies beyond what a frame's "
                     "pose holds (+-2147 km)", path, lineno, x, y);
            goto fail;
        }
        if (r->n == cap) {
            double *nx = realloc(r->x, sizeof(double) * (size_t)cap * 2), *ny;
            if (nx != NULL)
                r->x = nx;
            ny = nx != NULL ? realloc(r->y, sizeof(double) * (size_t)cap * 2) : NULL;
            if (ny == NULL) {
                snprintf(err, err_len, "route %s: out of memory", path);
                goto fail;
            }
            r->y = ny;
            cap *= 2;
        }
        r->x[r->n] = x;
        r->y[r->n] = y;
        if (r->n > 0)
            r->length_m += hypot(x - r->x[r->n - 1], y - r->y[r->n - 1]);
        r->n++;
    }
    if (!r->x || !r->y) {
        snprintf(err, err_len, "route %s: out of memory", path);
        goto fail;
    }
    if (ferror(fp)) {   /* a folder, say */
        snprintf(err, err_len, "route %s: cannot read: %s", path, strerror(errno));
        goto fail;
    }
    if (r->n < 2) {
        snprintf(err, err_len, "route %s: needs at least two waypoints", path);
        goto fail;
    }
    fclose(fp);
    return 0;
fail:
    fclose(fp);
    fw_route_free(r);
    return -1;
}

int fw_route_check_world(const fw_route *r, const char *route_path, const sim_world *w,
                         const char *world_path, char *err, size_t err_len)
{
    const sm_grid *g = &w->grid;
    int k;
    for (k = 0; k < r->n; k++) {
        int32_t col, row;
        if (sm_grid_world_to_cell(g, (float)r->x[k], (float)r->y[k], &col, &row) != SM_OK) {
            snprintf(err, err_len, "route %s: waypoint %d (%.10g, %.10g) lies outside the world %s "
                     "(x in [%g, %g) m, y in [%g, %g) m)", route_path, k + 1, r->x[k], r->y[k], world_path,
                     (double)g->origin_x_m, (double)g->origin_x_m + g->width * (double)g->resolution_m,
                     (double)g->origin_y_m, (double)g->origin_y_m + g->height * (double)g->resolution_m);
            return -1;
        }
    }
    return 0;
}

sm_pose fw_route_pose(const fw_route *r, double s_m)
{
    sm_pose p;
    int k;
    for (k = 1; k < r->n; k++) {
        double dx = r->x[k] - r->x[k - 1], dy = r->y[k] - r->y[k - 1];
        double seg = hypot(dx, dy);
        if (seg <= 0.0)
            continue;
        if (s_m <= seg || k == r->n - 1) {
            double f = s_m / seg;
            if (f > 1.0)
                f = 1.0;
            p.x_m = (float)(r->x[k - 1] + f * dx);
            p.y_m = (float)(r->y[k - 1] + f * dy);
            p.theta_rad = (float)atan2(dy, dx);
            return p;
        }
        s_m -= seg;
    }
    p.x_m = (float)r->x[0];
    p.y_m = (float)r->y[0];
    p.theta_rad = 0.0f;
    return p;
}

void fw_route_free(fw_route *r)
{
    free(r->x);
    free(r->y);
    r->x = r->y = NULL;
    r->n = 0;
}
