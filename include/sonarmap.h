/*
 * sonarmap.h -- occupancy-grid mapping for wide-beam sonar rings.
 *
 * One header, the whole public API. libsonarmap is C99, float32, and never
 * allocates: the grid's cells and a scratch workspace belong to the caller
 * (a static array on a microcontroller, a numpy buffer on a host). No
 * function keeps state outside the objects you pass it, so two mappers in
 * two threads never interfere.
 *
 * Two mapping methods share one grid and one cone rasteriser:
 *   - SM_METHOD_FM:  gradient ascent on the likelihood of a forward sensor
 *                    model (Ma et al., "Real Time Probabilistic Mapping for
 *                    Sonar Sensor by Optimization"), with an exact O(N)
 *                    gradient instead of the paper's O(N^2) Algorithm 1.
 *   - SM_METHOD_ISM: the classic inverse-sensor-model log-odds update
 *                    (Elfes/Moravec), the baseline the paper compares with.
 *
 * Units: metres, radians, seconds. Map cells hold logits (log-odds,
 * a = log(p / (1 - p))). Angles are counter-clockwise from the world x axis.
 * Row 0 of the grid is the row at the lowest y.
 *
 * Errors: every function that can fail returns an int: SM_OK (0) or a
 * negative sm_status. On failure nothing the caller owns is modified
 * unless the comment says otherwise. sm_strerror() names each code.
 */
#ifndef SONARMAP_H
#define SONARMAP_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ---- Version ---------------------------------------------------------- */

/* Major changes break the API or the wire format; minor ones add to it. */
#define SM_VERSION_MAJOR 0
#define SM_VERSION_MINOR 1

/* ---- Compile-time limits ---------------------------------------------- */
/* Override with -D on the compiler line; the library, the Python bindings
 * and your code must agree, so build them all with the same values. */

/* Most sensors in one rig. Sets the size of sm_rig and of a decoded frame.
 * 32 covers a Pioneer with front and rear rings plus spares. */
#ifndef SM_MAX_SENSORS
#define SM_MAX_SENSORS 32
#endif

/* Most grid cells inside one sensor cone. Sets the workspace size
 * (sm_workspace, 40 bytes per cell). A 90 degree cone of 3 m at 0.1 m
 * has about 710 cells; at 6 m about 2830. Lower it on small targets:
 * sm_rig_check() rejects cones that could exceed it. */
#ifndef SM_MAX_CONE_CELLS
#define SM_MAX_CONE_CELLS 4096
#endif

/* Distance bins of the rasteriser's counting sort (a cone of n cells uses
 * up to 2n). More bins make the final insertion pass shorter; each costs
 * 2 bytes of workspace. By default one per cone cell. */
#ifndef SM_MAX_DIST_BINS
#define SM_MAX_DIST_BINS SM_MAX_CONE_CELLS
#endif

/* Accepted ranges of the geometry inputs. Values outside are refused with
 * an error code, never clamped, so that every float32 quantity the library
 * derives (squares, areas, cone bounds, cell indices) is finite and exact
 * enough; docs/limits.md derives each bound. World coordinates (a grid's
 * corners, robot and sensor poses) must lie within SM_WORLD_MAX_CELLS cells
 * of the world origin, |v| <= SM_WORLD_MAX_CELLS * resolution_m: there
 * float32 places a point to better than 1/32 cell (0.1 m cells: +-26.2 km,
 * to 2 mm). Beyond it, whole cells would be lost to rounding. */
#define SM_RESOLUTION_MIN_M 1.0e-3f  /* smallest cell side, metres */
#define SM_RESOLUTION_MAX_M 100.0f   /* largest cell side, metres */
#define SM_RANGE_MAX_M      100.0f   /* largest sensor z_max, metres */
#define SM_MOUNT_MAX_M      10.0f    /* largest |x|, |y| of a sensor mount */
#define SM_WORLD_MAX_CELLS  262144   /* 2^18 cells each way of the origin */

/* Largest range the native frame format can carry, in millimetres; the
 * value SM_FRAME_NO_ECHO_MM itself means "no echo" (REP-117's +inf). */
#define SM_FRAME_NO_ECHO_MM 0xFFFF

/* ---- Status codes ----------------------------------------------------- */

/* --- cdef begin --- (the Python bindings read the header from here) */

