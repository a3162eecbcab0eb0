/* The budget image: a Cortex-M4F program that calls the forward-model
 * mapper's API and nothing else of the library (sm_params_default,
 * sm_params_check, sm_mapper_init, sm_mapper_update, sm_mapper_update_subset).
 * Linked with --gc-sections, it holds exactly the library code a firmware
 * needs to map; mcu/budget.py counts those bytes from its link map against
 * the mapper's flash budget (docs/limits.md). Never run: the rig, the poses
 * and the readings come from the UART, so no call folds away. */
#include <stdint.h>
#include "sonarmap.h"
#include "platform.h"

static float cells[128 * 128];
static sm_workspace ws;
static sm_mapper mapper;

static void receive(void *dst, size_t n)
{
    uint8_t *p = dst;
    while (n > 0) {
        size_t got = mcu_uart_read(p, n);
        p += got;
        n -= got;
    }
}

int main(void)
{
    const sm_grid_config grid = {.cells = cells, .n_cells = sizeof cells / sizeof cells[0],
                                 .width = 128, .height = 128, .resolution_m = 0.1f,
                                 .origin_x_m = -6.4f, .origin_y_m = -6.4f};
    sm_rig rig;
    sm_params params;
    receive(&rig, sizeof rig);
    if (sm_params_default(&params, SM_METHOD_FM) != SM_OK || sm_params_check(&params) != SM_OK ||
        sm_mapper_init(&mapper, &grid, &rig, &params, &ws) != SM_OK)
        return 1;
    for (;;) {
        struct {
            sm_pose pose;
            int32_t n;
            int32_t index[SM_MAX_SENSORS];
            float ranges_m[SM_MAX_SENSORS];
        } in;
        receive(&in, sizeof in);
        if (in.n < 0)
            (void)sm_mapper_update_subset(&mapper, &in.pose, in.index, in.ranges_m, -in.n);
        else
            (void)sm_mapper_update(&mapper, &in.pose, in.ranges_m, in.n);
    }
}
