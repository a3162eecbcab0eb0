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
#include "sim.h"

/* The simulation's generator (sim/rng.c), independent of the library. */
static sim_rng rng = SIM_RNG_INIT(0x9E3779B97F4A7C15ull);
static double uniform(void) { return sim_rng_uniform(&rng); }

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

/* ---- the failure mixture (sm_fm_cone_mixture) ---- */

static sm_sensor mix_sensor(double z_min, double z_max, double p_miss, double p_random)
{
    sm_sensor s;
    sm_rig rig;
    sm_rig_paper12(&rig);
    s = rig.sensor[0];
    s.z_min_m = (float)z_min;
    s.z_max_m = (float)z_max;
    s.p_miss = (float)p_miss;
    s.p_random = (float)p_random;
    return s;
}

/* d log P'/da and log P' against Algorithm 1 with the mixture in double,
 * on random cones and failure weights; a third of the trials pick the
 * failure weight near w P of a cone whose P is below 1e-20, so that the
 * log-domain pass runs with the responsibility neither 0 nor 1. */
static void test_mixture_vs_alg1(void)
{
    int trial, n_logs = 0, n_mid = 0;
    double worst = 0.0, worst_l = 0.0;
    for (trial = 0; trial < 3000; trial++) {
        const double z_min = 0.1, z_max = 3.0, sigma = 0.05;
        int n = random_cone(trial % 3 != 2 ? 700 : 60, z_max), i, rc, in_logs = 0;
        double z, pm = 0.3 * uniform(), pr = 0.1 * uniform(), mix, scale, err = 0.0, lam;
        float logp;
        sm_sensor s;
        switch (trial % 4) {
        case 0: z = z_max; break;
        case 1: z = INFINITY; break;
        default: z = f_d[(int)(uniform() * n)] + (uniform() - 0.5) * 0.1;
        }
        z = fmax(z, z_min);
        z = (double)(float)z;
        if (trial % 3 == 1) {
            double P = alg1_cone(d_logit, d_p, d_d, n, z, z_max, sigma, d_grad, d_tmp);
            double c = P * exp(6.0 * uniform() - 3.0);
            if (P < 1e-20 && c > 1e-35) {
                /* p_miss or p_random tiny; the other 0 */
                pm = z >= z_max ? c : 0.0;
                pr = z >= z_max ? 0.0 : c * (z_max - z_min);
                n_logs++;
                in_logs = 1;
            }
        }
        s = mix_sensor(z_min, z_max, pm, pr);
        rc = sm_fm_cone_mixture(f_logit, f_p, f_d, n, (float)z, &s, (float)sigma, f_grad, &logp);
        CHECK(rc == SM_OK, "rc %d", rc);
        mix = alg1_mixture(d_logit, d_p, d_d, n, z, z_min, z_max, sigma, (float)pm, (float)pr,
                           d_grad, d_tmp);
        if (mix == 0.0) {
            CHECK(logp == -INFINITY, "trial %d: P' 0 but log %g", trial, (double)logp);
            continue;
        }
        lam = 1.0 - (z >= z_max ? (float)pm : (float)pr / (z_max - z_min)) / mix;
        n_mid += in_logs && lam > 0.01 && lam < 0.99;
        CHECK(fabs(logp - log(mix)) <= 1e-3 + 1e-4 * fabs(log(mix)),
              "trial %d log P' %g ref %g", trial, (double)logp, log(mix));
        worst_l = fmax(worst_l, fabs(logp - log(mix)));
        scale = fmax(max_abs(d_grad, n), 1e-3);
        for (i = 0; i < n; i++)
            err = fmax(err, fabs(f_grad[i] - d_grad[i]) / scale);
        CHECK(err <= 1e-3, "trial %d n %d z %g d log P'/da rel err %g", trial, n, z, err);
        worst = fmax(worst, err);
    }
    CHECK(n_logs > 100 && n_mid > 50, "log-domain trials %d, with 0.01 < lambda < 0.99: %d",
          n_logs, n_mid);
    printf("mixture vs Algorithm 1: 3000 cones (%d in logs, %d of them mixed), worst rel "
           "err %.3g, log P' err %.3g\n", n_logs, n_mid, worst, worst_l);
}

