/* C tests of libsonarmap: the gradient against Algorithm 1 and finite
 * differences, the rasteriser against a brute-force scan, and the
 * bad-input contract (map bit for bit unchanged). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "sonarmap.h"
#include "check.h"
#include "alg1.h"


/* xorshift64*: the tests' own generator, independent of the library. */
static uint64_t rng_state = 0x9E3779B97F4A7C15ull;
static double uniform(void)
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return (double)((rng_state * 2685821657736338717ull) >> 11) / 9007199254740992.0;
}

static float f_logit[SM_MAX_CONE_CELLS], f_p[SM_MAX_CONE_CELLS],
    f_d[SM_MAX_CONE_CELLS], f_grad[SM_MAX_CONE_CELLS];
static double d_logit[SM_MAX_CONE_CELLS], d_p[SM_MAX_CONE_CELLS],
    d_d[SM_MAX_CONE_CELLS], d_grad[SM_MAX_CONE_CELLS], d_tmp[SM_MAX_CONE_CELLS];

/* A random sorted cone; returns n. */
static int random_cone(int max_n, double z_max)
{
    int n = 1 + (int)(uniform() * max_n), i;
    double d = 0.0;
    for (i = 0; i < n; i++) {
        d += uniform() * 2.0 * z_max / n;
        f_logit[i] = (float)(uniform() * 12.0 - 6.0);
        f_p[i] = (float)uniform();
        f_d[i] = (float)d;
        d_logit[i] = f_logit[i];
        d_p[i] = f_p[i];
        d_d[i] = f_d[i];
    }
    return n;
}

static double max_abs(const double *v, int n)
{
    double m = 0.0;
    int i;
    for (i = 0; i < n; i++)
        m = fmax(m, fabs(v[i]));
    return m;
}

static void test_gradient_vs_alg1(void)
{
    int trial, worst_trial = -1;
    double worst = 0.0;
    for (trial = 0; trial < 2000; trial++) {
        const double z_max = 3.0, sigma = 0.05;
        int n = random_cone(trial % 3 == 0 ? 700 : 60, z_max), i, rc;
        double z, P_ref, err_g = 0.0, scale;
        float P;
        switch (trial % 4) {
        case 0: z = z_max; break;          /* at z_max: free term plus hits */
        case 1: z = INFINITY; break;       /* no echo */
        default: z = f_d[(int)(uniform() * n)] + (uniform() - 0.5) * 0.1;
        }
        if (z < 0.0)
            z = 0.0;
        rc = sm_fm_cone_gradient(f_logit, f_p, f_d, n, (float)z, (float)z_max,
                                 (float)sigma, f_grad, &P);
        CHECK(rc == SM_OK, "rc %d", rc);
        P_ref = alg1_cone(d_logit, d_p, d_d, n, (float)z, z_max, sigma, d_grad, d_tmp);
        if (P_ref < 1e-20)
            continue; /* both near 0: relative error meaningless */
        scale = max_abs(d_grad, n);
        for (i = 0; i < n; i++)
            err_g = fmax(err_g, fabs(f_grad[i] - d_grad[i]));
        err_g = scale > 0.0 ? err_g / scale : err_g;
        CHECK(fabs(P - P_ref) <= 1e-4 * P_ref, "trial %d P %g ref %g", trial, P, P_ref);
        CHECK(err_g <= 1e-4, "trial %d n %d grad rel err %g", trial, n, err_g);
        if (err_g > worst) {
            worst = err_g;
            worst_trial = trial;
        }
    }
    printf("gradient vs Algorithm 1: 2000 cones, worst relative error %.3g (trial %d)\n",
           worst, worst_trial);
}

