/* sm_rig_check and sm_cone_cells_bound on fuzzed rigs and resolutions,
 * held to the ranges the header documents (checked here independently),
 * and the cones of accepted sensors rasterised on a grid wide enough to
 * hold them: never more cells than the bound, every cell inside the cone
 * and every cell clearly inside it present (a brute-force scan in double),
 * in beam order. */
#include "fuzz.h"

#define SIDE_MAX 160
#define TWO_PI 6.283185307179586

static float cells[SIDE_MAX * SIDE_MAX];
static sm_workspace ws;
static sm_cone last; /* the last cone in ws (sm_workspace_cone) */

static int res_in_range(float r)
{
    return r >= SM_RESOLUTION_MIN_M && r <= SM_RESOLUTION_MAX_M;
}

/* The cone of s on a grid centred on the sensor, against a brute-force
 * scan of every cell centre. */
static void check_cone(fz *f, const sm_sensor *s, float res, int32_t bound)
{
    sm_grid g;
    sm_pose p;
    double half = 0.5 * (double)s->cone_rad, md, ox, oy;
    int32_t side = (int32_t)ceil(2.0 * (double)s->z_max_m / res) + 3, n, i, inside = 0;
    int32_t c, r;
    if (side > SIDE_MAX)
        return;
    ox = fz_float(f, -1000.0f, 1000.0f);
    oy = fz_float(f, -1000.0f, 1000.0f);
    if (!(fabs(ox) <= 1000.0 && fabs(oy) <= 1000.0))
        ox = oy = 0.0;
    if (sm_grid_init(&g, &(sm_grid_config){.cells = cells,
            .n_cells = sizeof cells / sizeof cells[0], .width = side, .height = side,
            .resolution_m = res, .origin_x_m = (float)ox, .origin_y_m = (float)oy},
            0.0f) != SM_OK)
        return;
    /* The sensor within a cell of the centre (the update harness covers
     * poses anywhere). */
    p.x_m = fz_float(f, -0.5f, 0.5f);
    p.y_m = fz_float(f, -0.5f, 0.5f);
    p.theta_rad = fz_float(f, -3.2f, 3.2f);
    if (!(fabsf(p.x_m) <= 0.5f && fabsf(p.y_m) <= 0.5f && fabsf(p.theta_rad) <= 1e4f))
        return;
    p.x_m = g.origin_x_m + res * (0.5f * (float)side + p.x_m);
    p.y_m = g.origin_y_m + res * (0.5f * (float)side + p.y_m);
    n = sm_cone_rasterize(&g, s, &p, &ws);
    sm_workspace_cone(&ws, &last);
    FUZZ_CHECK(n >= 0, "accepted cone rasterises to %d", n);
    FUZZ_CHECK(n <= bound && n <= SM_MAX_CONE_CELLS, "cone of %d cells, bound %d", n, bound);
    FUZZ_CHECK(last.n_cells == n, "n_cells");
    /* float32 places cells to about 1e-7 of the coordinates' size. */
    md = 1e-5 * (fabs(ox) + fabs(oy) + (double)s->z_max_m + res);
    for (i = 0; i < n; i++) {
        int32_t k = last.cell[i];
        double cx, cy, d, a;
        FUZZ_CHECK(k >= 0 && k < side * side, "cell index %d", k);
        cx = (double)g.origin_x_m + ((double)(k % side) + 0.5) * res - p.x_m;
        cy = (double)g.origin_y_m + ((double)(k / side) + 0.5) * res - p.y_m;
        d = sqrt(cx * cx + cy * cy);
        a = fabs(remainder(atan2(cy, cx) - (double)p.theta_rad, TWO_PI));
        FUZZ_CHECK(d <= (double)s->z_max_m + md, "cell %d at %g beyond z_max %g", i, d,
                   (double)s->z_max_m);
        FUZZ_CHECK(d <= md || a <= half + 1e-5 + md / d, "cell %d off the cone: %g > %g (d %g, md %g, res %g, z_max %g)",
                   i, a, half, d, md, (double)res, (double)s->z_max_m);
        FUZZ_CHECK(fabs(last.dist_m[i] - d) <= md, "dist_m %g, true %g", last.dist_m[i], d);
        FUZZ_CHECK(i == 0 || last.dist_m[i] >= last.dist_m[i - 1], "not in beam order at %d", i);
        FUZZ_CHECK(isfinite(last.p_hit[i]) && last.p_hit[i] >= 0.0f && last.p_hit[i] <= 1.0f,
                   "p_hit %g", last.p_hit[i]);
    }
    /* Every cell clearly inside must be there. */
    for (r = 0; r < side; r++)
        for (c = 0; c < side; c++) {
            double cx = (double)g.origin_x_m + (c + 0.5) * res - p.x_m;
            double cy = (double)g.origin_y_m + (r + 0.5) * res - p.y_m;
            double d = sqrt(cx * cx + cy * cy);
            double a = fabs(remainder(atan2(cy, cx) - (double)p.theta_rad, TWO_PI));
            if (d > md && d < (double)s->z_max_m - md && a < half - 1e-5 - md / d)
                inside++;
        }
    FUZZ_CHECK(inside <= n, "%d cells clearly inside, %d rasterised", inside, n);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz f = {data, size};
    sm_rig rig;
    int32_t k, bad = -7, n;
    float res;
    uint32_t which;
    int rc, all_in = 1, cones = 0;

    sm_rig_paper12(&rig);
    res = fz_float(&f, 0.02f, 0.5f);
    n = (int32_t)fz_int(&f, -1, 34);
    rig.n_sensors = n;
    which = fz_u32(&f);
    for (k = 0; k < SM_MAX_SENSORS; k++)
        if (which & (1u << k))
            fz_sensor(&f, &rig.sensor[k]);

    /* The rasteriser alone takes any sensor, grid and pose (it checks what
     * keeps its arithmetic finite and the p_hit lobe): an error code or a
     * cone whose p_hit are probabilities. */
    {
        static float small[64 * 64];
        sm_grid g;
        sm_pose p;
        int32_t gw = 1 + fz_u8(&f) % 64, gh = 1 + fz_u8(&f) % 64;
        float gres = fz_float(&f, 0.02f, 0.5f);
        float gx = fz_float(&f, -10.0f, 10.0f), gy = fz_float(&f, -10.0f, 10.0f);
        p.x_m = fz_float(&f, -10.0f, 10.0f);
        p.y_m = fz_float(&f, -10.0f, 10.0f);
        p.theta_rad = fz_float(&f, -7.0f, 7.0f);
        if (sm_grid_init(&g, &(sm_grid_config){.cells = small,
                .n_cells = sizeof small / sizeof small[0], .width = gw, .height = gh,
                .resolution_m = gres, .origin_x_m = gx, .origin_y_m = gy}, 0.0f) == SM_OK) {
            rc = sm_cone_rasterize(&g, &rig.sensor[0], &p, &ws);
            sm_workspace_cone(&ws, &last);
            FUZZ_CHECK(rc == SM_ERR_POSE || rc == SM_ERR_ARG || rc == SM_ERR_CONE_TOO_BIG ||
                       rc == SM_ERR_P_HIT ||
                       (rc >= 0 && rc <= SM_MAX_CONE_CELLS && rc <= gw * gh),
                       "rasterize: %d", rc);
            FUZZ_CHECK(last.n_cells == (rc > 0 ? rc : 0), "n_cells %d after %d", last.n_cells, rc);
            for (k = 0; k < rc; k++)
                FUZZ_CHECK(last.cell[k] >= 0 && last.cell[k] < gw * gh && isfinite(last.dist_m[k]) &&
                           last.p_hit[k] >= 0.0f && last.p_hit[k] <= 1.0f,
                           "cell %d: %d at %g m, p_hit %g", k, last.cell[k],
                           (double)last.dist_m[k], (double)last.p_hit[k]);
        }
    }

    for (k = 0; k < SM_MAX_SENSORS; k++) {
        const sm_sensor *s = &rig.sensor[k];
        int32_t b = sm_cone_cells_bound(s->cone_rad, s->z_max_m, res);
        int ranges = s->cone_rad > 0.0f && s->cone_rad <= 3.14159265f && s->z_max_m > 0.0f &&
                     s->z_max_m <= SM_RANGE_MAX_M && res_in_range(res);
        FUZZ_CHECK(b == SM_ERR_ARG || b >= 0, "bound %d", b);
        FUZZ_CHECK((b >= 0) == ranges, "bound %d for cone %g, z_max %g, res %g", b,
                   (double)s->cone_rad, (double)s->z_max_m, (double)res);
        /* The bound is at least the area over a cell (the sector alone). */
        FUZZ_CHECK(b < 0 || b == INT32_MAX ||
                   b >= 0.5 * s->cone_rad * s->z_max_m * s->z_max_m / ((double)res * res) * 0.999,
                   "bound %d below the sector's area", b);
        if (k < n && (!fz_sensor_in_ranges(s) || b > SM_MAX_CONE_CELLS))
            all_in = 0;
    }

    rc = sm_rig_check(&rig, res, &bad);
    FUZZ_CHECK(rc == SM_OK || rc == SM_ERR_ARG || rc == SM_ERR_SENSOR_COUNT ||
               rc == SM_ERR_CONE_ANGLE || rc == SM_ERR_Z_RANGE || rc == SM_ERR_P_HIT ||
               rc == SM_ERR_CONE_TOO_BIG, "rc %d", rc);
    if (!res_in_range(res)) {
        FUZZ_CHECK(rc == SM_ERR_ARG && bad == -1, "resolution %g: rc %d", (double)res, rc);
        return 0;
    }
    if (n < 1 || n > SM_MAX_SENSORS) {
        FUZZ_CHECK(rc == SM_ERR_SENSOR_COUNT && bad == -1, "count %d: rc %d", n, rc);
        return 0;
    }
    /* Accepted exactly when every sensor is inside the documented ranges
     * (with a new sm_sensor field this may need its range here too). */
    FUZZ_CHECK((rc == SM_OK) == all_in, "rc %d, ranges say %d", rc, all_in);
    if (rc != SM_OK) {
        FUZZ_CHECK(bad >= 0 && bad < n, "bad_sensor %d", bad);
        return 0;
    }
    FUZZ_CHECK(bad == -1, "bad_sensor %d on success", bad);
    for (k = 0; k < n && cones < 3; k++) {
        const sm_sensor *s = &rig.sensor[k];
        if (which & (1u << k)) {
            check_cone(&f, s, res, sm_cone_cells_bound(s->cone_rad, s->z_max_m, res));
            cones++;
        }
    }
    return 0;
}