typedef enum sm_status {
    SM_OK               =   0, /* success */
    SM_ERR_NULL         =  -1, /* a required pointer was NULL */
    SM_ERR_NOT_INIT     =  -2, /* grid or mapper not initialised by its _init */
    SM_ERR_ARG          =  -3, /* a numeric argument is outside its range */
    SM_ERR_BUFFER       =  -4, /* a caller buffer is too small */
    SM_ERR_GRID         =  -5, /* impossible grid geometry */
    SM_ERR_SENSOR_COUNT =  -6, /* rig or frame sensor count is wrong */
    SM_ERR_CONE_ANGLE   =  -7, /* cone angle <= 0 or > pi, or not finite */
    SM_ERR_Z_RANGE      =  -8, /* z_min < 0, or z_max <= z_min, or not finite */
    SM_ERR_CONE_TOO_BIG =  -9, /* cone may hold more than SM_MAX_CONE_CELLS */
    SM_ERR_P_HIT        = -10, /* sensor model: p_hit outside (0, 1], sigma < 1e-6,
                                  or failure probabilities out of range */
    SM_ERR_PARAM        = -11, /* mapper parameter invalid */
    SM_ERR_POSE         = -12, /* pose has a NaN or an infinity */
    SM_ERR_READING      = -13, /* range is NaN or negative */
    SM_ERR_METHOD       = -14, /* unknown mapping method */
    SM_ERR_FRAME_SHORT  = -15, /* frame buffer ends before the frame does */
    SM_ERR_FRAME_SYNC   = -16, /* no sync marker where a frame must start */
    SM_ERR_FRAME_VERSION= -17, /* frame version not supported */
    SM_ERR_FRAME_LENGTH = -18, /* length field impossible for its version */
    SM_ERR_FRAME_CRC    = -19  /* CRC-16 does not match */
} sm_status;

/* Static, human-readable text for a status code ("unknown status" for
 * codes this library never returns). Never NULL. */
const char *sm_strerror(int status);

/* ---- Grid ------------------------------------------------------------- */

/* A rectangular grid of logits in caller-owned memory. Row-major; cell
 * (col, row) covers world x in [origin_x + col*res, origin_x + (col+1)*res)
 * and likewise for y, so row 0 is at the lowest y. Fill it with
 * sm_grid_init(); treat the fields as read-only afterwards. */
typedef struct sm_grid {
    float *cells;          /* width*height logits, owned by the caller */
    int32_t width;         /* cells along x */
    int32_t height;        /* cells along y */
    float resolution_m;    /* cell side, metres */
    float origin_x_m;      /* world x of the grid's lower-left corner */
    float origin_y_m;      /* world y of the grid's lower-left corner */
    uint32_t magic;        /* set by sm_grid_init(); detects uninitialised use */
} sm_grid;

/* Where a grid lives and what it covers (littlefs' lfs_config: fill it with
 * designated initialisers). The cells stay the caller's. */
typedef struct sm_grid_config {
    float *cells;          /* width*height logits, owned by the caller */
    size_t n_cells;        /* capacity of cells, in floats */
    int32_t width;         /* cells along x, >= 1 */
    int32_t height;        /* cells along y, >= 1; width*height < 2^31 */
    float resolution_m;    /* cell side, [SM_RESOLUTION_MIN_M, SM_RESOLUTION_MAX_M] */
    float origin_x_m;      /* world x of the lower-left corner */
    float origin_y_m;      /* world y of the lower-left corner */
} sm_grid_config;

/* Binds cfg->cells to `grid` and sets every cell to prior_logit (finite).
 * Both corners must lie in the world range (SM_WORLD_MAX_CELLS).
 * Returns SM_OK, SM_ERR_NULL, SM_ERR_BUFFER (n_cells too small) or
 * SM_ERR_GRID (geometry); on failure `grid` and the cells are untouched. */
int sm_grid_init(sm_grid *grid, const sm_grid_config *cfg, float prior_logit);

int sm_grid_fill(sm_grid *grid, float prior_logit);

/* World point -> col/row of the grid cell containing it. Returns SM_OK,
 * SM_ERR_NULL, SM_ERR_NOT_INIT or SM_ERR_ARG (outside the grid or not
 * finite); col/row are written only on SM_OK. */
int sm_grid_world_to_cell(const sm_grid *grid, float x_m, float y_m,
                          int32_t *col, int32_t *row);

/* Cell -> world coordinates of its centre. Returns SM_OK, SM_ERR_NULL,
 * SM_ERR_NOT_INIT or SM_ERR_ARG (cell outside the grid). */
int sm_grid_cell_to_world(const sm_grid *grid, int32_t col, int32_t row,
                          float *x_m, float *y_m);