static void test_mixture_vs_finite_differences(void)
{
    int trial;
    double worst = 0.0;
    for (trial = 0; trial < 300; trial++) {
        const double z_min = 0.1, z_max = 3.0, sigma = 0.05, h = 1e-6;
        int n = random_cone(40, z_max), i;
        double z = trial % 2 ? INFINITY : fmax(f_d[n / 2] + 0.01, z_min), fd[64], scale, err = 0.0;
        double pm = (float)(0.3 * uniform()), pr = (float)(0.1 * uniform());
        sm_sensor s = mix_sensor(z_min, z_max, pm, pr);
        float logp;
        z = (double)(float)z;
        for (i = 0; i < n; i++) {
            double keep = d_logit[i], hi, lo;
            d_logit[i] = keep + h;
            hi = log(alg1_mixture(d_logit, d_p, d_d, n, z, z_min, z_max, sigma, pm, pr, d_grad, d_tmp));
            d_logit[i] = keep - h;
            lo = log(alg1_mixture(d_logit, d_p, d_d, n, z, z_min, z_max, sigma, pm, pr, d_grad, d_tmp));
            d_logit[i] = keep;
            fd[i] = (hi - lo) / (2.0 * h);
        }
        CHECK(sm_fm_cone_mixture(f_logit, f_p, f_d, n, (float)z, &s, (float)sigma, f_grad, &logp) == SM_OK,
              "rc");
        /* float32 resolves a ratio, an O(1) quantity, to about 1e-7. */
        scale = fmax(max_abs(fd, n), 1e-3);
        for (i = 0; i < n; i++)
            err = fmax(err, fabs(f_grad[i] - fd[i]) / scale);
        CHECK(err <= 1e-4, "trial %d fd rel err %g", trial, err);
        worst = fmax(worst, err);
    }
    printf("mixture vs central differences of log P': 300 cones, worst relative error %.3g\n", worst);
}

/* A no-echo through 700 unexplored cells: P = 0.55^700 = 1e-182. With
 * p_miss 0.1 the dropout explains it (P' = 0.1 + 0.88 P) and the step is
 * 0.88 P / 0.1 times the base model's, zero in any float; with p_miss 0 it
 * is the base model's, -p r s / (1 - q), exactly. */
static void test_mixture_when_P_underflows(void)
{
    const int n = 700;
    int i, ok0 = 1, ok1 = 1;
    float logp;
    sm_sensor s = mix_sensor(0.1, 3.0, 0.1, 0.02);
    for (i = 0; i < n; i++) {
        f_logit[i] = 0.0f;
        f_p[i] = 0.9f;
        f_d[i] = 0.05f + 2.9f * (float)i / (float)(n - 1);
    }
    CHECK(sm_fm_cone_mixture(f_logit, f_p, f_d, n, INFINITY, &s, 0.05f, f_grad, &logp) == SM_OK, "rc");
    for (i = 0; i < n; i++)
        ok0 &= fabsf(f_grad[i]) < 1e-30f;
    CHECK(fabs(logp - log(0.1)) < 1e-6 && ok0, "dropout explains it: log P' %g", (double)logp);
    s.p_miss = 0.0f;
    s.p_random = 0.0f;
    CHECK(sm_fm_cone_mixture(f_logit, f_p, f_d, n, INFINITY, &s, 0.05f, f_grad, &logp) == SM_OK, "rc");
    for (i = 0; i < n; i++)
        ok1 &= fabs(f_grad[i] - (-0.9 * 0.25 / 0.55)) < 1e-5;
    CHECK(fabs(logp - n * log(0.55)) < 1e-4 * n && ok1, "base model: log P %g", (double)logp);
    /* Bad failure weights and range limits are refused. */
    s.p_miss = 0.6f;
    s.p_random = 0.4f;
    CHECK(sm_fm_cone_mixture(f_logit, f_p, f_d, n, 1.0f, &s, 0.05f, f_grad, &logp) == SM_ERR_P_HIT,
          "p_miss + p_random = 1");
    s.p_miss = 0.1f;
    s.p_random = 0.0f;
    s.z_min_m = s.z_max_m;
    CHECK(sm_fm_cone_mixture(f_logit, f_p, f_d, n, 1.0f, &s, 0.05f, f_grad, &logp) == SM_ERR_Z_RANGE,
          "z_min = z_max");
    CHECK(sm_fm_cone_mixture(f_logit, f_p, f_d, n, 1.0f, NULL, 0.05f, f_grad, &logp) == SM_ERR_NULL,
          "no sensor");
}

