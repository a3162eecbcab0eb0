/* sim_world_load (sim/rosmap.c) on a fuzzed ROS map_server pair: the
 * input is the YAML's text, a NUL byte, then the PGM's bytes, written as
 * w.yaml and w.pgm into a folder of their own ('/' in the YAML becomes
 * '_', so the image it names is always in that folder). A refusal is -1
 * with a message and nothing left allocated; an accepted world has sides
 * of at least one cell and at most 2^28 cells, a resolution and corners
 * inside sm_grid_init's ranges, cells of 0 or 1. Against a strict PGM
 * reader written here from the Netpbm format: the same sides, no pixel
 * above maxval accepted, a raster short of its header refused, and the
 * cells follow the pixels (flipped: row 0 at the lowest y) by one
 * threshold, the same value always the same cell. */
#include "fuzz.h"
#include "sim.h"

static char dir[64], yaml_path[96], pgm_path[96];

/* Occurrences of the string s in the n bytes at p. */
static int count(const uint8_t *p, size_t n, const char *s)
{
    size_t k = strlen(s), i;
    int found = 0;
    for (i = 0; i + k <= n; i++)
        found += memcmp(p + i, s, k) == 0;
    return found;
}

static void remove_folder(void)
{
    remove(yaml_path);
    remove(pgm_path);
    remove(dir);
}

static void write_file(const char *path, const uint8_t *p, size_t n)
{
    FILE *fp = fopen(path, "wb");
    if (fp == NULL || fwrite(p, 1, n, fp) != n || fclose(fp) != 0)
        abort();
}

/* The strict reader: MODEL_UNSURE where the format leaves room (signs,
 * comments after maxval, huge numbers) and the loader may go either way. */
enum { MODEL_UNSURE, MODEL_BAD, MODEL_OK };
typedef struct {
    long cols, rows, maxval;
    long above_maxval;          /* pixels > maxval */
    const uint8_t *raster;      /* P5 */
    long *values;               /* P2 */
} pgm_model;

static int is_ws(int c)
{
    return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f';
}

/* A decimal token at *pos (after blanks and comments), up to 9 digits and
 * ended by a blank or the end; 1, 0 at the end of the input, -1 unsure. */
static int token(const uint8_t *p, size_t n, size_t *pos, long *v)
{
    size_t i = *pos, start;
    for (;;) {
        while (i < n && is_ws(p[i]))
            i++;
        if (i < n && p[i] == '#') {
            while (i < n && p[i] != '\n')
                i++;
            continue;
        }
        break;
    }
    if (i == n)
        return 0;
    start = i;
    *v = 0;
    while (i < n && p[i] >= '0' && p[i] <= '9' && i - start < 9)
        *v = *v * 10 + (p[i++] - '0');
    if (i == start || (i < n && !is_ws(p[i])))
        return -1;
    *pos = i;
    return 1;
}

static int model_pgm(const uint8_t *p, size_t n, pgm_model *m)
{
    size_t pos = 2, i, cells;
    int t;
    if (n < 3 || p[0] != 'P' || (p[1] != '5' && p[1] != '2') || !is_ws(p[2]))
        return MODEL_UNSURE;
    if ((t = token(p, n, &pos, &m->cols)) != 1 || (t = token(p, n, &pos, &m->rows)) != 1 ||
        (t = token(p, n, &pos, &m->maxval)) != 1)
        return t == 0 ? MODEL_BAD : MODEL_UNSURE;
    if (m->cols < 1 || m->rows < 1 || m->maxval < 1 || m->maxval > 255)
        return MODEL_BAD;
    if (m->cols > 4096 || m->rows > 4096)
        return MODEL_UNSURE;
    cells = (size_t)(m->cols * m->rows);
    m->above_maxval = 0;
    if (p[1] == '5') {
        /* One blank after maxval, then the raster. */
        if (pos + 1 + cells > n)
            return MODEL_BAD;
        m->raster = p + pos + 1;
        for (i = 0; i < cells; i++)
            m->above_maxval += m->raster[i] > m->maxval;
        return MODEL_OK;
    }
    m->values = malloc(cells * sizeof *m->values);
    for (i = 0; i < cells; i++) {
        if ((t = token(p, n, &pos, &m->values[i])) != 1) {
            free(m->values);
            m->values = NULL;
            return t == 0 ? MODEL_BAD : MODEL_UNSURE;
        }
        m->above_maxval += m->values[i] > m->maxval;
    }
    return MODEL_OK;
}

static long pixel(const pgm_model *m, size_t i)
{
    return m->values ? m->values[i] : (long)m->raster[i];
}