/* Occupancy probabilities sigmoid(logit) of every cell into out[] (the
 * grid's width*height floats, same layout). Returns SM_OK, SM_ERR_NULL,
 * SM_ERR_NOT_INIT or SM_ERR_BUFFER. */
int sm_grid_probability(const sm_grid *grid, float *out, size_t n_out);

/* ---- Rig: the sonar ring ---------------------------------------------- */

/* One sonar transducer. The chance that an occupied cell at bearing phi
 * off the axis and distance d reflects the beam is
 *     p_hit = p_max * exp(-phi^2 / (2 sigma_phi^2)) * exp(-falloff * d).
 * Failure modes of the forward model (docs/model.md): a reading is a
 * no-echo regardless of the cone with probability p_miss (dropout,
 * specular escape), uniform over [z_min, z_max) with probability p_random
 * (cross-talk, spikes), and follows the cone model otherwise. */
typedef struct sm_sensor {
    float x_m;             /* mount in the robot frame (x forward), |x| <= SM_MOUNT_MAX_M */
    float y_m;             /* mount in the robot frame (y left), |y| <= SM_MOUNT_MAX_M */
    float yaw_rad;         /* beam axis in the robot frame */
    float cone_rad;        /* full opening angle, in (0, pi] */
    float z_min_m;         /* shortest reading; shorter ones are raised to it */
    float z_max_m;         /* longest reading, <= SM_RANGE_MAX_M; >= z_max: no echo */
    float p_max;           /* p_hit on the axis, in (0, 1] */
    float sigma_phi_rad;   /* angular width of p_hit, >= 1e-6 */
    float falloff_per_m;   /* range falloff rate of p_hit, >= 0 (0 = none) */
    float p_miss;          /* no-echo probability, in [0, 1) */
    float p_random;        /* random-reading probability, >= 0, p_miss + p_random < 1 */
} sm_sensor;

typedef struct sm_rig {
    int32_t n_sensors;     /* 1 .. SM_MAX_SENSORS */
    sm_sensor sensor[SM_MAX_SENSORS];
} sm_rig;

/* Fills `rig` with the default ring `paper12`: 12 sensors every 30 degrees
 * on a 0.25 m circle facing outwards, 90 degree cones, 0.1-3 m, as the
 * paper's experiments (its Fig. 3 is not in the text; this is our reading);
 * p_hit (tuned, experiments/RESULTS.md): p_max 0.59, sigma_phi 0.464 rad, no falloff;
 * failure terms p_miss 0.1, p_random 0.02 (docs/model.md).
 * Returns SM_OK or SM_ERR_NULL. */
int sm_rig_paper12(sm_rig *rig);

/* Checks a rig against a grid resolution: sensor count, each cone angle,
 * range limits, p_hit model and failure probabilities, and that no cone can hold more than
 * SM_MAX_CONE_CELLS cells at that resolution. Returns SM_OK or the first
 * failing code (SM_ERR_NULL, SM_ERR_SENSOR_COUNT, SM_ERR_CONE_ANGLE,
 * SM_ERR_Z_RANGE, SM_ERR_P_HIT, SM_ERR_CONE_TOO_BIG, SM_ERR_ARG for a
 * resolution or mount outside its range); z_max above SM_RANGE_MAX_M is
 * SM_ERR_Z_RANGE; *bad_sensor (may be NULL) gets the index of the
 * offending sensor, or -1. */
int sm_rig_check(const sm_rig *rig, float resolution_m, int32_t *bad_sensor);

/* Upper bound on the cells of one cone at a resolution: the sector grown
 * by half a cell diagonal (Steiner's formula), divided by a cell's area.
 * Returns the bound (>= 0; INT32_MAX if larger) or SM_ERR_ARG for a cone
 * outside (0, pi], z_max outside (0, SM_RANGE_MAX_M] or a resolution
 * outside [SM_RESOLUTION_MIN_M, SM_RESOLUTION_MAX_M]. */
int32_t sm_cone_cells_bound(float cone_rad, float z_max_m, float resolution_m);

/* A pose in the world (robot or sensor): position and heading. */
typedef struct sm_pose {
    float x_m;
    float y_m;
    float theta_rad;       /* heading, counter-clockwise from world x */
} sm_pose;

/* ---- Workspace -------------------------------------------------------- */

/* Bytes of one workspace: 40 per cone cell, 2 per distance bin (rounded up
 * to 4), 12 per sensor, and 4 (docs/limits.md, checked by mcu/budget.py). */