/* ---- rasteriser against a brute-force scan in double ---- */

static float cells[200 * 150];
static float before_cells[200 * 150];
static sm_workspace ws;
static sm_cone last; /* the last cone in ws (sm_workspace_cone) */

static void test_rasteriser(void)
{
    sm_grid g;
    sm_sensor s;
    sm_rig rig;
    int trial;
    sm_rig_paper12(&rig);
    CHECK(sm_grid_init(&g, &(sm_grid_config){.cells = cells, .n_cells = 200 * 150,
            .width = 200, .height = 150, .resolution_m = 0.1f, .origin_x_m = -3.0f,
            .origin_y_m = -2.0f}, 0.0f) == SM_OK, "init");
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
        sm_workspace_cone(&ws, &last);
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
            int cc = last.cell[i] % 200, rr = last.cell[i] / 200;
            double x = -3.0 + (cc + 0.5) * 0.1f - sp.x_m;
            double y = -2.0 + (rr + 0.5) * 0.1f - sp.y_m;
            double d = sqrt(x * x + y * y);
            double b = fabs(remainder(atan2(y, x) - sp.theta_rad, 2.0 * 3.14159265358979));
            if (d > zmax + 1e-4 || (d > 1e-6 && b > half + 1e-4) ||
                fabs(d - last.dist_m[i]) > 1e-4)
                ok_in = 0;
            if (i > 0 && (last.dist_m[i] < last.dist_m[i - 1] ||
                          (last.dist_m[i] == last.dist_m[i - 1] &&
                           (last.bearing_rad[i] < last.bearing_rad[i - 1] ||
                            (last.bearing_rad[i] == last.bearing_rad[i - 1] &&
                             last.cell[i] <= last.cell[i - 1])))))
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
        sm_workspace_cone(&ws, &last);
        CHECK(n == 1 && last.cell[0] == 7 * 200 + 10 && last.dist_m[0] == 0.0f,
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
    rc = sm_mapper_init(&m, &(sm_grid_config){.cells = cells, .n_cells = 200 * 150,
            .width = 200, .height = 150, .resolution_m = 0.1f}, &rig, &prm, &ws);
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
        CHECK(sm_cone_rasterize(&m.grid, &nan_sensor, &pose, &ws) == SM_ERR_ARG && sm_workspace_cone(&ws, &last) == 0,
              "a NaN z_max is refused, not turned into an index");
    }
    {
        sm_mapper blank;
        memset(&blank, 0, sizeof blank);
        CHECK(sm_mapper_update(&blank, &pose, ranges, 12) == SM_ERR_NOT_INIT, "not init");
    }
    /* No echo (+inf, >= z_max) is valid (from a new pose: the motion gate). */
    ranges[0] = INFINITY;
    ranges[1] = 7.0f;
    pose.x_m += 0.5f;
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
    {
        /* Failure weights: p_miss in [0, 1), p_random >= 0, sum < 1, finite. */
        const float bad_w[][2] = {{-0.01f, 0.0f}, {1.0f, 0.0f}, {0.0f, -1e-9f}, {0.5f, 0.5f},
                                  {NAN, 0.0f}, {0.0f, INFINITY}};
        const float good_w[][2] = {{0.0f, 0.0f}, {0.99f, 0.0f}, {0.0f, 0.99f}, {0.3f, 0.6f}};
        size_t i;
        for (i = 0; i < sizeof bad_w / sizeof bad_w[0]; i++) {
            sm_rig_paper12(&rig);
            rig.sensor[4].p_miss = bad_w[i][0];
            rig.sensor[4].p_random = bad_w[i][1];
            CHECK(sm_rig_check(&rig, 0.1f, &bad) == SM_ERR_P_HIT && bad == 4,
                  "p_miss %g p_random %g refused", (double)bad_w[i][0], (double)bad_w[i][1]);
        }
        for (i = 0; i < sizeof good_w / sizeof good_w[0]; i++) {
            sm_rig_paper12(&rig);
            rig.sensor[4].p_miss = good_w[i][0];
            rig.sensor[4].p_random = good_w[i][1];
            CHECK(sm_rig_check(&rig, 0.1f, &bad) == SM_OK, "p_miss %g p_random %g accepted",
                  (double)good_w[i][0], (double)good_w[i][1]);
        }
    }
}

