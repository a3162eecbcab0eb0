/* Regression tests for the accepted input ranges: each fuzz finding (the
 * geometry that once wrote out of bounds or turned a NaN into an index)
 * is refused with an error code, and the edges of every range are held on
 * both sides. Run it under -fsanitize=address,undefined as well: a
 * regression then aborts here instead of passing quietly. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "sonarmap.h"
#include "check.h"

static float cells[64 * 64 * 2];
static sm_workspace ws;
static sm_cone last; /* the last cone in ws (sm_workspace_cone) */

static int finite_map(const float *c, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++)
        if (!isfinite(c[i]))
            return 0;
    return 1;
}

/* Finding 1: resolution 1e20 m, a pi cone and z_max 3e38 passed init; one
 * no-echo reading then wrote bin_count[INT32_MIN + 1]. */
static void test_mapper_oob_geometry(void)
{
    sm_mapper m;
    sm_rig rig;
    sm_params p;
    sm_pose pose = {5e19f, 5e19f, 0.0f};
    float z[1] = {INFINITY};
    sm_rig_paper12(&rig);
    rig.n_sensors = 1;
    rig.sensor[0].cone_rad = 3.14159265f;
    rig.sensor[0].z_max_m = 3e38f;
    sm_params_default(&p, SM_METHOD_ISM);
    CHECK(sm_rig_check(&rig, 1e20f, NULL) == SM_ERR_ARG, "rig at 1e20 m");
    CHECK(sm_rig_check(&rig, 0.1f, NULL) == SM_ERR_Z_RANGE, "z_max 3e38 at 0.1 m");
    CHECK(sm_mapper_init(&m, &(sm_grid_config){.cells = cells, .n_cells = 64, .width = 8,
            .height = 8, .resolution_m = 1e20f}, &rig, &p, &ws) == SM_ERR_GRID,
          "mapper at 1e20 m");
    /* The largest accepted geometry of the same shape maps and stays finite. */
    rig.sensor[0].z_max_m = SM_RANGE_MAX_M;
    CHECK(sm_mapper_init(&m, &(sm_grid_config){.cells = cells, .n_cells = 64, .width = 8,
            .height = 8, .resolution_m = SM_RESOLUTION_MAX_M}, &rig, &p, &ws)
              == SM_OK, "mapper at the largest resolution and range");
    pose.x_m = pose.y_m = 50.0f;
    CHECK(sm_mapper_update(&m, &pose, z, 1) == SM_OK, "no echo at the edge of the ranges");
    CHECK(finite_map(cells, 64), "map finite");
}

/* Finding 2: sm_cone_cells_bound returned INT32_MIN for a NaN bound. */
static void test_cone_bound_nan(void)
{
    sm_rig rig;
    CHECK(sm_cone_cells_bound(1.5707964f, 3.0f, 1e20f) == SM_ERR_ARG, "res^2 overflows");
    CHECK(sm_cone_cells_bound(1e-38f, 1e-38f, 1e-29f) == SM_ERR_ARG, "res^2 underflows");
    CHECK(sm_cone_cells_bound(4.0f, 3.0f, 0.1f) == SM_ERR_ARG, "cone beyond pi");
    CHECK(sm_cone_cells_bound(1.0f, SM_RANGE_MAX_M * 1.01f, 0.1f) == SM_ERR_ARG, "z_max beyond range");
    /* Edges accepted, and the bound non-negative. */
    CHECK(sm_cone_cells_bound(3.14159265f, SM_RANGE_MAX_M, SM_RESOLUTION_MIN_M) == INT32_MAX,
          "largest cone at the finest grid saturates");
    CHECK(sm_cone_cells_bound(1e-38f, 1e-38f, SM_RESOLUTION_MIN_M) >= 1, "tiny cone: >= 1 cell");
    CHECK(sm_cone_cells_bound(3.14159265f, SM_RANGE_MAX_M, SM_RESOLUTION_MAX_M) >= 1,
          "coarsest grid");
    sm_rig_paper12(&rig);
    CHECK(sm_rig_check(&rig, 1e20f, NULL) == SM_ERR_ARG, "rig_check at 1e20 m");
    CHECK(sm_rig_check(&rig, 1e-29f, NULL) == SM_ERR_ARG, "rig_check at 1e-29 m");
    CHECK(sm_rig_check(&rig, SM_RESOLUTION_MIN_M * 0.99f, NULL) == SM_ERR_ARG, "below min res");
    CHECK(sm_rig_check(&rig, SM_RESOLUTION_MAX_M * 1.01f, NULL) == SM_ERR_ARG, "above max res");
}

/* Finding 3: sm_cone_rasterize with a finite huge z_max: inf - inf reached
 * the float -> int conversions. */
