/* The bench's synthetic world and the drive through it: a 70 m x 70 m
 * floor at 0.1 m with a corridor ring, pillars and doorways, a route round
 * the corridor, and sonar readings sampled from a forward model with the
 * bench's own generator (deterministic: same seed, same readings). */
#ifndef BENCH_WORLD_H
#define BENCH_WORLD_H

#include <stdint.h>
#include "sonarmap.h"

#define WORLD_COLS 700
#define WORLD_ROWS 700
#define WORLD_RES_M 0.1f
#define WORLD_CELLS (WORLD_COLS * WORLD_ROWS)

/* Fills `world` (a grid over `occupied`, WORLD_CELLS floats, 1 = occupied,
 * 0 = free). Returns SM_OK or the library's error. */
int world_build(sm_grid *world, float *occupied);

/* Robot pose of frame `frame` along the route (0.05 m per frame, heading
 * along the corridor with a slow wobble so cones meet the grid at every
 * angle). */
void world_pose(int32_t frame, sm_pose *robot);

/* One reading per sensor of `rig` at `robot`: each occupied cell of the
 * cone, nearest first, reflects with the simulator's p_hit (not the
 * mapper's); the first reflection gives d + N(0, 0.1 m), none gives +inf.
 * *cells_total grows by the cells of every cone. `rng` is the generator's
 * state (any non-zero value). */
void world_readings(const sm_grid *world, const sm_rig *rig,
                    const sm_pose *robot, sm_workspace *ws, uint64_t *rng,
                    float *ranges_m, int64_t *cells_total);

#endif