#define SM_WORKSPACE_WORDS (10 * SM_MAX_CONE_CELLS + (SM_MAX_DIST_BINS + 2) / 2 + 3 * SM_MAX_SENSORS + 1)
#define SM_WORKSPACE_BYTES (4 * SM_WORKSPACE_WORDS)

/* Scratch memory for one update, owned by the caller and opaque: declare
 * one `static sm_workspace ws;` per mapper. Nothing carries over between
 * calls; sm_workspace_cone() shows the last cone. */
typedef struct sm_workspace {
    uint32_t opaque[SM_WORKSPACE_WORDS];
} sm_workspace;

/* A cone as the rasteriser left it in a workspace: n_cells cells in beam
 * order. The pointers look into the workspace, valid until its next use. */
typedef struct sm_cone {
    const int32_t *cell;        /* grid index of each cell */
    const float *dist_m;        /* distance from the sensor */
    const float *bearing_rad;   /* |angle| off the beam axis */
    const float *p_hit;         /* the sensor's p_hit of the cell */
    int32_t n_cells;
} sm_cone;

/* Fills *cone with the last cone rasterised in ws (by sm_cone_rasterize or
 * an update; 0 cells before any). Returns n_cells or SM_ERR_NULL. */
int sm_workspace_cone(const sm_workspace *ws, sm_cone *cone);

/* ---- Poses and the cone rasteriser ----------------------------------- */

/* World pose of `sensor` mounted on a robot at `robot`; out->theta_rad
 * is wrapped to [-pi, pi] (so the trig of an update never needs long
 * argument reduction, see mcu/budget.py). Returns SM_OK,
 * SM_ERR_NULL or SM_ERR_POSE (robot pose not finite); `out` is untouched
 * on failure. */
int sm_sensor_world_pose(const sm_sensor *sensor, const sm_pose *robot,
                         sm_pose *out);

/* Collects the cells of one cone: every grid cell whose centre lies within
 * z_max of the sensor and within half the cone angle of its axis, clipped
 * to the grid, sorted by distance, ties broken by |bearing| and then by
 * cell index, into ws (read it with sm_workspace_cone). A cone that
 * leaves the grid is clipped, not rejected.
 * Returns the number of cells (>= 0), or SM_ERR_NULL, SM_ERR_NOT_INIT,
 * SM_ERR_POSE (sensor pose not finite or outside the world range),
 * SM_ERR_ARG (z_max outside [0, SM_RANGE_MAX_M], cone angle outside
 * (0, pi]) or SM_ERR_CONE_TOO_BIG (more than SM_MAX_CONE_CELLS cells;
 * sm_rig_check() rules this out in advance);
 * on failure ws holds an empty cone. Check the rest of the sensor with
 * sm_rig_check(). */
int sm_cone_rasterize(const sm_grid *grid, const sm_sensor *sensor,
                      const sm_pose *sensor_pose, sm_workspace *ws);

/* ---- Forward sensor model --------------------------------------------- */

/* Likelihood P(z | cone) and its exact gradient dP/da_i for one cone whose
 * n cells are given in beam order (nearest first): logit[i] = a_i,
 * p_hit[i], dist_m[i]. With r_i = sigmoid(a_i), q_i = p_hit_i r_i,
 * g_i = exp(-(z - d_i)^2 / (2 sigma^2)) / sqrt(2 pi sigma^2) (eq. 12) and
 * free = (z >= z_max):
 *     T_n = free,  T_i = q_i g_i + (1 - q_i) T_{i+1},  P = T_0
 *     U_0 = 1,     U_{i+1} = U_i (1 - q_i)
 *     dP/da_i = p_hit_i U_i (g_i - T_{i+1}) r_i (1 - r_i)
 * which equals the paper's eqs. 13-17 in O(n). z may be +inf (no echo).
 * n may be 0 (P = free). dP_da[] receives n floats; *likelihood gets P.
 * Returns SM_OK, SM_ERR_NULL, SM_ERR_BUFFER (n < 0 or > SM_MAX_CONE_CELLS),
 * SM_ERR_READING (z NaN or negative), SM_ERR_ARG (sigma or z_max not
 * positive and finite, a logit or distance not finite, p_hit outside
 * [0, 1]); outputs untouched on failure. */
int sm_fm_cone_gradient(const float *logit, const float *p_hit,
                        const float *dist_m, int32_t n, float z_m,
                        float z_max_m, float sigma_m, float *dP_da,
                        float *likelihood);