/* A no-echo reading on a fresh map has P = prod(1 - q) ~ 1e-100: under
 * the base model it must still clear the cone (through the log-domain
 * pass), not be skipped. (With a p_miss the dropout explains it instead:
 * test_mixture_when_P_underflows.) */
static void test_no_echo_on_fresh_map(void)
{
    sm_mapper m;
    sm_rig rig;
    sm_params prm;
    float ranges[12];
    sm_pose pose = {10.0f, 7.5f, 0.0f};
    int k, n, lowered = 0;
    sm_rig_paper12(&rig);
    for (k = 0; k < 12; k++)
        rig.sensor[k].p_miss = rig.sensor[k].p_random = 0.0f;
    sm_params_default(&prm, SM_METHOD_FM);
    CHECK(sm_mapper_init(&m, &(sm_grid_config){.cells = cells, .n_cells = 200 * 150,
            .width = 200, .height = 150, .resolution_m = 0.1f}, &rig,
            &prm, &ws) == SM_OK, "init");
    for (k = 0; k < 12; k++)
        ranges[k] = INFINITY;
    CHECK(sm_mapper_update(&m, &pose, ranges, 12) == SM_OK, "update");
    CHECK(m.stats.underflow == 0, "underflow %llu", (unsigned long long)m.stats.underflow);
    n = sm_workspace_cone(&ws, &last); /* the last cone */
    for (k = 0; k < n; k++)
        lowered += cells[last.cell[k]] < -0.1f;
    CHECK(n > 500 && lowered == n, "%d of %d cells of the last cone lowered", lowered, n);
}

/* ---- the motion gate (sm_params.min_travel_m, min_turn_rad) ---- */

static int mapper_on(sm_mapper *m, int method, float travel, float turn)
{
    sm_rig rig;
    sm_params prm;
    sm_rig_paper12(&rig);
    sm_params_default(&prm, method);
    prm.min_travel_m = travel;
    prm.min_turn_rad = turn;
    return sm_mapper_init(m, &(sm_grid_config){.cells = cells, .n_cells = 200 * 150,
            .width = 200, .height = 150, .resolution_m = 0.1f}, &rig, &prm, &ws);
}

/* Applies a frame; returns 1 if the map changed. */
static int changes(sm_mapper *m, float x, float y, float th, const float *ranges)
{
    sm_pose pose = {x, y, th};
    memcpy(before_cells, cells, sizeof cells);
    CHECK(sm_mapper_update(m, &pose, ranges, 12) == SM_OK, "update");
    return memcmp(before_cells, cells, sizeof cells) != 0;
}