static void test_gradient_vs_finite_differences(void)
{
    int trial;
    double worst = 0.0;
    for (trial = 0; trial < 200; trial++) {
        const double z_max = 3.0, sigma = 0.05, h = 1e-6;
        int n = random_cone(40, z_max), i;
        double z = trial % 2 ? z_max : f_d[n / 2] + 0.01, scale, err = 0.0;
        double fd[64];
        float P;
        alg1_cone(d_logit, d_p, d_d, n, z, z_max, sigma, d_grad, d_tmp);
        for (i = 0; i < n; i++) {
            double keep = d_logit[i], hi, lo;
            d_logit[i] = keep + h;
            hi = alg1_cone(d_logit, d_p, d_d, n, z, z_max, sigma, d_grad, d_tmp);
            d_logit[i] = keep - h;
            lo = alg1_cone(d_logit, d_p, d_d, n, z, z_max, sigma, d_grad, d_tmp);
            d_logit[i] = keep;
            fd[i] = (hi - lo) / (2.0 * h);
        }
        sm_fm_cone_gradient(f_logit, f_p, f_d, n, (float)z, (float)z_max,
                            (float)sigma, f_grad, &P);
        scale = max_abs(fd, n);
        if (scale < 1e-12)
            continue;
        for (i = 0; i < n; i++)
            err = fmax(err, fabs(f_grad[i] - fd[i]) / scale);
        CHECK(err <= 1e-4, "trial %d fd rel err %g", trial, err);
        worst = fmax(worst, err);
    }
    printf("gradient vs central differences: 200 cones, worst relative error %.3g\n", worst);
}

/* ---- rasteriser against a brute-force scan in double ---- */

static float cells[200 * 150];
static float before_cells[200 * 150];
static sm_workspace ws;

static void test_rasteriser(void)
{
    sm_grid g;
    sm_sensor s;
    sm_rig rig;
    int trial;
    sm_rig_paper12(&rig);
    CHECK(sm_grid_init(&g, cells, 200 * 150, 200, 150, 0.1f, -3.0f, -2.0f, 0.0f) == SM_OK, "init");
    for (trial = 0; trial < 300; trial++) {
        sm_pose sp;
        int n, r, c, expected = 0, i, ok_sorted = 1, ok_in = 1;
        double cone, half, zmax;
        s = rig.sensor[0];
        s.cone_rad = (float)(0.05 + uniform() * (3.14159265 - 0.05));
        s.z_max_m = (float)(0.2 + uniform() * 3.5);
        cone = s.cone_rad;
        half = cone / 2.0;
        zmax = s.z_max_m;
        /* Some poses well outside the grid so clipping is exercised. */
        sp.x_m = (float)(-4.0 + uniform() * 22.0);
        sp.y_m = (float)(-3.0 + uniform() * 17.0);
        sp.theta_rad = (float)(uniform() * 20.0 - 10.0);
        n = sm_cone_rasterize(&g, &s, &sp, &ws);
        if (sm_cone_cells_bound(s.cone_rad, s.z_max_m, 0.1f) <= SM_MAX_CONE_CELLS)
            CHECK(n >= 0, "rasterize rc %d", n);
        if (n < 0)
            continue;
        for (r = 0; r < 150; r++)
            for (c = 0; c < 200; c++) {
                double x = -3.0 + (c + 0.5) * 0.1f - sp.x_m;
                double y = -2.0 + (r + 0.5) * 0.1f - sp.y_m;
                double d = sqrt(x * x + y * y);
                double b = fabs(remainder(atan2(y, x) - sp.theta_rad, 2.0 * 3.14159265358979));
                /* Cells within 1e-4 of a boundary may go either way in float. */
                if (d <= zmax - 1e-4 && b <= half - 1e-4)
                    expected++;
                else if (d <= zmax + 1e-4 && b <= half + 1e-4)
                    expected += 0; /* borderline: not counted either way */
            }
        CHECK(n >= expected, "trial %d n %d < brute force %d", trial, n, expected);
        CHECK(n <= sm_cone_cells_bound(s.cone_rad, s.z_max_m, 0.1f), "bound");
        for (i = 0; i < n; i++) {
            int cc = ws.cell[i] % 200, rr = ws.cell[i] / 200;
            double x = -3.0 + (cc + 0.5) * 0.1f - sp.x_m;
            double y = -2.0 + (rr + 0.5) * 0.1f - sp.y_m;
            double d = sqrt(x * x + y * y);
            double b = fabs(remainder(atan2(y, x) - sp.theta_rad, 2.0 * 3.14159265358979));
            if (d > zmax + 1e-4 || (d > 1e-6 && b > half + 1e-4) ||
                fabs(d - ws.dist_m[i]) > 1e-4)
                ok_in = 0;
            if (i > 0 && (ws.dist_m[i] < ws.dist_m[i - 1] ||
                          (ws.dist_m[i] == ws.dist_m[i - 1] &&
                           (ws.bearing_rad[i] < ws.bearing_rad[i - 1] ||
                            (ws.bearing_rad[i] == ws.bearing_rad[i - 1] &&
                             ws.cell[i] <= ws.cell[i - 1])))))
                ok_sorted = 0;
        }
        CHECK(ok_in, "trial %d: a cell outside the cone", trial);
        CHECK(ok_sorted, "trial %d: not in beam order", trial);
    }
    /* A degenerate z_max of 0 with the sensor on a cell centre: that one
     * cell, and no 0 * inf in the sort's bin arithmetic (round 1 wrote
     * outside bin_count here). */
    {
        sm_pose sp = {-3.0f + 10.5f * 0.1f, -2.0f + 7.5f * 0.1f, 0.3f};
        int n;
        s = rig.sensor[0];
        s.z_max_m = 0.0f;
        n = sm_cone_rasterize(&g, &s, &sp, &ws);
        CHECK(n == 1 && ws.cell[0] == 7 * 200 + 10 && ws.dist_m[0] == 0.0f,
              "z_max 0 on a cell centre: n %d", n);
    }
}

