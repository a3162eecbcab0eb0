/* Private helpers shared by the library's source files. Not installed. */
#ifndef SM_INTERNAL_H
#define SM_INTERNAL_H

#include <math.h>
#include "sonarmap.h"

/* Written by the _init functions; anything else in the field means the
 * caller skipped them (or the struct was overwritten). */
#define SM_GRID_MAGIC   0x534d4744u /* "SMGD" */
#define SM_MAPPER_MAGIC 0x534d4d50u /* "SMMP" */

#define SM_PI_F 3.14159265358979323846f

static inline int sm_finite(float v) { return isfinite(v) != 0; }

static inline int sm_grid_ready(const sm_grid *g)
{
    return g != NULL && g->magic == SM_GRID_MAGIC && g->cells != NULL;
}

static inline float sm_clampf(float v, float lo, float hi)
{
    return v < lo ? lo : (v > hi ? hi : v);
}

/* Smallest model noise accepted: below it the Gaussian's 1/sigma^2
 * overflows float32. */
#define SM_SIGMA_MIN_M 1.0e-6f

/* One reading of one sensor into the grid, cone already in ws (fm.c,
 * ism.c). Inputs assumed valid; z_m may be +inf. */
void sm_fm_apply(sm_grid *grid, const sm_fm_params *fm, float z_m,
                 float z_max_m, sm_workspace *ws, sm_stats *stats);
void sm_ism_apply(sm_grid *grid, const sm_ism_params *ism,
                  const sm_sensor *sensor, float z_m, sm_workspace *ws);

#endif
