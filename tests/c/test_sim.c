/* C tests of sim/ (the simulation firmware_sim, bench and the tests
 * share): the generator against splitmix64's published outputs, the
 * map_server occupancy rule on the fixtures of tests/data/occupancy
 * against their hand-worked expected.txt (tests/python/test_worlds.py
 * reads the same file), the ray cast and the paper sonar on a wall whose
 * distance is known by construction. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "sonarmap.h"
#include "check.h"
#include "sim.h"

#define FIXTURES "tests/data/occupancy/"

static void test_rng(void)
{
    /* Vigna's splitmix64.c from state 0 (SIM_RNG_INIT folds its constant
     * into the seed, so that seed gives state 0). */
    static const uint64_t want[3] = {0xE220A8397B1DCDAFull, 0x6E789E6AA1B965F4ull,
                                     0x06C45D188009454Full};
    sim_rng r = SIM_RNG_INIT(0x5DEECE66Dull), a, b;
    double sum = 0.0, sum2 = 0.0, lo = 1.0, hi = 0.0;
    int k;
    for (k = 0; k < 3; k++) {
        uint64_t got = sim_rng_u64(&r);
        CHECK(got == want[k], "splitmix64 output %d: %016llx", k, (unsigned long long)got);
    }
    sim_rng_seed(&a, 42);
    b = a;
    for (k = 0; k < 100000; k++) {
        double u = sim_rng_uniform(&a), z = sim_rng_normal(&b);
        lo = fmin(lo, u);
        hi = fmax(hi, u);
        sum += z;
        sum2 += z * z;
    }
    CHECK(lo >= 0.0 && hi < 1.0 && lo < 1e-3 && hi > 1.0 - 1e-3, "uniform spans [%g, %g]", lo, hi);
    /* N(0, 1): the mean of 1e5 within 4 standard errors, the variance within 2 %. */
    CHECK(fabs(sum / 1e5) < 4.0 / sqrt(1e5) && fabs(sum2 / 1e5 - 1.0) < 0.02,
          "normal: mean %g, variance %g", sum / 1e5, sum2 / 1e5);
}

static void test_occupancy_rule(void)
{
    FILE *fp = fopen(FIXTURES "expected.txt", "r");
    char line[256];
    int cases = 0;
    CHECK(fp != NULL, "cannot open " FIXTURES "expected.txt");
    if (fp == NULL)
        return;
    while (fgets(line, sizeof line, fp)) {
        char name[64], want[64], path[128], err[256];
        sim_world w;
        int rc;
        if (line[0] == '#' || sscanf(line, "%63s %63s", name, want) != 2)
            continue;
        snprintf(path, sizeof path, FIXTURES "%s", name);
        rc = sim_world_load(&w, path, err, sizeof err);
        cases++;
        if (!strcmp(want, "error")) {
            CHECK(rc != 0, "%s loaded", name);
            if (rc == 0)
                sim_world_free(&w);
            continue;
        }
        CHECK(rc == 0, "%s: %s", name, err);
        if (rc != 0)
            continue;
        {
            char got[64] = "";
            int32_t c;
            for (c = 0; c < w.width && c < 63; c++)
                got[c] = (char)('0' + w.occupied[c]);
            CHECK(w.height == 1 && !strcmp(got, want), "%s: occupied %s, expected %s", name, got, want);
        }
        sim_world_free(&w);
    }
    fclose(fp);
    CHECK(cases >= 6, "only %d fixtures", cases);
}

/* A 4 m x 2 m world at 0.1 m with a wall filling columns 30..31 (x from 3.0 m). */
static int wall_world(sim_world *w)
{
    char err[256];
    int32_t r;
    if (sim_world_alloc(w, 40, 20, 0.1f, 0.0f, 0.0f, err, sizeof err) != 0)
        return -1;
    for (r = 0; r < w->height; r++)
        w->occupied[r * w->width + 30] = w->occupied[r * w->width + 31] = 1;
    return 0;
}

static void test_ray_cast(void)
{
    sim_world w;
    double d, wall_m, step_m;
    CHECK(wall_world(&w) == 0, "world");
    /* From x = 1.05 along +x the wall begins at column 30; the march's
     * quarter-cell steps land within one step past it. */
    wall_m = 30.0 * (double)w.resolution_m - 1.05;
    step_m = 0.25 * (double)w.resolution_m;
    d = sim_world_march(&w, 1.05, 1.05, 1.0, 0.0, 5.0);
    CHECK(d >= wall_m && d <= wall_m + step_m + 1e-12, "march along +x: %.17g", d);
    d = sim_world_march(&w, 1.05, 1.05, -1.0, 0.0, 5.0);
    CHECK(isinf(d), "march off the world's edge: %g", d);
    d = sim_world_march(&w, 1.05, 1.05, 1.0, 0.0, 1.5);
    CHECK(isinf(d), "march stopped short of the wall: %g", d);
    sim_world_free(&w);
}

static void test_paper_sonar(void)
{
    static sm_workspace ws;
    sim_world w;
    sim_sonar sonar;
    sim_sonar_model paper;
    sm_rig rig;
    sm_pose pose = {1.05f, 1.05f, 0.0f};
    char err[256];
    double sum = 0.0;
    int k, echoes = 0, sane = 1;
    CHECK(wall_world(&w) == 0, "world");
    sm_rig_paper12(&rig);
    rig.n_sensors = 1;                  /* sensor 0: 0.25 m ahead, facing +x */
    sim_sonar_paper(&paper);
    CHECK(sim_sonar_init(&sonar, &paper, NULL, &rig, 7, err, sizeof err) == 0, "%s", err);
    for (k = 0; k < 2000; k++) {
        float z;
        sim_sonar_sample(&sonar, &w, &rig, &pose, &ws, &z);
        if (isfinite(z)) {
            echoes++;
            sum += (double)z;
            sane &= z >= 0.0f && z < rig.sensor[0].z_max_m;
        }
    }
    /* The wall is 1.7 m from the transducer straight ahead and further
     * off the axis: p_max 0.8 on the many wall cells of a 90 degree cone
     * almost always echoes; the mean lies within a cell of 1.7 m plus
     * what the cone's wider cells add. */
    CHECK(echoes > 1900, "%d echoes in 2000 pings", echoes);
    CHECK(sane, "a reading outside [0, z_max)");
    CHECK(echoes > 0 && sum / echoes > 1.65 && sum / echoes < 1.9, "mean echo %g m", sum / echoes);
    CHECK(sim_sonar_init(&sonar, &paper, NULL, &rig, 7, err, sizeof err) == 0, "%s", err);
    {
        /* The same seed, the same readings. */
        float a, b;
        sim_sonar s2 = sonar;
        sim_sonar_sample(&sonar, &w, &rig, &pose, &ws, &a);
        sim_sonar_sample(&s2, &w, &rig, &pose, &ws, &b);
        CHECK(memcmp(&a, &b, sizeof a) == 0, "same seed, other reading");
    }
    sim_world_free(&w);
}

int main(void)
{
    test_rng();
    test_occupancy_rule();
    test_ray_cast();
    test_paper_sonar();
    printf("test_sim: %d passed, %d failed\n", n_pass, n_fail);
    return n_fail != 0;
}
