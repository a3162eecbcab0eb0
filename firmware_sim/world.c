/* Worlds: a ROS map_server pair (YAML + PGM, negate 0: dark = occupied). */
#include <ctype.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fwsim.h"

typedef struct {
    char image[512];
    double resolution, origin_x, origin_y, occupied_thresh;
    int negate;
} yaml_meta;

static char *trim(char *s)
{
    char *e;
    while (isspace((unsigned char)*s))
        s++;
    e = s + strlen(s);
    while (e > s && isspace((unsigned char)e[-1]))
        *--e = 0;
    if ((*s == '"' || *s == '\'') && e > s + 1 && e[-1] == *s) {
        e[-1] = 0;
        s++;
    }
    return s;
}

static int read_yaml(const char *path, yaml_meta *m, char *err, size_t err_len)
{
    FILE *fp = fopen(path, "r");
    char line[1024];
    int have_image = 0, have_res = 0, have_origin = 0;
    m->occupied_thresh = 0.65;
    m->negate = 0;
    if (fp == NULL) {
        snprintf(err, err_len, "world %s: cannot open", path);
        return -1;
    }
    while (fgets(line, sizeof line, fp)) {
        char *colon, *key, *val, *hash = strchr(line, '#');
        if (hash)
            *hash = 0;
        if ((colon = strchr(line, ':')) == NULL)
            continue;
        *colon = 0;
        key = trim(line);
        val = trim(colon + 1);
        if (!strcmp(key, "image")) {
            snprintf(m->image, sizeof m->image, "%s", val);
            have_image = 1;
        } else if (!strcmp(key, "resolution")) {
            have_res = sscanf(val, "%lf", &m->resolution) == 1 && m->resolution > 0;
        } else if (!strcmp(key, "origin")) {
            have_origin = sscanf(val, " [ %lf , %lf", &m->origin_x, &m->origin_y) == 2;
        } else if (!strcmp(key, "negate")) {
            m->negate = atoi(val);
        } else if (!strcmp(key, "occupied_thresh")) {
            sscanf(val, "%lf", &m->occupied_thresh);
        }
    }
    fclose(fp);
    if (!have_image || !have_res || !have_origin) {
        snprintf(err, err_len, "world %s: needs image, resolution and origin", path);
        return -1;
    }
    return 0;
}

/* Next header token of a PGM, skipping whitespace and comments. */
static int pgm_token(FILE *fp, long *v)
{
    int c;
    for (;;) {
        c = fgetc(fp);
        if (c == '#')
            while (c != '\n' && c != EOF)
                c = fgetc(fp);
        if (c == EOF)
            return 0;
        if (!isspace(c))
            break;
    }
    ungetc(c, fp);
    return fscanf(fp, "%ld", v) == 1;
}

static uint8_t *read_pgm(const char *path, long *cols, long *rows, long *maxval,
                         char *err, size_t err_len)
{
    FILE *fp = fopen(path, "rb");
    char magic[3] = {0};
    uint8_t *px = NULL;
    long i;
    if (fp == NULL) {
        snprintf(err, err_len, "world image %s: cannot open", path);
        return NULL;
    }
    if (fread(magic, 1, 2, fp) != 2 || magic[0] != 'P' || (magic[1] != '5' && magic[1] != '2') ||
        !pgm_token(fp, cols) || !pgm_token(fp, rows) || !pgm_token(fp, maxval) ||
        *cols < 1 || *rows < 1 || *maxval < 1 || *maxval > 255 || *cols * *rows > (1L << 28)) {
        snprintf(err, err_len, "world image %s: not an 8-bit PGM (P5 or P2)", path);
        fclose(fp);
        return NULL;
    }
    px = malloc((size_t)(*cols * *rows));
    if (px == NULL) {
        snprintf(err, err_len, "world image %s: out of memory", path);
        fclose(fp);
        return NULL;
    }
    if (magic[1] == '5') {
        fgetc(fp); /* the single whitespace after maxval */
        if (fread(px, 1, (size_t)(*cols * *rows), fp) != (size_t)(*cols * *rows))
            goto truncated;
    } else {
        for (i = 0; i < *cols * *rows; i++) {
            long v;
            if (!pgm_token(fp, &v))
                goto truncated;
            px[i] = (uint8_t)v;
        }
    }
    fclose(fp);
    return px;
truncated:
    snprintf(err, err_len, "world image %s: truncated", path);
    free(px);
    fclose(fp);
    return NULL;
}