/* The update direction of gradient ascent on log P for the same cone:
 * ratio[i] = (1/P) dP/da_i, and *log_likelihood = log P, computed without
 * underflow when P is far below FLT_MIN (a no-echo reading through a long
 * unexplored cone has P = prod(1 - q_i), easily 1e-40). The linear passes
 * above serve when P >= 1e-20; below that a log-domain pass gives
 *     ratio_i = s_i w_i - p_i r_i s_i W_{>i} / (1 - q_i)
 * with s = 1 - r, w_i the share of P explained by cell i and W_{>i} the
 * share explained beyond it. If nothing can explain z (P = 0 exactly, e.g.
 * every p_hit 0), *log_likelihood is -inf and ratio[] is all 0.
 * Same arguments and returns as sm_fm_cone_gradient. */
int sm_fm_cone_ratio(const float *logit, const float *p_hit,
                     const float *dist_m, int32_t n, float z_m,
                     float z_max_m, float sigma_m, float *ratio,
                     float *log_likelihood);

/* The same cone under the sensor's failure mixture, the likelihood the
 * mapper climbs: P' = c + w P with w = 1 - p_miss - p_random and
 * c = p_miss for a no-echo (z >= z_max), c = p_random / (z_max - z_min)
 * for an echo. ratio[i] = d log P' / da_i = (w P / P') (1/P) dP/da_i,
 * *log_likelihood = log P'; exact in logs however small P is. z_min,
 * z_max, p_miss and p_random come from `sensor`. Returns as
 * sm_fm_cone_ratio, plus SM_ERR_NULL for no sensor, SM_ERR_Z_RANGE and
 * SM_ERR_P_HIT for its range limits and failure probabilities. */
int sm_fm_cone_mixture(const float *logit, const float *p_hit,
                       const float *dist_m, int32_t n, float z_m,
                       const sm_sensor *sensor, float sigma_m, float *ratio,
                       float *log_likelihood);

/* ---- Mapper ----------------------------------------------------------- */

typedef enum sm_method {
    SM_METHOD_FM  = 0,     /* forward model, gradient ascent (the paper) */
    SM_METHOD_ISM = 1      /* inverse sensor model, log-odds (baseline) */
} sm_method;

/* Forward-model update: a_i += learning_rate * clip(d log P'/da_i,
 * +-grad_max), then |a_i| <= logit_max, P' the sensor's failure mixture
 * (sm_fm_cone_mixture; Algorithm 1 when p_miss = p_random = 0). With
 * failure_vs_evidence = 1, cells at the prior do not block the beam in the
 * mixture's weight, so unexplored space is still mapped (docs/model.md). */
typedef struct sm_fm_params {
    float sigma_m;         /* range noise delta of the model (paper: 0.05) */
    float learning_rate;   /* alpha (paper: 30) */
    float grad_max;        /* clip of (1/P) dP/da, > 0 */
    float logit_max;       /* logit clamp, in (0, 80]; 9 keeps sigmoid off 0 and 1 */
    int32_t failure_vs_evidence; /* 1: failure terms weigh against the map's evidence */
} sm_fm_params;

/* Inverse-model update on the same cone: cells nearer than z - width/2 get
 * l_free * w, cells within width/2 of z get l_occ * w, cells beyond are
 * untouched; w = exp(-phi^2 / (2 sigma_phi^2)) of the sensor. A no-echo
 * clears (l_free) up to min(no_echo_clear_m, z_max) if clear_on_no_echo;
 * no cell farther than free_max_m ever gets l_free. +inf: no cap. */
typedef struct sm_ism_params {
    float l_occ;           /* logit added for an echo cell (> 0) */
    float l_free;          /* logit added for a cell the beam crossed (< 0) */
    float hit_width_m;     /* thickness of the echo arc, > 0 */
    float logit_min;       /* clamp, < 0 (OctoMap: -2) */
    float logit_max;       /* clamp, > 0 (OctoMap: 3.5) */
    int32_t clear_on_no_echo; /* 1: a no-echo reading clears (0: it moves nothing) */
    float no_echo_clear_m; /* > 0 or +inf: how far a no-echo clears */
    float free_max_m;      /* > 0 or +inf: no free update beyond this range */
} sm_ism_params;

/* Both methods: a sensor's reading is applied only if the robot has moved
 * at least min_travel_m (straight-line distance) or turned at least
 * min_turn_rad since that sensor's last applied reading, or that sensor
 * has none yet. 0 turns a criterion off; with both off every reading is
 * applied. Skipped readings count in stats.stationary (docs/model.md). */
