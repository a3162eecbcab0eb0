/* The bench's synthetic world, route and reading sampler (see world.h). */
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

static void fill_box(const sm_grid *w, float x0, float y0, float x1, float y1,
                     float value)
{
    int32_t c, r;
    for (r = 0; r < w->height; r++)
        for (c = 0; c < w->width; c++) {
            float x = ((float)c + 0.5f) * w->resolution_m;
            float y = ((float)r + 0.5f) * w->resolution_m;
            if (x >= x0 && x <= x1 && y >= y0 && y <= y1)
                w->cells[r * w->width + c] = value;
        }
}

/* The outline of the lo .. hi square, WALL_M thick. */
static void square_wall(const sm_grid *w, float lo, float hi)
{
    fill_box(w, lo, lo, hi, lo + WALL_M, 1.0f);
    fill_box(w, lo, hi - WALL_M, hi, hi, 1.0f);
    fill_box(w, lo, lo, lo + WALL_M, hi, 1.0f);
    fill_box(w, hi - WALL_M, lo, hi, hi, 1.0f);
}

int world_build(sm_grid *world, float *occupied)
{
    float t;
    int rc = sm_grid_init(world, &(sm_grid_config){.cells = occupied,
            .n_cells = WORLD_CELLS, .width = WORLD_COLS, .height = WORLD_ROWS,
            .resolution_m = WORLD_RES_M}, 0.0f);
    if (rc != SM_OK)
        return rc;
    square_wall(world, OUTER_M, 70.0f - OUTER_M);
    square_wall(world, INNER_M, 70.0f - INNER_M);
    for (t = 20.0f; t < 50.0f; t += 10.0f) {
        /* 1 m doorways in the inner wall, one per side every 10 m. */
        fill_box(world, t, INNER_M - 0.5f, t + 1.0f, INNER_M + 0.5f, 0.0f);
        fill_box(world, 70.0f - INNER_M - 0.5f, t, 70.0f - INNER_M + 0.5f,
                 t + 1.0f, 0.0f);
    }
    for (t = 17.0f; t < 54.0f; t += 6.0f) {
        /* 0.4 m pillars along two sides of the corridor, either side of
         * the route in turn. */
        float off = ((int)t % 12 == 5) ? 1.0f : -1.0f;
        fill_box(world, t, ROUTE_M + off - 0.2f, t + 0.4f, ROUTE_M + off + 0.2f, 1.0f);
        fill_box(world, 70.0f - ROUTE_M + off - 0.2f, t, 70.0f - ROUTE_M + off + 0.2f,
                 t + 0.4f, 1.0f);
    }
    return SM_OK;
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

/* xorshift64*: the bench's own generator, uniform in [0, 1). */
static double uniform(uint64_t *s)
{
    *s ^= *s >> 12;
    *s ^= *s << 25;
    *s ^= *s >> 27;
    return (double)((*s * 2685821657736338717ull) >> 11) / 9007199254740992.0;
}

static double gaussian(uint64_t *s)
{
    double u = uniform(s), v = uniform(s);
    return sqrt(-2.0 * log(1.0 - u)) * cos(6.283185307179586 * v);
}

void world_readings(const sm_grid *world, const sm_rig *rig,
                    const sm_pose *robot, sm_workspace *ws, uint64_t *rng,
                    float *ranges_m, int64_t *cells_total)
{
    /* The simulator's model differs from the mapper's on purpose
     * (DESIGN.md section 4): a wider lobe, 0.1 m range noise. */
    const double p_max = 0.95, sigma_phi_rad = 0.3, noise_m = 0.1;
    int32_t k, i;
    for (k = 0; k < rig->n_sensors; k++) {
        sm_pose sp;
        sm_cone cone;
        int32_t n;
        ranges_m[k] = INFINITY;
        sm_sensor_world_pose(&rig->sensor[k], robot, &sp);
        n = sm_cone_rasterize(world, &rig->sensor[k], &sp, ws);
        sm_workspace_cone(ws, &cone);
        *cells_total += n > 0 ? n : 0;
        for (i = 0; i < n; i++) {
            double b = cone.bearing_rad[i];
            double p = p_max * exp(-b * b / (2.0 * sigma_phi_rad * sigma_phi_rad));
            if (world->cells[cone.cell[i]] > 0.5f && uniform(rng) < p) {
                double z = cone.dist_m[i] + noise_m * gaussian(rng);
                ranges_m[k] = (float)(z > 0.0 ? z : 0.0);
                break;
            }
        }
    }
}