static void test_motion_gate(void)
{
    sm_mapper m;
    float ranges[12];
    int k;
    const int32_t two[2] = {0, 1};
    sm_params prm;
    for (k = 0; k < 12; k++)
        ranges[k] = k % 3 ? 1.5f : INFINITY;
    CHECK(mapper_on(&m, SM_METHOD_FM, 0.05f, 0.05f) == SM_OK, "init");
    CHECK(changes(&m, 10.0f, 7.0f, 0.0f, ranges) && m.stats.readings == 12, "first frame applied");
    CHECK(!changes(&m, 10.0f, 7.0f, 0.0f, ranges) && m.stats.stationary == 12 &&
          m.stats.readings == 12 && m.stats.frames == 2, "same pose: gated and counted");
    /* The gate measures from the last applied pose, not the last frame:
     * a robot creeping 0.03 m a frame is mapped every second frame. */
    CHECK(!changes(&m, 10.03f, 7.0f, 0.0f, ranges) && m.stats.stationary == 24, "0.03 m: gated");
    CHECK(changes(&m, 10.06f, 7.0f, 0.0f, ranges) && m.stats.readings == 24, "0.06 m: applied");
    CHECK(!changes(&m, 10.06f, 7.0f, 0.03f, ranges), "0.03 rad: gated");
    CHECK(changes(&m, 10.06f, 7.0f, 0.06f, ranges), "0.06 rad: applied");
    CHECK(!changes(&m, 10.06f, 7.0f, 0.06f + 2.0f * 3.14159265f, ranges),
          "a whole turn of unwrapped odometry is no turn");
    /* Subsets gate per sensor: sensors 0 and 1 applied at a new pose, then
     * the full frame there applies only the other ten. */
    {
        sm_pose pose = {10.5f, 7.0f, 0.06f};
        uint64_t st = m.stats.stationary, rd = m.stats.readings;
        CHECK(sm_mapper_update_subset(&m, &pose, two, ranges, 2) == SM_OK && m.stats.readings == rd + 2,
              "subset applied");
        CHECK(sm_mapper_update(&m, &pose, ranges, 12) == SM_OK && m.stats.readings == rd + 12 &&
              m.stats.stationary == st + 2, "sensors 0, 1 gated, 2..11 applied");
    }
    /* 0 turns a criterion off; both off apply everything. */
    CHECK(mapper_on(&m, SM_METHOD_ISM, 0.0f, 0.0f) == SM_OK, "init");
    changes(&m, 10.0f, 7.0f, 0.0f, ranges);
    CHECK(changes(&m, 10.0f, 7.0f, 0.0f, ranges) && m.stats.stationary == 0, "gate off");
    CHECK(mapper_on(&m, SM_METHOD_ISM, 0.0f, 0.05f) == SM_OK, "init");
    changes(&m, 10.0f, 7.0f, 0.0f, ranges);
    CHECK(!changes(&m, 11.0f, 7.0f, 0.0f, ranges) && changes(&m, 11.0f, 7.0f, 0.1f, ranges),
          "turn only: travel ignored");
    sm_params_default(&prm, SM_METHOD_FM);
    CHECK(prm.min_travel_m > 0.0f && prm.min_turn_rad > 0.0f, "on by default");
    {
        const float bad[][2] = {{-0.1f, 0.0f}, {NAN, 0.0f}, {INFINITY, 0.0f}, {0.0f, -0.1f},
                                {0.0f, NAN}, {0.0f, 3.2f}};
        size_t i;
        for (i = 0; i < sizeof bad / sizeof bad[0]; i++) {
            prm.min_travel_m = bad[i][0];
            prm.min_turn_rad = bad[i][1];
            CHECK(sm_params_check(&prm) == SM_ERR_PARAM, "gate %g %g refused",
                  (double)bad[i][0], (double)bad[i][1]);
        }
    }
}

/* ---- the inverse model's caps (no_echo_clear_m, free_max_m) ---- */

/* One sensor facing +x from (5, 7.5) on a fresh map, one reading; then
 * every cell of its full cone checked by distance against what the caps
 * allow. Returns 1 if all cells agree. */
