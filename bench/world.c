/* The bench's synthetic world and route (see world.h). */
#include <math.h>
#include "world.h"

/* Corridor ring: outer wall on the 10 m .. 60 m square, inner wall on the
 * 14 m .. 56 m square, so the route at 12 m has a wall 2 m to each side
 * and open corridor ahead (no echoes); doorways in the inner wall open
 * onto the empty hall. */
#define OUTER_M 10.0f
#define INNER_M 14.0f
#define ROUTE_M 12.0f
#define SIDE_M (70.0f - 2.0f * ROUTE_M)
#define WALL_M 0.2f
#define STEP_M 0.05f

static void fill_box(const sim_world *w, float x0, float y0, float x1, float y1,
                     uint8_t value)
{
    int32_t c, r;
    for (r = 0; r < w->height; r++)
        for (c = 0; c < w->width; c++) {
            float x = ((float)c + 0.5f) * w->resolution_m;
            float y = ((float)r + 0.5f) * w->resolution_m;
            if (x >= x0 && x <= x1 && y >= y0 && y <= y1)
                w->occupied[r * w->width + c] = value;
        }
}

/* The outline of the lo .. hi square, WALL_M thick. */
static void square_wall(const sim_world *w, float lo, float hi)
{
    fill_box(w, lo, lo, hi, lo + WALL_M, 1);
    fill_box(w, lo, hi - WALL_M, hi, hi, 1);
    fill_box(w, lo, lo, lo + WALL_M, hi, 1);
    fill_box(w, hi - WALL_M, lo, hi, hi, 1);
}

int world_build(sim_world *world, char *err, size_t err_len)
{
    float t;
    if (sim_world_alloc(world, WORLD_COLS, WORLD_ROWS, WORLD_RES_M, 0.0f, 0.0f, err, err_len) != 0)
        return -1;
    square_wall(world, OUTER_M, 70.0f - OUTER_M);
    square_wall(world, INNER_M, 70.0f - INNER_M);
    for (t = 20.0f; t < 50.0f; t += 10.0f) {
        /* 1 m doorways in the inner wall, one per side every 10 m. */
        fill_box(world, t, INNER_M - 0.5f, t + 1.0f, INNER_M + 0.5f, 0);
        fill_box(world, 70.0f - INNER_M - 0.5f, t, 70.0f - INNER_M + 0.5f,
                 t + 1.0f, 0);
    }
    for (t = 17.0f; t < 54.0f; t += 6.0f) {
        /* 0.4 m pillars along two sides of the corridor, either side of
         * the route in turn. */
        float off = ((int)t % 12 == 5) ? 1.0f : -1.0f;
        fill_box(world, t, ROUTE_M + off - 0.2f, t + 0.4f, ROUTE_M + off + 0.2f, 1);
        fill_box(world, 70.0f - ROUTE_M + off - 0.2f, t, 70.0f - ROUTE_M + off + 0.2f,
                 t + 0.4f, 1);
    }
    return 0;
}

void world_pose(int32_t frame, sm_pose *robot)
{
    float s = fmodf((float)frame * STEP_M, 4.0f * SIDE_M);
    int32_t side = (int32_t)(s / SIDE_M);
    float along = s - (float)side * SIDE_M;
    float lo = ROUTE_M, hi = 70.0f - ROUTE_M;
    switch (side) {
    case 0: robot->x_m = lo + along; robot->y_m = lo; break;
    case 1: robot->x_m = hi; robot->y_m = lo + along; break;
    case 2: robot->x_m = hi - along; robot->y_m = hi; break;
    default: robot->x_m = lo; robot->y_m = hi - along; break;
    }
    robot->theta_rad = (float)side * 1.5707963f + 0.4f * sinf(0.05f * (float)frame);
}
