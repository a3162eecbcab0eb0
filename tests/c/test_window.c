/* C tests of the scrolling window (sm_grid_recenter, sm_grid_follow):
 * random shifts against a naive copy, the scrolled-out cells handed over
 * exactly once, and a long straight drive in which a recentring 128 x 128
 * window agrees with a large fixed map over their overlap. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "sonarmap.h"
#include "check.h"
#include "sim.h"

/* The simulation's generator (sim/rng.c). */
static sim_rng rng = SIM_RNG_INIT(2463534242u);
static uint32_t next(void) { return (uint32_t)(sim_rng_u64(&rng) >> 32); }
static int32_t between(int32_t lo, int32_t hi) { return lo + (int32_t)(next() % (uint32_t)(hi - lo + 1)); }

/* ---- random shifts against a naive model ------------------------------ */

#define W 7
#define H 5
#define PRIOR -0.25f

/* The window's cells as world-lattice labels: a cell's value is its
 * global index, so a shifted cell proves where it came from. */
static float label(int32_t gcol, int32_t grow) { return (float)(grow * 1000 + gcol); }

typedef struct {
    int32_t col0, row0;           /* lattice index of the window's cell (0, 0) */
    int32_t seen[H * 4][W * 4];   /* times each label was handed out, offset by 2W/2H */
    int32_t bad;                  /* runs that did not match the label */
} out_log;

static void count_out(void *user, const sm_grid *g, int32_t col, int32_t row,
                      int32_t n, const float *logits)
{
    out_log *log = user;
    int32_t k;
    for (k = 0; k < n; k++) {
        int32_t gc = log->col0 + col + k, gr = log->row0 + row;
        if (logits[k] != label(gc, gr) && logits[k] != PRIOR)
            log->bad++;
        if (logits[k] == label(gc, gr) && gc + 2 * W >= 0 && gc + 2 * W < 4 * W &&
            gr + 2 * H >= 0 && gr + 2 * H < 4 * H)
            log->seen[gr + 2 * H][gc + 2 * W]++;
        if (g->cells[(size_t)row * W + col + k] != logits[k])
            log->bad++;
    }
}

static void test_random_shifts(void)
{
    static float buf[W * H * 3];
    size_t slacks[] = {0, W - 1, W * 2 + 3, W * H, W * H * 2};
    size_t si;
    for (si = 0; si < sizeof slacks / sizeof slacks[0]; si++) {
        size_t n_buf = W * H + slacks[si];
        sm_grid g;
        out_log log;
        int32_t step, c, r, errors = 0;
        memset(&log, 0, sizeof log);
        CHECK(sm_grid_init(&g, &(sm_grid_config){.cells = buf, .n_cells = n_buf,
                .width = W, .height = H, .resolution_m = 0.5f}, PRIOR) == SM_OK, "init");
        for (r = 0; r < H; r++)
            for (c = 0; c < W; c++)
                g.cells[r * W + c] = label(c, r);
        for (step = 0; step < 400; step++) {
            /* Mostly small moves, sometimes one beyond the window. */
            int32_t big = step % 37 == 0;
            int32_t dc = big ? between(-3 * W, 3 * W) : between(-2, 2);
            int32_t dr = big ? between(-3 * H, 3 * H) : between(-2, 2);
            int rc;
            /* Stay where labels are tracked. */
            if (log.col0 + dc < -W || log.col0 + dc > W || log.row0 + dr < -H ||
                log.row0 + dr > H)
                dc = -log.col0, dr = -log.row0;
            rc = sm_grid_recenter(&g, buf, n_buf, dc, dr, PRIOR, count_out, &log);
            CHECK(rc == SM_OK, "recenter returned %d", rc);
            log.col0 += dc;
            log.row0 += dr;
            CHECK(g.cells >= buf && g.cells + W * H <= buf + n_buf, "view left the buffer");
            CHECK(g.origin_x_m == 0.5f * (float)log.col0 && g.origin_y_m == 0.5f * (float)log.row0,
                  "origin (%g, %g) for cell (%d, %d)", (double)g.origin_x_m,
                  (double)g.origin_y_m, log.col0, log.row0);
            /* A cell holds its own label or, once scrolled in, the prior;
             * scrolled-in cells are then labelled for the next round. */
            for (r = 0; r < H; r++)
                for (c = 0; c < W; c++) {
                    float v = g.cells[r * W + c], want = label(log.col0 + c, log.row0 + r);
                    if (v != want && v != PRIOR)
                        errors++;
                    g.cells[r * W + c] = want;
                }
        }
        CHECK(errors == 0, "slack %zu: %d cells hold another cell's value", slacks[si], errors);
        CHECK(log.bad == 0, "slack %zu: %d cells handed out wrongly", slacks[si], log.bad);
    }
}

