/* The library built with SM_NO_ISM (the MCU budget image's build) against
 * the full build. Compiled twice from the same source, once with
 * -DSM_NO_ISM over a library built with it: each binary checks what its
 * build must do with SM_METHOD_ISM (SM_ERR_METHOD without the inverse
 * model, SM_OK with it) and prints the forward model's maps of one
 * scenario, a hash of the logits' bits per mapper configuration. The make
 * rule (test-no-ism) requires the two outputs to be identical. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "sonarmap.h"
#include "sim.h"

#define W 96
#define RES_M 0.1f
#define ROOM_M 2.6f  /* the room's walls: |x|, |y| = ROOM_M */

static float cells[W * W];
static sm_workspace ws;
static sm_mapper mapper;

#ifdef SM_NO_ISM
#define ISM_STATUS SM_ERR_METHOD
#else
#define ISM_STATUS SM_OK
#endif

static int failures;

static void expect(int got, int want, const char *what)
{
    if (got != want) {
        fprintf(stderr, "FAIL %s: %d, want %d\n", what, got, want);
        failures++;
    }
}

/* Along the beam from (x, y) at heading t to the square room's wall. */
static float wall_m(float x, float y, float t)
{
    float c = cosf(t), s = sinf(t), d = INFINITY;
    if (c > 1e-6f) d = fminf(d, (ROOM_M - x) / c);
    if (c < -1e-6f) d = fminf(d, (-ROOM_M - x) / c);
    if (s > 1e-6f) d = fminf(d, (ROOM_M - y) / s);
    if (s < -1e-6f) d = fminf(d, (-ROOM_M - y) / s);
    return d;
}

static unsigned long long map_hash(const sm_params *p, int subset)
{
    const sm_grid_config g = {.cells = cells, .n_cells = W * W, .width = W, .height = W,
                              .resolution_m = RES_M, .origin_x_m = -0.5f * W * RES_M,
                              .origin_y_m = -0.5f * W * RES_M};
    sm_rig rig;
    sim_rng rng = SIM_RNG_INIT(13);
    unsigned long long h = 1469598103934665603ull;
    int32_t f, k, occ = 0, free_cells = 0;
    sm_rig_paper12(&rig);
    expect(sm_mapper_init(&mapper, &g, &rig, p, &ws), SM_OK, "init fm");
    for (f = 0; f < 400; f++) {
        /* A loop around the room's middle, turning as it goes. */
        float a = 0.02f * (float)f;
        sm_pose pose = {1.5f * cosf(a), 1.2f * sinf(a), a + 1.0f};
        float ranges_m[12];
        int32_t index[12];
        for (k = 0; k < 12; k++) {
            const sm_sensor *s = &rig.sensor[k];
            float c = cosf(pose.theta_rad), sn = sinf(pose.theta_rad);
            float sx = pose.x_m + c * s->x_m - sn * s->y_m, sy = pose.y_m + sn * s->x_m + c * s->y_m;
            float z = INFINITY;
            int j;
            for (j = -4; j <= 4; j++) /* the nearest wall within the lobe, +-0.4 rad */
                z = fminf(z, wall_m(sx, sy, pose.theta_rad + s->yaw_rad + 0.1f * (float)j));
            z += 0.05f * (float)sim_rng_normal(&rng);
            double u = sim_rng_uniform(&rng);
            ranges_m[k] = u < 0.1 ? 5.0f : (u < 0.12 ? 0.01f : z); /* no echo, short */
            index[k] = 11 - k;
        }
        if (subset)
            expect(sm_mapper_update_subset(&mapper, &pose, index, ranges_m, 7 + f % 6), SM_OK,
                   "update_subset");
        else
            expect(sm_mapper_update(&mapper, &pose, ranges_m, 12), SM_OK, "update");
    }
    for (k = 0; k < W * W; k++) {
        unsigned char b[4];
        int j;
        occ += cells[k] > 0.5f;
        free_cells += cells[k] < -2.0f;
        memcpy(b, &cells[k], 4);
        for (j = 0; j < 4; j++)
            h = (h ^ b[j]) * 1099511628211ull;
    }
    /* A run that maps nothing proves nothing: walls (logit > 0.5) and free
     * space (< -2) both. */
    expect(occ > 10 && free_cells > 500, 1, "mapped walls and free space");
    return h;
}

int main(void)
{
    sm_params p, q;
    sm_rig rig;
    const sm_grid_config g = {.cells = cells, .n_cells = W * W, .width = W, .height = W,
                              .resolution_m = RES_M};
    int v;
    sm_rig_paper12(&rig);
    expect(sm_params_default(&p, SM_METHOD_ISM), ISM_STATUS, "sm_params_default(ISM)");
    expect(sm_params_default(&p, SM_METHOD_FM), SM_OK, "sm_params_default(FM)");
    q = p;
    q.method = SM_METHOD_ISM;
    expect(sm_params_check(&q), ISM_STATUS, "sm_params_check(ISM)");
    expect(sm_mapper_init(&mapper, &g, &rig, &q, &ws), ISM_STATUS, "sm_mapper_init(ISM)");
    for (v = 0; v < 5; v++) {
        q = p;
        if (v == 1)
            q.fm.failure_vs_evidence = 0;
        if (v == 2)
            q.fm.shadow_logit = 2.0f; /* fires often here */
        if (v == 3) {
            q.min_travel_m = 0.0f;
            q.min_turn_rad = 0.0f;
            q.prior_logit = -0.3f;
        }
        printf("fm config %d: %016llx\n", v, map_hash(&q, v == 4));
    }
    return failures != 0;
}