static void test_cone_huge_z(void)
{
    sm_grid g;
    sm_rig rig;
    sm_sensor s;
    sm_pose p = {0.0f, 0.0f, 0.0f};
    sm_rig_paper12(&rig);
    s = rig.sensor[0];
    s.z_max_m = 2.1e37f;
    CHECK(sm_grid_init(&g, &(sm_grid_config){.cells = cells, .n_cells = 64 * 64,
            .width = 39, .height = 1, .resolution_m = 0.1f, .origin_x_m = 4.25e37f,
            .origin_y_m = 1.06e37f}, 0.0f) == SM_ERR_GRID,
          "grid at 4e37 m");
    CHECK(sm_grid_init(&g, &(sm_grid_config){.cells = cells, .n_cells = 64 * 64,
            .width = 4, .height = 4, .resolution_m = 1.0f, .origin_x_m = 1e20f,
            .origin_y_m = -2.0f}, 0.0f) == SM_ERR_GRID,
          "grid at 1e20 m");
    /* On a valid grid the sensor itself is refused. */
    CHECK(sm_grid_init(&g, &(sm_grid_config){.cells = cells, .n_cells = 64 * 64,
            .width = 64, .height = 64, .resolution_m = 0.1f, .origin_x_m = -3.2f,
            .origin_y_m = -3.2f}, 0.0f) == SM_OK, "grid");
    CHECK(sm_cone_rasterize(&g, &s, &p, &ws) == SM_ERR_ARG && sm_workspace_cone(&ws, &last) == 0, "z_max 2.1e37");
    s.z_max_m = 3e38f;
    s.cone_rad = 3.14159265f;
    CHECK(sm_cone_rasterize(&g, &s, &p, &ws) == SM_ERR_ARG, "z_max 3e38");
    s.z_max_m = 3.0f;
    s.cone_rad = 3.2f;
    CHECK(sm_cone_rasterize(&g, &s, &p, &ws) == SM_ERR_ARG, "cone beyond pi");
    s.cone_rad = 1.5f;
    p.x_m = (float)SM_WORLD_MAX_CELLS * 0.1f * 1.01f;
    CHECK(sm_cone_rasterize(&g, &s, &p, &ws) == SM_ERR_POSE, "sensor beyond the world");
    p.x_m = 0.0f;
    CHECK(sm_cone_rasterize(&g, &s, &p, &ws) > 0, "ordinary cone still fine");
}

/* Finding 4: sm_grid_recenter let the origin overflow to inf, then NaN. */
static void test_recenter_origin_overflow(void)
{
    sm_grid g;
    const size_t nb = sizeof cells / sizeof cells[0];
    float limit = (float)SM_WORLD_MAX_CELLS * 1.0f;
    int32_t c, r;
    CHECK(sm_grid_init(&g, &(sm_grid_config){.cells = cells, .n_cells = nb, .width = 64,
            .height = 64, .resolution_m = 1e30f}, 0.0f) == SM_ERR_GRID, "1e30 m");
    CHECK(sm_grid_init(&g, &(sm_grid_config){.cells = cells, .n_cells = nb, .width = 64,
            .height = 64, .resolution_m = 1.0f}, 0.0f) == SM_OK, "grid");
    CHECK(sm_grid_recenter(&g, cells, nb, 1 << 29, 0, 0.0f, NULL, NULL) == SM_ERR_ARG &&
          g.origin_x_m == 0.0f, "2^29 cells: refused, origin kept");
    CHECK(sm_grid_recenter(&g, cells, nb, 0, -(1 << 29), 0.0f, NULL, NULL) == SM_ERR_ARG &&
          g.origin_y_m == 0.0f, "-2^29 rows: refused");
    /* To the last cell of the world range and no further. */
    c = SM_WORLD_MAX_CELLS - 64;
    CHECK(sm_grid_recenter(&g, cells, nb, c, 0, 0.0f, NULL, NULL) == SM_OK &&
          g.origin_x_m + 64.0f == limit, "far corner on the limit");
    CHECK(sm_grid_recenter(&g, cells, nb, 1, 0, 0.0f, NULL, NULL) == SM_ERR_ARG, "one beyond");
    CHECK(sm_grid_follow(&g, cells, nb, 1e30f, 0.0f, 0, 0.0f, NULL, NULL) == SM_ERR_ARG,
          "follow a point at 1e30 m");
    CHECK(sm_grid_follow(&g, cells, nb, 0.0f, 0.0f, 0, 0.0f, NULL, NULL) == SM_OK &&
          isfinite(g.origin_x_m) && g.origin_x_m == -32.0f, "follow home");
    CHECK(sm_grid_world_to_cell(&g, 1e30f, 0.0f, &c, &r) == SM_ERR_ARG, "world_to_cell 1e30");
}