static void check_world(const sim_world *w, int verdict, const pgm_model *m)
{
    long r, c, v, occ_of[256];
    double lo_x = (double)w->origin_x_m / w->resolution_m;
    double lo_y = (double)w->origin_y_m / w->resolution_m;
    FUZZ_CHECK(w->width >= 1 && w->height >= 1 &&
               (int64_t)w->width * w->height <= ((int64_t)1 << 28), "%d x %d cells",
               (int)w->width, (int)w->height);
    FUZZ_CHECK(w->resolution_m >= SM_RESOLUTION_MIN_M && w->resolution_m <= SM_RESOLUTION_MAX_M,
               "resolution %g", (double)w->resolution_m);
    FUZZ_CHECK(isfinite(lo_x) && isfinite(lo_y) && fabs(lo_x) <= SM_WORLD_MAX_CELLS &&
               fabs(lo_y) <= SM_WORLD_MAX_CELLS &&
               fabs(lo_x + w->width) <= SM_WORLD_MAX_CELLS + 1.0 &&
               fabs(lo_y + w->height) <= SM_WORLD_MAX_CELLS + 1.0,
               "corners (%g, %g) cells of %d x %d", lo_x, lo_y, (int)w->width, (int)w->height);
    FUZZ_CHECK(w->grid.width == w->width && w->grid.height == w->height &&
               w->grid.cells == w->cells && w->grid.resolution_m == w->resolution_m,
               "the grid is not the world's");
    for (r = 0; r < (long)w->width * w->height; r++)
        FUZZ_CHECK(w->occupied[r] <= 1, "cell %ld is %d", r, w->occupied[r]);
    if (verdict == MODEL_BAD)
        FUZZ_CHECK(0, "accepted a PGM the format refuses (short raster or header)");
    if (verdict != MODEL_OK)
        return;
    FUZZ_CHECK(w->width == m->cols && w->height == m->rows, "%d x %d cells from a %ld x %ld PGM",
               (int)w->width, (int)w->height, m->cols, m->rows);
    FUZZ_CHECK(m->above_maxval == 0, "accepted %ld pixels above maxval %ld", m->above_maxval,
               m->maxval);
    /* One threshold on v / maxval, either way round (negate): the cells of
     * a value agree, and occupancy is monotone in the value. */
    for (v = 0; v < 256; v++)
        occ_of[v] = -1;
    for (r = 0; r < m->rows; r++)
        for (c = 0; c < m->cols; c++) {
            long px = pixel(m, (size_t)((m->rows - 1 - r) * m->cols + c));
            int occ = w->occupied[r * m->cols + c];
            FUZZ_CHECK(occ_of[px] < 0 || occ_of[px] == occ, "pixel %ld is %d and %ld", px, occ,
                       occ_of[px]);
            occ_of[px] = occ;
        }
    {
        int rises = 0, falls = 0;
        long last = -1;
        for (v = 0; v < 256; v++)
            if (occ_of[v] >= 0) {
                if (last >= 0 && occ_of[v] > last)
                    rises++;
                if (last >= 0 && occ_of[v] < last)
                    falls++;
                last = occ_of[v];
            }
        FUZZ_CHECK(rises + falls <= 1, "occupancy not one threshold: %d rises, %d falls", rises,
                   falls);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static uint8_t yaml[1 << 16];
    const uint8_t *nul = memchr(data, 0, size);
    size_t ny = nul ? (size_t)(nul - data) : size, i;
    const uint8_t *pgm = nul ? nul + 1 : data + size;
    size_t np = (size_t)(data + size - pgm);
    sim_world w;
    pgm_model m = {0};
    char err[256];
    int rc, verdict;

    if (dir[0] == 0) {
        snprintf(dir, sizeof dir, "%s", "/tmp/fuzz_rosmap.XXXXXX");
        if (mkdtemp(dir) == NULL)
            abort();
        snprintf(yaml_path, sizeof yaml_path, "%s/w.yaml", dir);
        snprintf(pgm_path, sizeof pgm_path, "%s/w.pgm", dir);
        atexit(remove_folder);
    }
    if (ny > sizeof yaml)
        ny = sizeof yaml;
    for (i = 0; i < ny; i++)
        yaml[i] = data[i] == '/' ? '_' : data[i];
    write_file(yaml_path, yaml, ny);
    write_file(pgm_path, pgm, np);

    memset(err, 0, sizeof err);
    rc = sim_world_load(&w, yaml_path, err, sizeof err);
    FUZZ_CHECK(rc == 0 || rc == -1, "rc %d", rc);
    if (rc != 0) {
        FUZZ_CHECK(err[0] != 0 && strnlen(err, sizeof err) < sizeof err, "no message");
        FUZZ_CHECK(w.occupied == NULL && w.cells == NULL, "a refused world kept its memory");
        return 0;
    }
    /* The model reads w.pgm: when the YAML's one "image" is a line of its
     * own naming it (else the loader read some other file, or none). */
    verdict = count(yaml, ny, "image") == 1 &&
              (count(yaml, ny, "\nimage: w.pgm\n") == 1 ||
               (ny >= 13 && memcmp(yaml, "image: w.pgm\n", 13) == 0))
              ? model_pgm(pgm, np, &m) : MODEL_UNSURE;
    check_world(&w, verdict, &m);
    free(m.values);
    sim_world_free(&w);
    return 0;
}
