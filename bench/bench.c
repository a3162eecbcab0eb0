/* build/bench: whole-frame time of the mapper (rasterise, order, update)
 * for the paper12 rig driven round a synthetic 70 m x 70 m floor at
 * 0.1 m, one JSON line per case on stdout, ratios against the targets of
 * issue 5 on stderr.
 *
 *   build/bench [--case NAME] [--frames N] [--warmup N] [--dump FILE]
 *
 * --case runs one case only; --dump writes the frames of each case run,
 * warm-up first (per frame: x_m, y_m, theta_rad, then 12 ranges, float32), for
 * bench/python_overhead.py. Readings are sampled before the clock starts,
 * so only the mapper is timed. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "sonarmap.h"
#include "alg1_map.h"
#include "world.h"

#define N_SENSORS 12
#define MAX_FRAMES 20000

typedef struct bench_case {
    const char *name;
    const char *method;    /* "fm", "ism" or "alg1" */
    float z_max_m;
    int32_t frames;        /* timed frames (after the warm-up) */
} bench_case;

static const bench_case CASES[] = {
    {"fm_z3",    "fm",   3.0f, 2000},
    {"ism_z3",   "ism",  3.0f, 2000},
    {"alg1_z3",  "alg1", 3.0f, 1000},
    {"fm_z1.5",  "fm",   1.5f, 2000},
    {"fm_z6",    "fm",   6.0f, 2000},
};
#define N_CASES ((int)(sizeof CASES / sizeof CASES[0]))

static float map_cells[WORLD_CELLS];
static sm_workspace ws, world_ws;
static sim_sonar sonar;
static sm_pose poses[MAX_FRAMES];
static float ranges[MAX_FRAMES][N_SENSORS];
static double frame_us[MAX_FRAMES];

static double now_us(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e6 + (double)t.tv_nsec * 1e-3;
}

