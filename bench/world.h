/* The bench's synthetic world and the drive through it: a 70 m x 70 m
 * floor at 0.1 m with a corridor ring, pillars and doorways, and a route
 * round the corridor. Readings come from the simulator's sonar (sim/). */
#ifndef BENCH_WORLD_H
#define BENCH_WORLD_H

#include <stdint.h>
#include "sonarmap.h"
#include "sim.h"

#define WORLD_COLS 700
#define WORLD_ROWS 700
#define WORLD_RES_M 0.1f
#define WORLD_CELLS (WORLD_COLS * WORLD_ROWS)

/* Allocates and draws the world. 0, or -1 with a message in err. */
int world_build(sim_world *world, char *err, size_t err_len);

/* Robot pose of frame `frame` along the route (0.05 m per frame, heading
 * along the corridor with a slow wobble so cones meet the grid at every
 * angle). */
void world_pose(int32_t frame, sm_pose *robot);

#endif