/* ---- bad input leaves the map bit for bit unchanged ---- */

static void test_bad_input(void)
{
    sm_mapper m;
    sm_rig rig;
    sm_params prm;
    float ranges[12];
    sm_pose pose = {5.0f, 5.0f, 0.3f};
    int k, rc;
    const float bad[] = {NAN, -0.5f, -INFINITY};
    sm_rig_paper12(&rig);
    sm_params_default(&prm, SM_METHOD_FM);
    rc = sm_mapper_init(&m, cells, 200 * 150, 200, 150, 0.1f, 0.0f, 0.0f, &rig, &prm, &ws);
    CHECK(rc == SM_OK, "init %d", rc);
    for (k = 0; k < 12; k++)
        ranges[k] = 1.0f + 0.1f * k;
    CHECK(sm_mapper_update(&m, &pose, ranges, 12) == SM_OK, "good frame");
    memcpy(before_cells, cells, sizeof cells);
    for (k = 0; k < 3; k++) {
        float r2[12];
        memcpy(r2, ranges, sizeof r2);
        r2[11] = bad[k]; /* last sensor: earlier ones would already be applied */
        rc = sm_mapper_update(&m, &pose, r2, 12);
        CHECK(rc == SM_ERR_READING, "bad range %g -> %d", (double)bad[k], rc);
    }
    {
        sm_pose p2 = pose;
        p2.theta_rad = NAN;
        CHECK(sm_mapper_update(&m, &p2, ranges, 12) == SM_ERR_POSE, "nan pose");
        p2 = pose;
        p2.x_m = INFINITY;
        CHECK(sm_mapper_update(&m, &p2, ranges, 12) == SM_ERR_POSE, "inf pose");
    }
    CHECK(sm_mapper_update(&m, &pose, ranges, 11) == SM_ERR_SENSOR_COUNT, "count");
    CHECK(sm_mapper_update(&m, &pose, NULL, 12) == SM_ERR_NULL, "null ranges");
    CHECK(sm_mapper_update(NULL, &pose, ranges, 12) == SM_ERR_NULL, "null mapper");
    CHECK(memcmp(before_cells, cells, sizeof cells) == 0, "map changed by rejected input");
    CHECK(m.stats.rejected == 7, "rejected %llu", (unsigned long long)m.stats.rejected);
    CHECK(sm_mapper_update_subset(&m, &pose, NULL, ranges, 1) == SM_ERR_NULL &&
          m.stats.rejected == 8, "a NULL index list is refused and counted");
    {
        sm_sensor nan_sensor = rig.sensor[0];
        nan_sensor.z_max_m = NAN;
        CHECK(sm_cone_rasterize(&m.grid, &nan_sensor, &pose, &ws) == SM_ERR_ARG && ws.n_cells == 0,
              "a NaN z_max is refused, not turned into an index");
    }
    {
        sm_mapper blank;
        memset(&blank, 0, sizeof blank);
        CHECK(sm_mapper_update(&blank, &pose, ranges, 12) == SM_ERR_NOT_INIT, "not init");
    }
    /* No echo (+inf, >= z_max) is valid. */
    ranges[0] = INFINITY;
    ranges[1] = 7.0f;
    CHECK(sm_mapper_update(&m, &pose, ranges, 12) == SM_OK, "no echo accepted");
    CHECK(m.stats.no_echo == 2, "no_echo %llu", (unsigned long long)m.stats.no_echo);
}