static int ism_caps_hold(float clear_m, float free_max_m, float z, int *n_free, int *n_occ)
{
    sm_mapper m;
    sm_rig rig;
    sm_params prm;
    sm_pose pose = {5.0f, 7.5f, 0.0f}, sp;
    int i, n, ok = 1;
    const float w = 0.123f;
    sm_rig_paper12(&rig);
    rig.n_sensors = 1;
    rig.sensor[0].x_m = rig.sensor[0].y_m = 0.0f;
    sm_params_default(&prm, SM_METHOD_ISM);
    prm.ism.no_echo_clear_m = clear_m;
    prm.ism.free_max_m = free_max_m;
    prm.ism.hit_width_m = w;
    CHECK(sm_mapper_init(&m, &(sm_grid_config){.cells = cells, .n_cells = 200 * 150,
            .width = 200, .height = 150, .resolution_m = 0.1f}, &rig,
            &prm, &ws) == SM_OK, "init");
    CHECK(sm_mapper_update(&m, &pose, &z, 1) == SM_OK, "update");
    sm_sensor_world_pose(&rig.sensor[0], &pose, &sp);
    n = sm_cone_rasterize(&m.grid, &rig.sensor[0], &sp, &ws);
    sm_workspace_cone(&ws, &last);
    *n_free = *n_occ = 0;
    for (i = 0; i < n; i++) {
        float d = last.dist_m[i], a = cells[last.cell[i]];
        int echo = z < 3.0f, want_free, want_occ;
        /* 1e-4 m of slack either side of each boundary for float rounding. */
        if (fabsf(d - fminf(echo ? z - w / 2 : clear_m, free_max_m)) < 1e-4f ||
            fabsf(d - (z - w / 2)) < 1e-4f || fabsf(d - (z + w / 2)) < 1e-4f)
            continue;
        want_free = d < free_max_m && (echo ? d < z - w / 2 : d < clear_m);
        want_occ = echo && fabsf(d - z) <= w / 2;
        *n_free += a < 0.0f;
        *n_occ += a > 0.0f;
        ok &= want_free ? a < 0.0f : want_occ ? a > 0.0f : a == 0.0f;
    }
    return ok;
}

static void test_ism_caps(void)
{
    sm_params prm;
    int nf, no, nf_all, no_all;
    CHECK(ism_caps_hold(INFINITY, INFINITY, INFINITY, &nf_all, &no) && nf_all > 500 && no == 0,
          "no echo clears the whole cone (%d cells)", nf_all);
    CHECK(ism_caps_hold(1.0f, INFINITY, INFINITY, &nf, &no) && nf > 50 && nf < nf_all / 4,
          "no_echo_clear_m 1: only cells within 1 m cleared (%d)", nf);
    CHECK(ism_caps_hold(INFINITY, 0.8f, INFINITY, &nf, &no) && nf > 30 && nf < nf_all / 8,
          "free_max_m 0.8 caps a no-echo too (%d)", nf);
    CHECK(ism_caps_hold(INFINITY, INFINITY, 2.0f, &nf_all, &no_all) && no_all > 10,
          "echo at 2 m: free before, occupied arc");
    CHECK(ism_caps_hold(INFINITY, 0.8f, 2.0f, &nf, &no) && nf < nf_all / 4 && no == no_all,
          "free_max_m 0.8: free cells only within 0.8 m (%d of %d), the arc as before", nf, nf_all);
    sm_params_default(&prm, SM_METHOD_ISM);
    prm.ism.no_echo_clear_m = 0.0f;
    CHECK(sm_params_check(&prm) == SM_ERR_PARAM, "clear cap 0");
    prm.ism.no_echo_clear_m = NAN;
    CHECK(sm_params_check(&prm) == SM_ERR_PARAM, "clear cap NaN");
    prm.ism.no_echo_clear_m = 2.0f;
    prm.ism.free_max_m = -1.0f;
    CHECK(sm_params_check(&prm) == SM_ERR_PARAM, "free cap negative");
    prm.ism.free_max_m = NAN;
    CHECK(sm_params_check(&prm) == SM_ERR_PARAM, "free cap NaN");
    prm.ism.free_max_m = INFINITY;
    CHECK(sm_params_check(&prm) == SM_OK, "caps 2 m and none");
}

int main(void)
{
    test_gradient_vs_alg1();
    test_gradient_vs_finite_differences();
    test_mixture_vs_alg1();
    test_mixture_vs_finite_differences();
    test_mixture_when_P_underflows();
    test_rasteriser();
    test_bad_input();
    test_rig_validation();
    test_no_echo_on_fresh_map();
    test_motion_gate();
    test_ism_caps();
    printf("%d passed, %d failed\n", n_pass, n_fail);
    return n_fail != 0;
}
