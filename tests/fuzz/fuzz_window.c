/* sm_grid_recenter / sm_grid_follow against a naive model of the window:
 * a plain W x H copy shifted cell by cell. After every call the grid's
 * cells equal the model bit for bit, the cells handed to the scroll-out
 * callback are exactly the old cells that left, the origin is finite and
 * moved by the shift, the view lies in the buffer, and a call that fails
 * changes nothing at all (grid and whole buffer bit for bit).
 *
 * Input: W, H, spare rows, the view's offset in the buffer, resolution,
 * origin, prior; then operations: recenter by small or arbitrary shifts,
 * follow a point near the window, write a cell, recenter with a wrong
 * buffer or a non-finite prior. */
#include "fuzz.h"

#define SIDE_MAX 16
#define BUF_MAX (SIDE_MAX * SIDE_MAX * 4)

static float buf[BUF_MAX], before_buf[BUF_MAX], other[BUF_MAX];
static float model[SIDE_MAX * SIDE_MAX], next[SIDE_MAX * SIDE_MAX];

typedef struct out_log {
    const sm_grid *grid;
    sm_grid old;           /* the grid as it was before the call */
    int64_t count;         /* cells handed out */
    uint8_t seen[SIDE_MAX * SIDE_MAX];
} out_log;

static void on_out(void *user, const sm_grid *g, int32_t col, int32_t row, int32_t n,
                   const float *logits)
{
    out_log *log = user;
    int32_t i, w = log->old.width;
    FUZZ_CHECK(g == log->grid, "callback's grid");
    FUZZ_CHECK(memcmp(g, &log->old, sizeof *g) == 0, "grid changed before scroll-out");
    FUZZ_CHECK(row >= 0 && row < g->height && col >= 0 && n >= 1 && col + n <= w,
               "run (%d, %d) x %d", col, row, n);
    FUZZ_CHECK(logits == g->cells + (size_t)row * (size_t)w + (size_t)col, "logits pointer");
    for (i = 0; i < n; i++) {
        int32_t k = row * w + col + i;
        FUZZ_CHECK(!log->seen[k], "cell %d handed out twice", k);
        log->seen[k] = 1;
        FUZZ_CHECK(memcmp(&logits[i], &model[k], sizeof(float)) == 0, "value of cell %d", k);
    }
    log->count += n;
}

