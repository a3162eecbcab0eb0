/* Firmware-style main for a Cortex-M4F: frames arrive on UART0, are
 * decoded, and map a 12.8 m x 12.8 m window at 0.1 m that follows the
 * robot. All memory is static and sized at compile time; nothing is
 * allocated. Built for qemu's mps2-an386 board by `make mcu`
 * (build/mcu/firmware.elf); `make mcu-report` states its flash, RAM and
 * stack. Port it by replacing mcu/uart.c with your board's UART. */
#include <stdint.h>
#include "sonarmap.h"
#include "platform.h"

#define WIN 128                     /* cells a side */
#define RES_M 0.1f

/* The window, 64 KiB of logits. With spare rows
 * (cells[WIN * (WIN + 32)]) most shifts write only the cells that scroll
 * in; without them each shift is one 64 KiB memmove, ~0.3 ms, which the
 * margin below makes rare (every 0.8 m of travel). */
static float cells[128 * 128];
static sm_workspace ws;             /* scratch for one update */
static sm_mapper mapper;
static sm_decoder decoder;

#define FOLLOW_MARGIN_CELLS 8       /* 3.25 m of sonar reach + 0.8 m < 6.4 m */

static void map_frame(const sm_frame *frame)
{
    sm_pose pose;
    float ranges_m[SM_FRAME_MAX_SENSORS];
    int n = sm_frame_unpack(frame, &pose, ranges_m, SM_FRAME_MAX_SENSORS);
    if (n < 0)
        return;
    /* Keep the robot near the centre, then map; a frame with a bad pose
     * or sensor count is refused and counted in mapper.stats.rejected. */
    if (sm_grid_follow(&mapper.grid, cells, sizeof cells / sizeof cells[0], pose.x_m,
                       pose.y_m, FOLLOW_MARGIN_CELLS, mapper.params.prior_logit,
                       NULL, NULL) == SM_OK)
        (void)sm_mapper_update(&mapper, &pose, ranges_m, n);
}

int main(void)
{
    /* The robot starts at the window's centre, (0, 0) of odometry. */
    const sm_grid_config grid = {.cells = cells, .n_cells = sizeof cells / sizeof cells[0],
                                 .width = WIN, .height = WIN, .resolution_m = RES_M,
                                 .origin_x_m = -0.5f * WIN * RES_M,
                                 .origin_y_m = -0.5f * WIN * RES_M};
    sm_rig rig;
    sm_params params;
    sm_rig_paper12(&rig);
    sm_params_default(&params, SM_METHOD_FM);
    if (sm_mapper_init(&mapper, &grid, &rig, &params, &ws) != SM_OK ||
        sm_decoder_init(&decoder) != SM_OK) {
        mcu_write("sonarmap: init failed\n");
        mcu_exit(1);
    }
    for (;;) {
        uint8_t rx[64];
        const uint8_t *p = rx;
        size_t n = mcu_uart_read(rx, sizeof rx), used;
        sm_frame frame;
        while (sm_decoder_feed(&decoder, p, n, &used, &frame) == 1) {
            map_frame(&frame);
            p += used;
            n -= used;
        }
    }
}
