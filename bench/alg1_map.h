/* A mapping step through the paper's Algorithm 1 (ref/alg1.c, O(N^2),
 * double): the library rasterises and orders each cone, Algorithm 1 gives
 * P and dP/da, and the update is the library's (eq. 20: a_i += alpha *
 * clip(dP/da_i / P, +-grad_max), clamped to +-logit_max). The bench's
 * yardstick for the paper's own cost; never part of the library. */
#ifndef BENCH_ALG1_MAP_H
#define BENCH_ALG1_MAP_H

#include "sonarmap.h"

/* One frame of the forward model, sensor after sensor, on an initialised
 * mapper (method FM). Readings follow sm_mapper_update's rules (>= z_max
 * or +inf: no echo; below z_min: raised to it); the frame is assumed
 * valid. A reading with P = 0 in double is skipped, as the library does.
 * Returns SM_OK or the rasteriser's error. */
int alg1_map_frame(sm_mapper *m, const sm_pose *robot, const float *ranges_m);

#endif