/* Applies one call and checks it against the model. */
static void check_call(sm_grid *g, size_t n_buf, int rc, int32_t dc, int32_t dr,
                       float prior, const out_log *log, const sm_grid *old)
{
    const int32_t w = g->width, h = g->height;
    int32_t c, r, kept_c, kept_r;
    double res = old->resolution_m;
    if (rc != SM_OK) {
        FUZZ_CHECK(memcmp(g, old, sizeof *g) == 0, "grid changed on error %d", rc);
        FUZZ_CHECK(memcmp(buf, before_buf, n_buf * sizeof(float)) == 0,
                   "buffer changed on error %d", rc);
        FUZZ_CHECK(log->count == 0, "cells handed out on error");
        return;
    }
    FUZZ_CHECK(g->cells >= buf && g->cells + (size_t)w * (size_t)h <= buf + n_buf,
               "view outside the buffer");
    FUZZ_CHECK(isfinite(g->origin_x_m) && isfinite(g->origin_y_m), "origin not finite");
    /* The origin moved by the shift, to within the lattice snap of 0.01
     * cell and float rounding. */
    {
        double ex = (double)old->origin_x_m + dc * res, ey = (double)old->origin_y_m + dr * res;
        double tol = 0.011 * res + 1e-6 * (fabs(ex) + fabs(ey));
        FUZZ_CHECK(fabs(g->origin_x_m - ex) <= tol && fabs(g->origin_y_m - ey) <= tol,
                   "origin (%g, %g), expected (%g, %g)", (double)g->origin_x_m,
                   (double)g->origin_y_m, ex, ey);
        FUZZ_CHECK(fabs(ex) <= SM_WORLD_MAX_CELLS * res * 1.0001 + tol &&
                   fabs(ex + w * res) <= SM_WORLD_MAX_CELLS * res * 1.0001 + tol &&
                   fabs(ey) <= SM_WORLD_MAX_CELLS * res * 1.0001 + tol &&
                   fabs(ey + h * res) <= SM_WORLD_MAX_CELLS * res * 1.0001 + tol,
                   "shift (%d, %d) accepted beyond the world range", dc, dr);
    }
    for (r = 0; r < h; r++)
        for (c = 0; c < w; c++) {
            int64_t sc = (int64_t)c + dc, sr = (int64_t)r + dr;
            next[r * w + c] = sc >= 0 && sc < w && sr >= 0 && sr < h
                                  ? model[sr * w + sc] : prior;
        }
    memcpy(model, next, sizeof(float) * (size_t)w * (size_t)h);
    FUZZ_CHECK(memcmp(g->cells, model, sizeof(float) * (size_t)w * (size_t)h) == 0,
               "cells differ from the model after (%d, %d)", dc, dr);
    kept_c = dc >= w || dc <= -w ? 0 : w - (dc < 0 ? -dc : dc);
    kept_r = dr >= h || dr <= -h ? 0 : h - (dr < 0 ? -dr : dr);
    FUZZ_CHECK(log->grid == NULL || (dc == 0 && dr == 0 && log->count == 0) ||
               log->count == (int64_t)w * h - (int64_t)kept_c * kept_r,
               "%lld cells handed out, %lld left", (long long)log->count,
               (long long)((int64_t)w * h - (int64_t)kept_c * kept_r));
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz f = {data, size};
    sm_grid g, old;
    int32_t w = 1 + fz_u8(&f) % SIDE_MAX, h = 1 + fz_u8(&f) % SIDE_MAX;
    int32_t spare = fz_u8(&f) % (2 * h + 1);
    size_t n_buf = (size_t)(h + spare) * (size_t)w, off = fz_u16(&f) % ((size_t)spare * w + 1);
    float res = fz_float(&f, 0.01f, 2.0f), ox = fz_float(&f, -100.0f, 100.0f);
    float oy = fz_float(&f, -100.0f, 100.0f), prior = fz_float(&f, -3.0f, 3.0f);
    int ops = 0, i, rc;

    for (i = 0; i < BUF_MAX; i++)
        buf[i] = -1000.0f - (float)i;   /* outside the view: must never be read as map */
    rc = sm_grid_init(&g, &(sm_grid_config){.cells = buf + off, .n_cells = n_buf - off,
            .width = w, .height = h, .resolution_m = res, .origin_x_m = ox,
            .origin_y_m = oy}, prior);
    if (rc != SM_OK) {
        for (i = 0; i < BUF_MAX; i++)
            FUZZ_CHECK(buf[i] == -1000.0f - (float)i, "init failed (%d) but wrote", rc);
        return 0;
    }
    for (i = 0; i < w * h; i++)
        g.cells[i] = model[i] = (float)i + 0.5f;  /* distinct, so moves show */

    while (f.n > 0 && ops++ < 48) {
        uint8_t op = fz_u8(&f) % 8;
        out_log log;
        int32_t dc = 0, dr = 0;
        float p = prior;
        memset(&log, 0, sizeof log);
        log.grid = &g;
        log.old = g;
        old = g;
        memcpy(before_buf, buf, n_buf * sizeof(float));
        if (op <= 2) {                          /* recenter */
            dc = fz_shift(&f, w);
            dr = fz_shift(&f, h);
            if (op == 2)
                p = fz_float(&f, -3.0f, 3.0f);
            rc = sm_grid_recenter(&g, buf, n_buf, dc, dr, p, op == 1 ? NULL : on_out, &log);
            if (op == 1)
                log.grid = NULL;
            if (rc != SM_OK && isfinite(p) && dc > -(1 << 30) && dc < (1 << 30) &&
                dr > -(1 << 30) && dr < (1 << 30)) {
                /* Refused only for a corner beyond the world range. */
                double lim = SM_WORLD_MAX_CELLS * (double)res * 0.9999;
                double ex = (double)old.origin_x_m + dc * (double)res;
                double ey = (double)old.origin_y_m + dr * (double)res;
                FUZZ_CHECK(rc == SM_ERR_ARG && (fabs(ex) > lim || fabs(ey) > lim ||
                           fabs(ex + w * (double)res) > lim || fabs(ey + h * (double)res) > lim),
                           "recenter (%d, %d) refused: %d", dc, dr, rc);
            }
            check_call(&g, n_buf, rc, dc, dr, p, &log, &old);
        } else if (op <= 4) {                   /* follow a point near the window */
            float x = g.origin_x_m + res * fz_float(&f, -2.0f * w, 3.0f * w);
            float y = g.origin_y_m + res * fz_float(&f, -2.0f * h, 3.0f * h);
            int32_t margin = (int32_t)fz_int(&f, -1, 8);
            rc = sm_grid_follow(&g, buf, n_buf, x, y, margin, p, on_out, &log);
            if (rc == SM_OK) {
                double cx, cy;
                dc = (int32_t)lround(((double)g.origin_x_m - old.origin_x_m) / res);
                dr = (int32_t)lround(((double)g.origin_y_m - old.origin_y_m) / res);
                /* The point now lies within the margin of the centre cell
                 * (one cell of slack for a point on a cell boundary). */
                cx = floor(((double)x - g.origin_x_m) / res) - w / 2;
                cy = floor(((double)y - g.origin_y_m) / res) - h / 2;
                FUZZ_CHECK(fabs(cx) <= margin + 1 && fabs(cy) <= margin + 1,
                           "followed (%g, %g) to cell offset (%g, %g), margin %d",
                           (double)x, (double)y, cx, cy, margin);
            } else {
                FUZZ_CHECK(!isfinite(x) || !isfinite(y) || margin < 0 || rc == SM_ERR_ARG,
                           "follow: %d", rc);
            }
            check_call(&g, n_buf, rc, dc, dr, p, &log, &old);
        } else if (op == 5) {                   /* the map changes between shifts */
            int32_t k = (int32_t)(fz_u16(&f) % (uint32_t)(w * h));
            float v = fz_float(&f, -10.0f, 10.0f);
            g.cells[k] = model[k] = v;
        } else if (op == 6) {                   /* a buffer the view is not in */
            rc = sm_grid_recenter(&g, other, n_buf, fz_shift(&f, w), 1, p, on_out, &log);
            FUZZ_CHECK(rc == SM_ERR_BUFFER, "foreign buffer: %d", rc);
            check_call(&g, n_buf, rc, 0, 0, p, &log, &old);
            rc = sm_grid_recenter(&g, buf, (size_t)(g.cells - buf) + (size_t)(w * h) - 1,
                                  1, 0, p, on_out, &log);
            FUZZ_CHECK(rc == SM_ERR_BUFFER, "short buffer: %d", rc);
            check_call(&g, n_buf, rc, 0, 0, p, &log, &old);
        } else {                                /* non-finite prior or point */
            rc = sm_grid_recenter(&g, buf, n_buf, 1, 1, NAN, on_out, &log);
            FUZZ_CHECK(rc == SM_ERR_ARG, "NaN prior: %d", rc);
            check_call(&g, n_buf, rc, 0, 0, p, &log, &old);
            rc = sm_grid_follow(&g, buf, n_buf, INFINITY, 0.0f, 0, p, on_out, &log);
            FUZZ_CHECK(rc == SM_ERR_ARG, "inf point: %d", rc);
            check_call(&g, n_buf, rc, 0, 0, p, &log, &old);
        }
    }
    return 0;
}