static int by_value(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static int run_case(const bench_case *bc, const sim_world *world, int32_t warmup,
                    int32_t frames, FILE *dump, double *median_us)
{
    const int alg1 = strcmp(bc->method, "alg1") == 0;
    const int32_t total = warmup + frames;
    sm_rig rig;
    sm_params params;
    sm_mapper m;
    sim_sonar_model paper;
    char err[256];
    int64_t cells = 0;
    int32_t f, k;
    int rc;
    sm_rig_paper12(&rig);
    for (k = 0; k < rig.n_sensors; k++)
        rig.sensor[k].z_max_m = bc->z_max_m;
    sm_params_default(&params, strcmp(bc->method, "ism") == 0 ? SM_METHOD_ISM
                                                              : SM_METHOD_FM);
    rc = sm_mapper_init(&m, &(sm_grid_config){.cells = map_cells, .n_cells = WORLD_CELLS,
            .width = WORLD_COLS, .height = WORLD_ROWS, .resolution_m = WORLD_RES_M}, &rig,
            &params, &ws);
    if (rc != SM_OK) {
        fprintf(stderr, "%s: %s\n", bc->name, sm_strerror(rc));
        return rc;
    }
    /* The simulator's paper sonar, the same stream for every case. */
    sim_sonar_paper(&paper);
    if (sim_sonar_init(&sonar, &paper, NULL, &rig, 0x2545F4914F6CDD1Dull, err, sizeof err) != 0) {
        fprintf(stderr, "%s: %s\n", bc->name, err);
        return SM_ERR_ARG;
    }
    for (f = 0; f < total; f++) {
        world_pose(f, &poses[f]);
        cells += sim_sonar_sample(&sonar, world, &rig, &poses[f], &world_ws, ranges[f]);
    }
    if (dump != NULL)
        for (f = 0; f < total; f++) {
            fwrite(&poses[f], sizeof(float), 3, dump);
            fwrite(ranges[f], sizeof(float), N_SENSORS, dump);
        }
    for (f = 0; f < total; f++) {
        double t0 = now_us();
        /* The timed unit; callgrind counts it with --toggle-collect=
         * sm_mapper_update --toggle-collect=alg1_map_frame. */
        rc = alg1 ? alg1_map_frame(&m, &poses[f], ranges[f])
                  : sm_mapper_update(&m, &poses[f], ranges[f], N_SENSORS);
        if (f >= warmup)
            frame_us[f - warmup] = now_us() - t0;
        if (rc != SM_OK) {
            fprintf(stderr, "%s: frame %d: %s\n", bc->name, (int)f, sm_strerror(rc));
            return rc;
        }
    }
    qsort(frame_us, (size_t)frames, sizeof frame_us[0], by_value);
    *median_us = frame_us[frames / 2];
    printf("{\"case\": \"%s\", \"method\": \"%s\", \"sensors\": %d, \"z_max\": %.1f, "
           "\"cells_per_sensor\": %.1f, \"median_us\": %.1f, \"p90_us\": %.1f, "
           "\"frames\": %d}\n",
           bc->name, bc->method, N_SENSORS, (double)bc->z_max_m,
           (double)cells / ((double)total * N_SENSORS), *median_us,
           frame_us[frames * 9 / 10], (int)frames);
    fflush(stdout);
    return SM_OK;
}

static double case_median(const double *median, const char *name)
{
    int c;
    for (c = 0; c < N_CASES; c++)
        if (strcmp(CASES[c].name, name) == 0)
            return median[c];
    return 0.0;
}

/* Ratio a/b against its target, on stderr; skipped if a case did not run. */
static void ratio(const double *median, const char *a, const char *b,
                  const char *cmp, double target)
{
    double x = case_median(median, a), y = case_median(median, b), r;
    if (x <= 0.0 || y <= 0.0)
        return;
    r = x / y;
    fprintf(stderr, "%-8s / %-8s = %6.2f  (target %s %.1f: %s)\n", a, b, r, cmp,
            target, (cmp[0] == '<' ? r <= target : r >= target) ? "met" : "NOT met");
}

int main(int argc, char **argv)
{
    const char *only = NULL, *dump_path = NULL;
    int32_t frames = 0, warmup = 200;
    double median[N_CASES] = {0};
    FILE *dump = NULL;
    sim_world world;
    char err[256];
    int c, i;
    for (i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--case") == 0 && i + 1 < argc)
            only = argv[++i];
        else if (strcmp(argv[i], "--frames") == 0 && i + 1 < argc)
            frames = atoi(argv[++i]);
        else if (strcmp(argv[i], "--warmup") == 0 && i + 1 < argc)
            warmup = atoi(argv[++i]);
        else if (strcmp(argv[i], "--dump") == 0 && i + 1 < argc)
            dump_path = argv[++i];
        else {
            fprintf(stderr, "usage: %s [--case NAME] [--frames N] [--warmup N] "
                            "[--dump FILE]\n", argv[0]);
            return 2;
        }
    }
    if (frames < 0 || warmup < 0 || frames + warmup > MAX_FRAMES) {
        fprintf(stderr, "frames + warmup must be at most %d\n", MAX_FRAMES);
        return 2;
    }
    if (world_build(&world, err, sizeof err) != 0) {
        fprintf(stderr, "%s\n", err);
        return 1;
    }
    if (dump_path != NULL && (dump = fopen(dump_path, "wb")) == NULL) {
        perror(dump_path);
        return 1;
    }
    for (c = 0; c < N_CASES; c++) {
        if (only != NULL && strcmp(only, CASES[c].name) != 0)
            continue;
        if (run_case(&CASES[c], &world, warmup, frames > 0 ? frames : CASES[c].frames,
                     dump, &median[c]) != SM_OK)
            return 1;
    }
    if (dump != NULL)
        fclose(dump);
    if (case_median(median, "fm_z3") > 0.0)
        fprintf(stderr, "fm_z3 median %.1f us (target <= 100: %s)\n",
                case_median(median, "fm_z3"),
                case_median(median, "fm_z3") <= 100.0 ? "met" : "NOT met");
    ratio(median, "fm_z3", "ism_z3", "<=", 1.5);
    ratio(median, "alg1_z3", "fm_z3", ">=", 20.0);
    ratio(median, "fm_z6", "fm_z3", "<=", 5.0);
    sim_world_free(&world);
    return 0;
}
