/* Regression tests for what the fuzzers of tests/fuzz/ found (issue 12),
 * one function per finding; docs/hardening.md lists them. Each failed on
 * the code before its fix. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>

#include "sonarmap.h"
#include "check.h"

static float cells[64 * 64];
static sm_workspace ws;
static sm_cone last; /* the last cone in ws (sm_workspace_cone) */

/* fuzz_rig: a 1e-6 rad cone took cells 3.5e-4 rad off its axis, because
 * cosf(half) rounds to 1 and along >= d cos(half) no longer separates
 * them. A sensor on a cell centre looks along its row, 2e-4 rad off it:
 * every other centre of the row is 2e-4 rad off the axis, 400 half-angles. */
static void test_narrow_cone(void)
{
    sm_grid g;
    sm_rig rig;
    sm_sensor s;
    sm_pose p = {3.25f, 3.25f, 2.0e-4f};
    int32_t n, i;
    sm_rig_paper12(&rig);
    s = rig.sensor[0];
    s.cone_rad = 1.0e-6f;
    CHECK(sm_rig_check(&(sm_rig){1, {s}}, 0.1f, NULL) == SM_OK, "a 1e-6 rad cone is valid");
    sm_grid_init(&g, &(sm_grid_config){.cells = cells, .n_cells = 64 * 64, .width = 64,
            .height = 64, .resolution_m = 0.1f}, 0.0f);
    n = sm_cone_rasterize(&g, &s, &p, &ws);
    sm_workspace_cone(&ws, &last);
    CHECK(n >= 0 && n <= 1, "only the apex cell can be in it: %d cells", (int)n);
    for (i = 0; i < n; i++)
        CHECK(last.dist_m[i] < 1e-6f, "cell %d at %g m", (int)i, (double)last.dist_m[i]);
    /* Straight along the row, the row's centres up to z_max are inside:
     * the apex and 30 cells (0.1 .. 3.0 m). */
    p.theta_rad = 0.0f;
    n = sm_cone_rasterize(&g, &s, &p, &ws);
    sm_workspace_cone(&ws, &last);
    CHECK(n == 31, "on the axis: %d cells, want 31", (int)n);
    /* A cone of 0.1 rad, at the edge of the sine test, still takes its
     * row and nothing 0.06 rad off it. */
    s.cone_rad = 0.1f;
    p.theta_rad = 0.06f;
    n = sm_cone_rasterize(&g, &s, &p, &ws);
    sm_workspace_cone(&ws, &last);
    for (i = 0; i < n; i++) {
        int32_t row = last.cell[i] / 64;
        CHECK(last.dist_m[i] < 1e-6f || row != 32, "0.06 rad off a 0.05 rad half-angle, "
              "cell %d of row 32 taken", (int)i);
    }
}

/* fuzz_rig (2026-12-14 CI): a denormal cone (1e-42 rad) took the cell
 * just behind its apex: along tan(half) underflowed to -0, and |cross| = 0
 * passed |cross| <= -0. A cell centre 1 mm behind the sensor, on its axis. */
static void test_denormal_cone_behind(void)
{
    sm_grid g;
    sm_rig rig;
    sm_sensor s;
    sm_pose p = {0.126f, 0.125f, 0.0f};
    int32_t n, i;
    sm_rig_paper12(&rig);
    s = rig.sensor[0];
    s.cone_rad = 1.0e-42f;
    CHECK(sm_rig_check(&(sm_rig){1, {s}}, 0.25f, NULL) == SM_OK, "a 1e-42 rad cone is valid");
    sm_grid_init(&g, &(sm_grid_config){.cells = cells, .n_cells = 64 * 64, .width = 64,
            .height = 64, .resolution_m = 0.25f}, 0.0f);
    n = sm_cone_rasterize(&g, &s, &p, &ws);
    sm_workspace_cone(&ws, &last);
    CHECK(n >= 1, "the row ahead is in it: %d cells", (int)n);
    for (i = 0; i < n; i++)
        CHECK(last.cell[i] % 64 != 0, "cell %d is column 0, behind the apex", (int)i);
}

int main(void)
{
    test_narrow_cone();
    test_denormal_cone_behind();
    printf("%d passed, %d failed\n", n_pass, n_fail);
    return n_fail != 0;
}