int fw_world_load(fw_world *w, const char *path, char *err, size_t err_len)
{
    char yaml_path[1024], image_path[1200];
    const char *dot = strrchr(path, '.');
    yaml_meta m;
    long cols, rows, maxval, r, c;
    uint8_t *px;
    memset(w, 0, sizeof *w);
    if (dot && (!strcmp(dot, ".yaml") || !strcmp(dot, ".yml")))
        snprintf(yaml_path, sizeof yaml_path, "%s", path);
    else
        snprintf(yaml_path, sizeof yaml_path, "%.*s.yaml", (int)(dot ? dot - path : (long)strlen(path)), path);
    if (read_yaml(yaml_path, &m, err, err_len) != 0)
        return -1;
    if (m.image[0] == '/') {
        snprintf(image_path, sizeof image_path, "%s", m.image);
    } else {
        const char *slash = strrchr(yaml_path, '/');
        snprintf(image_path, sizeof image_path, "%.*s%s",
                 slash ? (int)(slash - yaml_path + 1) : 0, yaml_path, m.image);
    }
    if ((px = read_pgm(image_path, &cols, &rows, &maxval, err, err_len)) == NULL)
        return -1;
    w->width = (int32_t)cols;
    w->height = (int32_t)rows;
    w->resolution_m = (float)m.resolution;
    w->origin_x_m = (float)m.origin_x;
    w->origin_y_m = (float)m.origin_y;
    w->occupied = malloc((size_t)(cols * rows));
    w->cells = malloc(sizeof(float) * (size_t)(cols * rows));
    if (!w->occupied || !w->cells) {
        snprintf(err, err_len, "world %s: out of memory", path);
        free(px);
        fw_world_free(w);
        return -1;
    }
    for (r = 0; r < rows; r++)
        for (c = 0; c < cols; c++) {
            double grey = (double)px[(rows - 1 - r) * cols + c] / (double)maxval;
            double occ = m.negate ? grey : 1.0 - grey;
            w->occupied[r * cols + c] = occ > m.occupied_thresh;
        }
    free(px);
    if (sm_grid_init(&w->grid, &(sm_grid_config){.cells = w->cells,
            .n_cells = (size_t)(cols * rows), .width = w->width, .height = w->height,
            .resolution_m = w->resolution_m, .origin_x_m = w->origin_x_m,
            .origin_y_m = w->origin_y_m}, 0.0f) != SM_OK) {
        snprintf(err, err_len, "world %s: impossible geometry", path);
        fw_world_free(w);
        return -1;
    }
    return 0;
}

void fw_world_free(fw_world *w)
{
    free(w->occupied);
    free(w->cells);
    w->occupied = NULL;
    w->cells = NULL;
}

static int occ_at(const fw_world *w, int32_t c, int32_t r)
{
    return c >= 0 && r >= 0 && c < w->width && r < w->height && w->occupied[r * w->width + c];
}

void fw_world_normal(const fw_world *w, int32_t cell, double *gx, double *gy)
{
    int32_t c = cell % w->width, r = cell / w->width;
    *gx = (occ_at(w, c + 1, r - 1) + 2 * occ_at(w, c + 1, r) + occ_at(w, c + 1, r + 1)) -
          (occ_at(w, c - 1, r - 1) + 2 * occ_at(w, c - 1, r) + occ_at(w, c - 1, r + 1));
    *gy = (occ_at(w, c - 1, r + 1) + 2 * occ_at(w, c, r + 1) + occ_at(w, c + 1, r + 1)) -
          (occ_at(w, c - 1, r - 1) + 2 * occ_at(w, c, r - 1) + occ_at(w, c + 1, r - 1));
}

void fw_world_cell_centre(const fw_world *w, int32_t cell, double *x_m, double *y_m)
{
    *x_m = (double)w->origin_x_m + (cell % w->width + 0.5) * (double)w->resolution_m;
    *y_m = (double)w->origin_y_m + (cell / w->width + 0.5) * (double)w->resolution_m;
}

double fw_world_march(const fw_world *w, double x_m, double y_m, double dx, double dy,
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

int fw_world_wall_normal(const fw_world *w, int32_t cell, double *nx, double *ny)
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
