/* The README's C example: a 20 m x 20 m map at 0.1 m in static memory,
 * one frame from the paper12 ring. Built and run by `make test`. */
#include <math.h>
#include <stdio.h>
#include "sonarmap.h"

static float cells[200 * 200];   /* the map: logits, yours */
static sm_workspace ws;          /* scratch for one update, yours */

int main(void)
{
    const sm_grid_config grid = {.cells = cells, .n_cells = 200 * 200,
                                 .width = 200, .height = 200, .resolution_m = 0.1f};
    sm_mapper mapper;
    sm_rig rig;
    sm_params params;
    sm_pose pose = {10.0f, 10.0f, 0.0f};          /* x, y (m), heading (rad) */
    float ranges_m[12] = {1.2f, 1.3f, INFINITY, 2.0f, 0.8f, 0.9f,
                          3.5f, 1.1f, 1.0f, 2.2f, 2.4f, 1.6f};
    int rc;

    sm_rig_paper12(&rig);
    sm_params_default(&params, SM_METHOD_FM);
    rc = sm_mapper_init(&mapper, &grid, &rig, &params, &ws);
    if (rc == SM_OK)
        rc = sm_mapper_update(&mapper, &pose, ranges_m, 12);
    if (rc != SM_OK) {
        fprintf(stderr, "sonarmap: %s\n", sm_strerror(rc));
        return 1;
    }
    printf("%llu readings applied, %llu without echo\n",
           (unsigned long long)mapper.stats.readings,
           (unsigned long long)mapper.stats.no_echo);
    return 0;
}