typedef struct sm_params {
    int32_t method;        /* an sm_method */
    float prior_logit;     /* every cell's starting logit (0 = p 0.5) */
    float min_travel_m;    /* >= 0, finite */
    float min_turn_rad;    /* in [0, pi] */
    sm_fm_params fm;
    sm_ism_params ism;
} sm_params;

/* Fills `params` with the library defaults for `method` (both sub-structs
 * are filled either way). Returns SM_OK, SM_ERR_NULL or SM_ERR_METHOD. */
int sm_params_default(sm_params *params, int32_t method);

/* Checks every field of `params`. Returns SM_OK, SM_ERR_NULL,
 * SM_ERR_METHOD or SM_ERR_PARAM. */
int sm_params_check(const sm_params *params);

/* Counters a mapper keeps; never reset by the library. */
typedef struct sm_stats {
    uint64_t frames;       /* frames accepted (their readings applied or gated) */
    uint64_t rejected;     /* calls refused for bad input (map untouched) */
    uint64_t readings;     /* sensor readings applied */
    uint64_t no_echo;      /* readings >= z_max or +inf */
    uint64_t short_reads;  /* readings below z_min, raised to z_min */
    uint64_t underflow;    /* forward-model readings skipped: no cell of the
                              cone can explain them (P = 0 even in logs) */
    uint64_t empty_cones;  /* readings whose cone lies wholly off the grid */
    uint64_t stationary;   /* readings skipped: robot had not moved since that
                              sensor's last applied reading (sm_params) */
} sm_stats;

/* A grid, a rig, parameters and a workspace bound together. All memory is
 * the caller's: `cells` and `ws` must outlive the mapper. Treat the fields
 * as read-only; `stats` is yours to read at any time. */
typedef struct sm_mapper {
    sm_grid grid;
    sm_rig rig;
    sm_params params;
    sm_workspace *ws;
    sm_stats stats;
    sm_pose last_pose[SM_MAX_SENSORS]; /* robot pose at each sensor's last
                                          applied reading; x_m NaN: none yet */
    uint32_t magic;
} sm_mapper;

/* Sets up a mapper on the grid `grid` describes (as sm_grid_init), every
 * cell at params->prior_logit; copies the rig and params after
 * sm_rig_check() and sm_params_check(). Returns SM_OK or the first
 * failing code; on failure `mapper` and the cells are untouched. */
int sm_mapper_init(sm_mapper *mapper, const sm_grid_config *grid, const sm_rig *rig,
                   const sm_params *params, sm_workspace *ws);

/* Applies one frame: robot pose and one range per sensor, in rig order,
 * metres. A range >= the sensor's z_max or +inf means no echo; a range
 * below z_min is raised to z_min (counted in stats.short_reads). Sensors
 * are applied one after another (the paper's Algorithm 1), each only if
 * the robot moved since its last applied reading (sm_params).
 * Everything is validated first: on failure the map is bit for bit as it
 * was and only stats.rejected changes.
 * Returns SM_OK, SM_ERR_NULL, SM_ERR_NOT_INIT, SM_ERR_SENSOR_COUNT
 * (n_ranges != rig size), SM_ERR_POSE (robot or sensor pose not finite or
 * outside the world range, SM_WORLD_MAX_CELLS) or SM_ERR_READING
 * (a range NaN or negative). */
int sm_mapper_update(sm_mapper *mapper, const sm_pose *robot_pose,
                     const float *ranges_m, int32_t n_ranges);

/* Applies a subset of the rig's sensors (protocols such as ARCOS report
 * only the sonars that fired): sensor_index[k] names the sensor of
 * ranges_m[k]. Same rules and returns as sm_mapper_update, plus
 * SM_ERR_SENSOR_COUNT for an index outside the rig. n may be 0. The
 * motion gate is per sensor, so subsets and full frames gate alike. */
int sm_mapper_update_subset(sm_mapper *mapper, const sm_pose *robot_pose,
                            const int32_t *sensor_index,
                            const float *ranges_m, int32_t n);

/* ---- Native wire frames ----------------------------------------------- */
/* One frame per ring firing, little-endian, CRC-16/CCITT-FALSE; layout,
 * resynchronisation rule and test vectors in docs/protocol.md. The codec
 * is heap-free and keeps its state in the caller's sm_decoder, so
 * firmware can link it without the mapper. */

#define SM_FRAME_VERSION 1
#define SM_FRAME_MAX_SENSORS 32
#define SM_FRAME_HEADER_BYTES 30
#define SM_FRAME_MAX_BYTES 96       /* header + 2 * 32 ranges + CRC */
#define SM_FRAME_SYNC0 0xAA
#define SM_FRAME_SYNC1 0x55

