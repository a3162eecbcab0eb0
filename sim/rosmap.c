/* Worlds from a ROS map_server pair: the YAML's image, resolution, origin,
 * negate and occupied_thresh, and an 8-bit PGM (P5 or P2). */
#include <ctype.h>
#include <stdio.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "sim.h"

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
    int have_image = 0, have_res = 0, have_origin = 0, bad_occ = 0, flags;
    m->occupied_thresh = 0.65;
    m->negate = 0;
    if (fp == NULL) {
        snprintf(err, err_len, "world %s: cannot open", path);
        return -1;
    }
    while (sim_read_line(fp, line, sizeof line, &flags) >= 0) {
        char *colon, *key, *val, *hash = strchr(line, '#');
        /* Longer than the buffer: the rest of a comment is skipped (its
         * tail once became a line of its own), anything else refused. */
        if ((flags & SIM_LINE_LONG) && hash == NULL) {
            snprintf(err, err_len, "world %s: a line longer than %d characters", path,
                     (int)sizeof line - 1);
            fclose(fp);
            return -1;
        }
        if (hash)
            *hash = 0;
        if ((colon = strchr(line, ':')) == NULL)
            continue;
        *colon = 0;
        key = trim(line);
        val = trim(colon + 1);
        if (!strcmp(key, "image")) {
            if (strlen(val) >= sizeof m->image) {
                snprintf(err, err_len, "world %s: image name longer than %d characters", path,
                         (int)sizeof m->image - 1);
                fclose(fp);
                return -1;
            }
            snprintf(m->image, sizeof m->image, "%s", val);
            have_image = 1;
        } else if (!strcmp(key, "resolution")) {
            have_res = sscanf(val, "%lf", &m->resolution) == 1 && m->resolution > 0;
        } else if (!strcmp(key, "origin")) {
            have_origin = sscanf(val, " [ %lf , %lf", &m->origin_x, &m->origin_y) == 2;
        } else if (!strcmp(key, "negate")) {
            bad_occ |= strcmp(val, "0") != 0 && strcmp(val, "1") != 0;
            m->negate = !strcmp(val, "1");
        } else if (!strcmp(key, "occupied_thresh")) {
            char *end;
            m->occupied_thresh = strtod(val, &end);
            bad_occ |= end == val || *end || !(m->occupied_thresh >= 0.0 && m->occupied_thresh <= 1.0);
        }
    }
    fclose(fp);
    if (!have_image || !have_res || !have_origin) {
        snprintf(err, err_len, "world %s: needs image, resolution and origin", path);
        return -1;
    }
    if (bad_occ) {
        snprintf(err, err_len, "world %s: negate must be 0 or 1 and occupied_thresh in [0, 1]", path);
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
        *cols < 1 || *rows < 1 || *maxval < 1 || *maxval > 255 ||
        /* each side first: their product may overflow a long (and did) */
        *cols > (1L << 28) || *rows > (1L << 28) / *cols) {
        snprintf(err, err_len, "world image %s: not an 8-bit PGM (P5 or P2)", path);
        fclose(fp);
        return NULL;
    }
    /* A header may claim 2^28 pixels in a file of 20 bytes: a P5 raster
     * takes a byte a pixel, a P2 one at least two (digit and blank), so
     * the file must hold them before any memory is sized from it. */
    {
        long here = ftell(fp), end;
        if (here >= 0 && fseek(fp, 0, SEEK_END) == 0 && (end = ftell(fp)) >= 0 &&
            fseek(fp, here, SEEK_SET) == 0 &&
            (end - here) / (magic[1] == '5' ? 1 : 2) < *cols * *rows) {
            fclose(fp);
            snprintf(err, err_len, "world image %s: truncated", path);
            return NULL;
        }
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
        for (i = 0; i < *cols * *rows; i++)
            if (px[i] > *maxval)
                goto above;
    } else {
        for (i = 0; i < *cols * *rows; i++) {
            long v;
            if (!pgm_token(fp, &v))
                goto truncated;
            if (v < 0 || v > *maxval)
                goto above;
            px[i] = (uint8_t)v;
        }
    }
    fclose(fp);
    return px;
truncated:
    snprintf(err, err_len, "world image %s: truncated", path);
    goto fail;
above:
    /* Netpbm's rule; map_server's grey v / maxval would leave [0, 1]. */
    snprintf(err, err_len, "world image %s: pixel %ld outside 0..maxval %ld", path, i, *maxval);
fail:
    free(px);
    fclose(fp);
    return NULL;
}

int sim_map_occupied(long pixel, long maxval, int negate, double occupied_thresh)
{
    double grey = (double)pixel / (double)maxval;
    double p = negate ? grey : 1.0 - grey;
    return p > occupied_thresh;
}

/* The YAML of a world path and its read metadata, the image's path
 * resolved against the YAML's folder. */
static int world_meta(const char *path, char *yaml, size_t yaml_len, char *image, size_t image_len,
                      yaml_meta *m, char *err, size_t err_len)
{
    const char *dot = strrchr(path, '.'), *slash;
    if (dot && (!strcmp(dot, ".yaml") || !strcmp(dot, ".yml")))
        snprintf(yaml, yaml_len, "%s", path);
    else
        snprintf(yaml, yaml_len, "%.*s.yaml", (int)(dot ? dot - path : (long)strlen(path)), path);
    if (read_yaml(yaml, m, err, err_len) != 0)
        return -1;
    slash = strrchr(yaml, '/');
    if (m->image[0] == '/' || slash == NULL)
        snprintf(image, image_len, "%s", m->image);
    else
        snprintf(image, image_len, "%.*s%s", (int)(slash - yaml + 1), yaml, m->image);
    return 0;
}

int sim_world_files(const char *path, char *yaml, size_t yaml_len, char *image, size_t image_len,
                    char *err, size_t err_len)
{
    yaml_meta m;
    image[0] = 0;
    return world_meta(path, yaml, yaml_len, image, image_len, &m, err, err_len);
}

int sim_world_load(sim_world *w, const char *path, char *err, size_t err_len)
{
    char yaml_path[1024], image_path[1200], msg[256];
    yaml_meta m;
    long cols, rows, maxval, r, c;
    uint8_t *px;
    memset(w, 0, sizeof *w);
    if (world_meta(path, yaml_path, sizeof yaml_path, image_path, sizeof image_path, &m, err, err_len) != 0)
        return -1;
    if ((px = read_pgm(image_path, &cols, &rows, &maxval, err, err_len)) == NULL)
        return -1;
    if (sim_world_alloc(w, (int32_t)cols, (int32_t)rows, (float)m.resolution, (float)m.origin_x,
                        (float)m.origin_y, msg, sizeof msg) != 0) {
        snprintf(err, err_len, "world %s: %s", path, msg);
        free(px);
        return -1;
    }
    for (r = 0; r < rows; r++)
        for (c = 0; c < cols; c++)
            w->occupied[r * cols + c] = (uint8_t)sim_map_occupied(
                px[(rows - 1 - r) * cols + c], maxval, m.negate, m.occupied_thresh);
    free(px);
    return 0;
}

