/* build/bench_frame METHOD: one fixed frame (pose and twelve readings,
 * echoes and no-echoes) applied FRAMES times to a fresh 20 m x 20 m map,
 * for callgrind to count (tests/python/test_instructions.py):
 *
 *   valgrind --tool=callgrind --toggle-collect=sm_mapper_update \
 *       build/bench_frame fm
 *
 * counts only the mapper; divide by FRAMES (printed) for one frame. */
#include <stdio.h>
#include <string.h>

#include "sonarmap.h"

#define FRAMES 10
#define SIDE 200

static float cells[SIDE * SIDE];
static sm_workspace ws;

int main(int argc, char **argv)
{
    /* Walls at 1-2.5 m on some sides, open space (no echo) on others. */
    static const float ranges_m[12] = {1.2f, 1.25f, 2.4f, 1e9f, 1e9f, 2.9f,
                                       0.6f, 0.65f, 1e9f, 1.8f, 1.9f, 1e9f};
    const sm_pose pose = {10.03f, 9.96f, 0.3f};
    sm_mapper m;
    sm_rig rig;
    sm_params params;
    int method, f, rc;
    if (argc != 2 || (strcmp(argv[1], "fm") != 0 && strcmp(argv[1], "ism") != 0)) {
        fprintf(stderr, "usage: %s fm|ism\n", argv[0]);
        return 2;
    }
    method = strcmp(argv[1], "fm") == 0 ? SM_METHOD_FM : SM_METHOD_ISM;
    sm_rig_paper12(&rig);
    sm_params_default(&params, method);
    /* The same frame from one pose FRAMES times: the cost of an update,
     * not of the motion gate that would skip all but the first. */
    params.min_travel_m = params.min_turn_rad = 0.0f;
    rc = sm_mapper_init(&m, &(sm_grid_config){.cells = cells, .n_cells = SIDE * SIDE,
            .width = SIDE, .height = SIDE, .resolution_m = 0.1f}, &rig, &params, &ws);
    for (f = 0; f < FRAMES && rc == SM_OK; f++)
        rc = sm_mapper_update(&m, &pose, ranges_m, 12);
    if (rc != SM_OK) {
        fprintf(stderr, "%s\n", sm_strerror(rc));
        return 1;
    }
    printf("{\"method\": \"%s\", \"frames\": %d}\n", argv[1], FRAMES);
    return 0;
}