/* Exactly the surviving cells keep their values and exactly the others
 * are handed out, once each. */
static void test_one_shift(void)
{
    static float buf[W * H];
    sm_grid g;
    out_log log;
    int32_t c, r, kept = 0, prior = 0, handed = 0;
    memset(&log, 0, sizeof log);
    sm_grid_init(&g, &(sm_grid_config){.cells = buf, .n_cells = W * H, .width = W,
            .height = H, .resolution_m = 1.0f}, PRIOR);
    for (r = 0; r < H; r++)
        for (c = 0; c < W; c++)
            g.cells[r * W + c] = label(c, r);
    CHECK(sm_grid_recenter(&g, buf, W * H, 2, -1, PRIOR, count_out, &log) == SM_OK, "shift");
    for (r = 0; r < H; r++)
        for (c = 0; c < W; c++) {
            float v = g.cells[r * W + c];
            kept += v == label(c + 2, r - 1);
            prior += v == PRIOR;
        }
    for (r = 0; r < 4 * H; r++)
        for (c = 0; c < 4 * W; c++) {
            CHECK(log.seen[r][c] <= 1, "cell handed out %d times", log.seen[r][c]);
            handed += log.seen[r][c];
        }
    CHECK(kept == (W - 2) * (H - 1) && prior == W * H - kept,
          "kept %d, prior %d", kept, prior);
    CHECK(handed == W * H - (W - 2) * (H - 1), "handed out %d", handed);
}

static void test_contract(void)
{
    static float buf[W * H + W], other[W * H];
    sm_grid g, before;
    sm_grid_init(&g, &(sm_grid_config){.cells = buf, .n_cells = W * H, .width = W,
            .height = H, .resolution_m = 0.1f, .origin_x_m = 1.0f, .origin_y_m = 2.0f},
            0.0f);
    before = g;
    CHECK(sm_grid_recenter(NULL, buf, W * H, 1, 0, 0.0f, NULL, NULL) == SM_ERR_NULL, "null grid");
    CHECK(sm_grid_recenter(&g, NULL, W * H, 1, 0, 0.0f, NULL, NULL) == SM_ERR_NULL, "null buffer");
    CHECK(sm_grid_recenter(&g, other, W * H, 1, 0, 0.0f, NULL, NULL) == SM_ERR_BUFFER, "wrong buffer");
    CHECK(sm_grid_recenter(&g, buf, W * H - 1, 1, 0, 0.0f, NULL, NULL) == SM_ERR_BUFFER, "buffer short");
    CHECK(sm_grid_recenter(&g, buf + 1, W * H, 1, 0, 0.0f, NULL, NULL) == SM_ERR_BUFFER, "view before buffer");
    CHECK(sm_grid_recenter(&g, buf, W * H, 1, 0, NAN, NULL, NULL) == SM_ERR_ARG, "nan prior");
    CHECK(sm_grid_recenter(&g, buf, W * H, 1 << 30, 0, 0.0f, NULL, NULL) == SM_ERR_ARG, "huge shift");
    CHECK(sm_grid_follow(&g, buf, W * H, NAN, 0.0f, 0, 0.0f, NULL, NULL) == SM_ERR_ARG, "nan point");
    CHECK(sm_grid_follow(&g, buf, W * H, 0.0f, 0.0f, -1, 0.0f, NULL, NULL) == SM_ERR_ARG, "margin");
    CHECK(memcmp(&g, &before, sizeof g) == 0, "grid changed by a failed call");
    g.magic = 0;
    CHECK(sm_grid_recenter(&g, buf, W * H, 1, 0, 0.0f, NULL, NULL) == SM_ERR_NOT_INIT, "not init");
}