static void test_rig_validation(void)
{
    sm_rig rig;
    int32_t bad;
    sm_rig_paper12(&rig);
    CHECK(sm_rig_check(&rig, 0.1f, &bad) == SM_OK && bad == -1, "paper12 ok");
    rig.sensor[3].cone_rad = 0.0f;
    CHECK(sm_rig_check(&rig, 0.1f, &bad) == SM_ERR_CONE_ANGLE && bad == 3, "cone 0");
    rig.sensor[3].cone_rad = 3.2f;
    CHECK(sm_rig_check(&rig, 0.1f, &bad) == SM_ERR_CONE_ANGLE, "cone > pi");
    sm_rig_paper12(&rig);
    rig.sensor[5].z_max_m = rig.sensor[5].z_min_m;
    CHECK(sm_rig_check(&rig, 0.1f, &bad) == SM_ERR_Z_RANGE && bad == 5, "z_max <= z_min");
    sm_rig_paper12(&rig);
    rig.sensor[0].z_max_m = 30.0f;
    CHECK(sm_rig_check(&rig, 0.1f, &bad) == SM_ERR_CONE_TOO_BIG, "too big");
    CHECK(sm_rig_check(&rig, 1.0f, &bad) == SM_OK, "coarser grid fits");
    sm_rig_paper12(&rig);
    rig.sensor[2].sigma_phi_rad = 1e-20f; /* 1 / (2 sigma^2) would overflow */
    CHECK(sm_rig_check(&rig, 0.1f, &bad) == SM_ERR_P_HIT && bad == 2, "tiny sigma_phi");
    sm_rig_paper12(&rig);
    rig.n_sensors = SM_MAX_SENSORS + 1;
    CHECK(sm_rig_check(&rig, 0.1f, &bad) == SM_ERR_SENSOR_COUNT, "count");
}

/* A no-echo reading on a fresh map has P = prod(1 - q) ~ 1e-100: it must
 * still clear the cone (through the log-domain pass), not be skipped. */
static void test_no_echo_on_fresh_map(void)
{
    sm_mapper m;
    sm_rig rig;
    sm_params prm;
    float ranges[12];
    sm_pose pose = {10.0f, 7.5f, 0.0f};
    int k, n, lowered = 0;
    sm_rig_paper12(&rig);
    sm_params_default(&prm, SM_METHOD_FM);
    CHECK(sm_mapper_init(&m, cells, 200 * 150, 200, 150, 0.1f, 0.0f, 0.0f, &rig, &prm, &ws) == SM_OK, "init");
    for (k = 0; k < 12; k++)
        ranges[k] = INFINITY;
    CHECK(sm_mapper_update(&m, &pose, ranges, 12) == SM_OK, "update");
    CHECK(m.stats.underflow == 0, "underflow %llu", (unsigned long long)m.stats.underflow);
    n = ws.n_cells; /* the last cone */
    for (k = 0; k < n; k++)
        lowered += cells[ws.cell[k]] < -0.1f;
    CHECK(n > 500 && lowered == n, "%d of %d cells of the last cone lowered", lowered, n);
}

int main(void)
{
    test_gradient_vs_alg1();
    test_gradient_vs_finite_differences();
    test_rasteriser();
    test_bad_input();
    test_rig_validation();
    test_no_echo_on_fresh_map();
    printf("%d passed, %d failed\n", n_pass, n_fail);
    return n_fail != 0;
}