/* Flag bits; the others are sent as 0 and ignored by readers. */
#define SM_FRAME_FLAG_POSE_VALID 0x01 /* pose fields hold odometry */
#define SM_FRAME_FLAG_SIMULATED  0x02 /* sent by firmware_sim */
#define SM_FRAME_FLAG_ODOM_RESET 0x04 /* odometry restarted since last frame */

typedef struct sm_frame {
    uint32_t seq;            /* +1 per frame sent, wraps */
    uint64_t timestamp_us;   /* sender's clock, microseconds */
    int32_t x_mm;            /* robot pose in the odometry frame */
    int32_t y_mm;
    int32_t theta_urad;      /* heading, microradians */
    uint8_t flags;           /* SM_FRAME_FLAG_* */
    uint8_t n_sensors;       /* 1 .. SM_FRAME_MAX_SENSORS */
    uint16_t range_mm[SM_FRAME_MAX_SENSORS]; /* SM_FRAME_NO_ECHO_MM: none */
} sm_frame;

/* Total bytes of a frame with n_sensors ranges (32 + 2 n), or
 * SM_ERR_SENSOR_COUNT for n outside 1 .. SM_FRAME_MAX_SENSORS. */
int sm_frame_size(int32_t n_sensors);

/* CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection) of n
 * bytes; "123456789" gives 0x29B1. */
uint16_t sm_crc16(const uint8_t *data, size_t n);

/* Writes one frame into buf. Returns the bytes written, or SM_ERR_NULL,
 * SM_ERR_SENSOR_COUNT, SM_ERR_BUFFER (cap < sm_frame_size). */
int sm_frame_encode(const sm_frame *frame, uint8_t *buf, size_t cap);

/* Decodes the frame that starts at buf[0] (no scanning). Returns the
 * frame's size in bytes, or SM_ERR_FRAME_SHORT (len too short to tell or
 * to hold it), SM_ERR_FRAME_SYNC, SM_ERR_FRAME_VERSION,
 * SM_ERR_FRAME_LENGTH (length byte and sensor count disagree),
 * SM_ERR_FRAME_CRC or SM_ERR_NULL; *frame untouched on failure. */
int sm_frame_decode(const uint8_t *buf, size_t len, sm_frame *frame);

/* Frame -> mapper inputs: pose in metres and radians, ranges in metres
 * with SM_FRAME_NO_ECHO_MM as +inf. Returns n_sensors, or SM_ERR_NULL,
 * SM_ERR_SENSOR_COUNT or SM_ERR_BUFFER (cap < n_sensors). */
int sm_frame_to_reading(const sm_frame *frame, sm_pose *pose,
                        float *ranges_m, size_t cap);

/* Mapper-style inputs -> frame fields (pose, ranges; rounds to mm and
 * microradians; ranges of 65.535 m and more, and +inf, become no echo).
 * Returns SM_OK, SM_ERR_NULL, SM_ERR_SENSOR_COUNT, SM_ERR_POSE (NaN, inf,
 * a position beyond +-2147 km or a heading beyond +-2147 rad: wrap
 * odometry headings first) or SM_ERR_READING (NaN or negative range); the
 * frame's seq, timestamp and flags are left to the caller. */
int sm_frame_from_reading(sm_frame *frame, const sm_pose *pose,
                          const float *ranges_m, int32_t n_sensors);

/* A streaming decoder: bytes in any chunking in, frames out. After a bad
 * frame it rescans from the byte after the false start, so a frame
 * hidden behind garbage or a corrupted frame is still found. */
typedef struct sm_decoder {
    uint8_t buf[SM_FRAME_MAX_BYTES];
    uint32_t len;            /* bytes held in buf */
    uint32_t last_seq;
    int32_t have_seq;
    uint64_t frames_ok;      /* frames delivered */
    uint64_t crc_errors;     /* candidate frames with a wrong CRC */
    uint64_t bad_headers;    /* sync found but version or length wrong */
    uint64_t bytes_discarded;/* bytes that belonged to no good frame */
    uint64_t seq_gaps;       /* times seq did not follow the last one */
    uint64_t seq_lost;       /* frames missing by seq (forward jumps) */
} sm_decoder;

/* Empties the decoder and zeroes its counters. Returns SM_OK or SM_ERR_NULL. */
int sm_decoder_init(sm_decoder *dec);