/* ---- a long straight drive: window against a fixed map ---------------- */

#define WIN 128
#define SPARE_ROWS 64
#define BIG_W_M 52.0f
#define BIG_H_M 28.0f
#define BIG_ORIGIN_M -3.2f

static float big_cells[600 * 300], global_cells[600 * 300];
static float win_buf[WIN * (WIN + SPARE_ROWS)];
static sm_workspace ws_big, ws_win;

/* Scrolled-out cells into the global map, at the big map's cell that
 * contains their centre. */
static void keep_global(void *user, const sm_grid *g, int32_t col, int32_t row,
                        int32_t n, const float *logits)
{
    const sm_grid *global = user;
    int32_t k, gc, gr;
    float x, y;
    for (k = 0; k < n; k++) {
        sm_grid_cell_to_world(g, col + k, row, &x, &y);
        if (sm_grid_world_to_cell(global, x, y, &gc, &gr) == SM_OK)
            global->cells[gr * global->width + gc] = logits[k];
    }
}

/* Largest |window - big map| over the window, and of the global map
 * (scrolled-out cells plus the final window) against the big map. */
static void drive(float res_m, float tol, const char *name)
{
    sm_mapper big, win;
    sm_grid global;
    sm_rig rig;
    sm_params params;
    const int32_t bw = (int32_t)(BIG_W_M / res_m), bh = (int32_t)(BIG_H_M / res_m);
    const float heading = atan2f(1.0f, 3.0f);
    const int32_t start_col = (int32_t)((5.0f - BIG_ORIGIN_M) / res_m) - WIN / 2;
    const int32_t start_row = start_col;
    int32_t frame, n_frames = (int32_t)(36.0f / 0.1f), shifts = 0, c, r, k;
    float worst_win = 0.0f, worst_global = 0.0f;
    float *last_view = NULL;
    int32_t compactions = 0;
    sm_rig_paper12(&rig);
    sm_params_default(&params, SM_METHOD_FM);
    CHECK(sm_mapper_init(&big, &(sm_grid_config){.cells = big_cells,
            .n_cells = sizeof big_cells / sizeof big_cells[0], .width = bw, .height = bh,
            .resolution_m = res_m, .origin_x_m = BIG_ORIGIN_M, .origin_y_m = BIG_ORIGIN_M},
            &rig, &params, &ws_big) == SM_OK,
          "%s: big map", name);
    CHECK(sm_mapper_init(&win, &(sm_grid_config){.cells = win_buf,
            .n_cells = sizeof win_buf / sizeof win_buf[0], .width = WIN, .height = WIN,
            .resolution_m = res_m, .origin_x_m = BIG_ORIGIN_M + (float)start_col * res_m,
            .origin_y_m = BIG_ORIGIN_M + (float)start_row * res_m}, &rig,
            &params, &ws_win) == SM_OK, "%s: window", name);
    sm_grid_init(&global, &(sm_grid_config){.cells = global_cells,
            .n_cells = sizeof global_cells / sizeof global_cells[0], .width = bw,
            .height = bh, .resolution_m = res_m, .origin_x_m = BIG_ORIGIN_M,
            .origin_y_m = BIG_ORIGIN_M}, params.prior_logit);
    last_view = win.grid.cells;
    sim_rng_seed(&rng, 12345u);
    for (frame = 0; frame < n_frames; frame++) {
        float s = 0.1f * (float)frame;
        sm_pose pose = {5.0f + s * cosf(heading), 5.0f + s * sinf(heading), heading};
        float ranges[12];
        float ox = win.grid.origin_x_m, oy = win.grid.origin_y_m;
        for (k = 0; k < 12; k++)
            ranges[k] = next() % 10 < 3 ? INFINITY : 0.3f + 2.6f * (float)(next() % 1000) / 1000.0f;
        CHECK(sm_grid_follow(&win.grid, win_buf, sizeof win_buf / sizeof win_buf[0],
                             pose.x_m, pose.y_m, 4, params.prior_logit, keep_global,
                             &global) == SM_OK, "%s: follow", name);
        {
            /* A shift moves the view by d_row * WIN + d_col; anything
             * else was a copy back into the buffer. */
            int32_t dc = (int32_t)floorf((win.grid.origin_x_m - ox) / res_m + 0.5f);
            int32_t dr = (int32_t)floorf((win.grid.origin_y_m - oy) / res_m + 0.5f);
            shifts += dc != 0 || dr != 0;
            compactions += win.grid.cells != last_view + dr * WIN + dc;
            last_view = win.grid.cells;
        }
        CHECK(sm_mapper_update(&big, &pose, ranges, 12) == SM_OK, "%s: big update", name);
        CHECK(sm_mapper_update(&win, &pose, ranges, 12) == SM_OK, "%s: window update", name);
    }
    CHECK(win.stats.empty_cones == 0 && big.stats.readings == win.stats.readings,
          "%s: readings differ", name);
    {
        int32_t oc = (int32_t)floorf((win.grid.origin_x_m - BIG_ORIGIN_M) / res_m + 0.5f);
        int32_t orow = (int32_t)floorf((win.grid.origin_y_m - BIG_ORIGIN_M) / res_m + 0.5f);
        CHECK(fabsf(win.grid.origin_x_m - (BIG_ORIGIN_M + (float)oc * res_m)) < 1e-4f &&
              oc > 0 && orow > 0 && oc + WIN < bw && orow + WIN < bh,
              "%s: window origin off the big map's lattice", name);
        for (r = 0; r < WIN; r++)
            for (c = 0; c < WIN; c++) {
                float v = win.grid.cells[r * WIN + c];
                float d = fabsf(v - big.grid.cells[(orow + r) * bw + oc + c]);
                worst_win = fmaxf(worst_win, d);
                global.cells[(orow + r) * bw + oc + c] = v;
            }
    }
    for (k = 0; k < bw * bh; k++)
        worst_global = fmaxf(worst_global, fabsf(global.cells[k] - big.grid.cells[k]));
    printf("%s: %d frames, %d shifts, %d view copies; |window - map| <= %g, "
           "|global - map| <= %g\n", name, n_frames, shifts, compactions,
           (double)worst_win, (double)worst_global);
    CHECK(shifts > 50 && compactions >= 1, "%s: the drive did not exercise the window", name);
    CHECK(worst_win <= tol, "%s: window differs from the fixed map by %g", name, (double)worst_win);
    CHECK(worst_global <= tol, "%s: global map differs by %g", name, (double)worst_global);
}

int main(void)
{
    test_contract();
    test_one_shift();
    test_random_shifts();
    /* 0.125 m: every cell centre is exact in float, so the window must be
     * bit for bit the fixed map. At 0.1 m the two grids compute their cell
     * centres from different origins, an ulp apart; a cell on a cone's
     * edge can then fall in one cone and not the other, and 360 frames of
     * gradient steps carry that to a few hundredths of a logit (measured
     * 0.004-0.054 over nine seeds of the readings, of a range of +-9; a
     * misplaced shift moves whole walls, several logits). 0.1 logit: p
     * moves by less than 0.025. */
    drive(0.125f, 0.0f, "0.125 m, bit-exact");
    drive(0.1f, 0.1f, "0.1 m");
    printf("%d passed, %d failed\n", n_pass, n_fail);
    return n_fail != 0;
}