/* The same through a mapper: recenters refused, the update still works. */
static void test_recenter_mapper(void)
{
    sm_mapper m;
    sm_rig rig;
    sm_params p;
    sm_pose pose = {0.0f, 0.0f, 0.0f};
    float z[12] = {1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1};
    const size_t nb = sizeof cells / sizeof cells[0];
    sm_rig_paper12(&rig);
    sm_params_default(&p, SM_METHOD_ISM);
    CHECK(sm_mapper_init(&m, &(sm_grid_config){.cells = cells, .n_cells = nb, .width = 64,
            .height = 64, .resolution_m = 1e30f}, &rig, &p, &ws) == SM_ERR_GRID,
          "mapper at 1e30 m");
    CHECK(sm_mapper_init(&m, &(sm_grid_config){.cells = cells, .n_cells = nb, .width = 64,
            .height = 64, .resolution_m = 0.1f, .origin_x_m = -3.2f, .origin_y_m = -3.2f},
            &rig, &p, &ws) == SM_OK, "mapper");
    CHECK(sm_grid_recenter(&m.grid, cells, nb, 1 << 29, 0, 0.0f, NULL, NULL) == SM_ERR_ARG, "shift");
    CHECK(sm_mapper_update(&m, &pose, z, 12) == SM_OK && finite_map(m.grid.cells, 64 * 64), "update");
    /* Poses beyond the world range are refused, the map untouched. */
    memcpy(cells + 64 * 64, m.grid.cells, sizeof(float) * 64 * 64);
    pose.x_m = (float)SM_WORLD_MAX_CELLS * 0.1f * 1.01f;
    CHECK(sm_mapper_update(&m, &pose, z, 12) == SM_ERR_POSE, "robot beyond the world");
    CHECK(memcmp(cells + 64 * 64, m.grid.cells, sizeof(float) * 64 * 64) == 0, "map untouched");
}

/* Mounts beyond SM_MOUNT_MAX_M are refused. */
static void test_mount_range(void)
{
    sm_rig rig;
    int32_t bad = 99;
    sm_rig_paper12(&rig);
    rig.sensor[3].x_m = SM_MOUNT_MAX_M * 1.01f;
    CHECK(sm_rig_check(&rig, 0.1f, &bad) == SM_ERR_ARG && bad == 3, "mount beyond range");
    rig.sensor[3].x_m = SM_MOUNT_MAX_M;
    CHECK(sm_rig_check(&rig, 0.1f, &bad) == SM_OK, "mount on the limit");
}

/* Contract review: the public calls a host makes with its own sensors
 * and workspaces check them. Before: p_max NaN rasterised with SM_OK and
 * p_hit NaN, p_max 5 gave p_hit 1.19, a mount of inf gave SM_OK and a NaN
 * pose, and a workspace of garbage reported its n_cells as a count. */
static void test_host_calls_check_their_inputs(void)
{
    static sm_workspace junk;
    sm_grid g;
    sm_rig rig;
    sm_sensor s;
    sm_pose robot = {0.0f, 0.0f, 0.0f}, out = {1.0f, 2.0f, 3.0f};
    sm_cone kept = {NULL, NULL, NULL, NULL, 77};
    float bad[] = {NAN, 5.0f, 0.0f, -0.1f};
    int k;
    sm_rig_paper12(&rig);
    CHECK(sm_grid_init(&g, &(sm_grid_config){.cells = cells, .n_cells = 64 * 64,
            .width = 64, .height = 64, .resolution_m = 0.1f, .origin_x_m = -3.2f,
            .origin_y_m = -3.2f}, 0.0f) == SM_OK, "grid");
    for (k = 0; k < 4; k++) {
        s = rig.sensor[0];
        s.p_max = bad[k];
        CHECK(sm_cone_rasterize(&g, &s, &robot, &ws) == SM_ERR_P_HIT &&
              sm_workspace_cone(&ws, &last) == 0, "p_max %g refused", (double)bad[k]);
    }
    s = rig.sensor[0];
    s.sigma_phi_rad = NAN;
    CHECK(sm_cone_rasterize(&g, &s, &robot, &ws) == SM_ERR_P_HIT, "sigma_phi NaN refused");
    s = rig.sensor[0];
    s.falloff_per_m = INFINITY;
    CHECK(sm_cone_rasterize(&g, &s, &robot, &ws) == SM_ERR_P_HIT, "falloff inf refused");
    CHECK(sm_cone_rasterize(&g, &rig.sensor[0], &robot, &ws) > 0, "the rig's own sensor rasterises");
    s = rig.sensor[0];
    s.x_m = INFINITY;
    CHECK(sm_sensor_world_pose(&s, &robot, &out) == SM_ERR_ARG && out.x_m == 1.0f, "mount inf");
    s = rig.sensor[0];
    s.yaw_rad = NAN;
    CHECK(sm_sensor_world_pose(&s, &robot, &out) == SM_ERR_ARG && out.theta_rad == 3.0f, "yaw NaN");
    memset(&junk, 0xA5, sizeof junk);
    CHECK(sm_workspace_cone(&junk, &kept) == SM_ERR_NOT_INIT && kept.n_cells == 77,
          "garbage workspace refused, cone kept");
}

int main(void)
{
    test_mapper_oob_geometry();
    test_cone_bound_nan();
    test_cone_huge_z();
    test_recenter_origin_overflow();
    test_recenter_mapper();
    test_mount_range();
    test_host_calls_check_their_inputs();
    printf("test_safety: %d passed, %d failed\n", n_pass, n_fail);
    return n_fail != 0;
}