/* Takes bytes from in[0..n) until a frame is complete. Returns 1 with the
 * frame in *frame, or 0 when all n bytes were taken without completing
 * one; *consumed says how many were taken either way. After a 1, call
 * again with the rest of the input (even none: bytes already buffered may
 * hold another frame) until it returns 0. Returns SM_ERR_NULL if a
 * pointer is NULL.
 *     while ((rc = sm_decoder_feed(&dec, p, n, &used, &f)) == 1) {
 *         use(&f); p += used; n -= used;
 *     }                                   -- then read more bytes */
int sm_decoder_feed(sm_decoder *dec, const uint8_t *in, size_t n,
                    size_t *consumed, sm_frame *frame);

/* ---- Window: a map that follows the robot --------------------------- */
/* A microcontroller cannot hold a 70 m x 70 m map, but it can hold a
 * 128 x 128 window at 0.1 m (64 KiB) centred on the robot. The window
 * scrolls by whole cells; what scrolls out can be handed to the caller,
 * what scrolls in starts at the prior. The grid stays row-major with
 * row 0 at the lowest y, so every other function works on it unchanged.
 *
 * The trick: the grid's cells are a width*height view into a larger
 * caller buffer. Shifting by (d_col, d_row) moves the view's start by
 * d_row*width + d_col floats: every surviving cell is already at its new
 * address, and only the cells that scroll in are written. When the view
 * would run off the buffer it is copied back to the middle of the buffer
 * once (W*H floats). With s spare rows (n_buffer = (height + s) * width)
 * that copy happens at most every s/2 rows of travel, so a shift costs
 * O(|d_col| * height + |d_row| * width) -- the cells moved in and out --
 * plus an amortised (2 * height / s) times that for the copies. With
 * s = height (a buffer of twice the window) the total is at most three
 * times the cells moved; with no spare rows every shift is one in-place
 * memmove of the window, O(width * height). */

/* Called with each run of cells about to scroll out, before they are
 * overwritten: logits[0..n) are cells (col .. col+n-1, row) of `grid`,
 * which still has its old origin (sm_grid_cell_to_world works). Must not
 * modify the grid. `user` is the pointer given to sm_grid_recenter. */
typedef void (*sm_scroll_out_fn)(void *user, const sm_grid *grid,
                                 int32_t col, int32_t row, int32_t n,
                                 const float *logits);

/* Scrolls the window by whole cells: afterwards cell (c, r) holds what
 * cell (c + d_col, r + d_row) held, and the origin moves by d_col and
 * d_row cells (origin_x_m += d_col * resolution_m). An origin within
 * 0.01 cell of a whole number of cells from the world origin (0, -6.4 at
 * 0.1 m, ...) is recomputed from that number, so it does not drift over
 * any number of shifts; other origins accumulate float rounding.
 * Cells with no source start at prior_logit. `buffer` (n_buffer floats)
 * is the memory the grid was initialised on: grid->cells must lie in it
 * with room for width*height cells; grid->cells may change, so re-read
 * it (and re-take numpy views) after a call. on_scroll_out may be NULL.
 * A mapper's grid is recentred with sm_grid_recenter(&mapper.grid, ...).
 * Returns SM_OK, SM_ERR_NULL, SM_ERR_NOT_INIT, SM_ERR_BUFFER (grid not
 * inside buffer) or SM_ERR_ARG (prior not finite, |d| >= 2^30, or a corner of the
 * shifted grid outside the world range, SM_WORLD_MAX_CELLS); on
 * failure nothing changes. */
int sm_grid_recenter(sm_grid *grid, float *buffer, size_t n_buffer,
                     int32_t d_col, int32_t d_row, float prior_logit,
                     sm_scroll_out_fn on_scroll_out, void *user);

/* Recentres the window on the world point (x_m, y_m) (the robot) once it
 * is more than margin_cells from the centre cell (width/2, height/2) in
 * either axis; margin_cells >= 0, and a margin of a few cells makes the
 * copies of sm_grid_recenter rarer. Keep the window at least two sensor
 * ranges plus the margin wide and cones are never clipped. Same buffer,
 * prior and callback rules and returns as sm_grid_recenter, plus SM_ERR_ARG
 * for a non-finite point or a negative margin. */
int sm_grid_follow(sm_grid *grid, float *buffer, size_t n_buffer,
                   float x_m, float y_m, int32_t margin_cells,
                   float prior_logit, sm_scroll_out_fn on_scroll_out,
                   void *user);

/* --- cdef end --- */

#ifdef __cplusplus
}
#endif

#endif /* SONARMAP_H */
