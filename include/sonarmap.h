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
 *
 * Words: a *frame* is one firing of the ring, a robot pose and one range
 * per sensor (an update applies one; sm_frame carries one on the wire); a
 * *reading* is one sensor's range in a frame; its *cone* is the cells it
 * speaks about. Positions are in *world* coordinates or on the *robot*.
 * Sizes: size_t for capacities of caller memory and lengths in bytes;
 * int32_t for counts of things mapped (cells, sensors, readings), int where
 * a status may come back instead; uint64_t for running counters; wire
 * fields at their wire width.
 */
#ifndef SONARMAP_H
#define SONARMAP_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* ---- Version ---------------------------------------------------------- */

/* From 1.0, major changes break the API or the wire format and minor ones
 * add to it; before 1.0 a minor step may break the API (CHANGELOG.md). */
#define SM_VERSION_MAJOR 0
#define SM_VERSION_MINOR 2

/* ---- Compile-time limits ---------------------------------------------- */
/* Override with -D on the compiler line; the library, the Python bindings
 * and your code must agree, so build them all with the same values. */

/* Most sensors in one rig; sets the size of sm_rig. 32 covers a Pioneer
 * with front and rear rings plus spares. (A native wire frame carries at
 * most SM_FRAME_MAX_SENSORS.) */
#ifndef SM_MAX_SENSORS
#define SM_MAX_SENSORS 32
#endif

/* Most grid cells inside one sensor cone, at most 65535; sets the workspace
 * size (40 bytes a cell). A 90 degree, 3 m cone at 0.1 m has about 710 cells:
 * lower it on small targets; sm_rig_check() refuses cones that could exceed it. */
#ifndef SM_MAX_CONE_CELLS
#define SM_MAX_CONE_CELLS 4096
#endif

/* Distance bins of the rasteriser's counting sort, 2 bytes of workspace
 * each; more bins shorten its insertion pass. By default one a cone cell. */
#ifndef SM_MAX_DIST_BINS
#define SM_MAX_DIST_BINS SM_MAX_CONE_CELLS
#endif

/* Accepted ranges of the geometry inputs: outside them a call fails,
 * nothing is clamped (docs/limits.md derives each bound). World positions
 * must lie within SM_WORLD_MAX_CELLS cells of the origin, where float32
 * still places a point to 1/32 cell (0.1 m cells: +-26.2 km). */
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
    SM_ERR_NOT_INIT     =  -2, /* grid, mapper or decoder not set up by its _init */
    SM_ERR_ARG          =  -3, /* a numeric argument is outside its range */
    SM_ERR_BUFFER       =  -4, /* a caller buffer is too small */
    SM_ERR_GRID         =  -5, /* impossible grid geometry */
    SM_ERR_SENSOR_COUNT =  -6, /* rig or frame sensor count is wrong */
    SM_ERR_CONE_ANGLE   =  -7, /* cone angle <= 0 or > pi, or not finite */
    SM_ERR_Z_RANGE      =  -8, /* z_min < 0, z_max <= z_min or > SM_RANGE_MAX_M,
                                  or not finite */
    SM_ERR_CONE_TOO_BIG =  -9, /* cone may hold more than SM_MAX_CONE_CELLS */
    SM_ERR_P_HIT        = -10, /* sensor model: p_max outside (0, 1], sigma_phi
                                  < 1e-6, falloff < 0 (either not finite), or
                                  p_miss / p_random out of range */
    SM_ERR_PARAM        = -11, /* mapper parameter invalid */
    SM_ERR_POSE         = -12, /* pose not finite, or outside the world range
                                  (SM_WORLD_MAX_CELLS; frames: +-2147 km) */
    SM_ERR_READING      = -13, /* range is NaN or negative */
    SM_ERR_METHOD       = -14, /* unknown mapping method */
    SM_ERR_FRAME_SHORT  = -15, /* frame buffer ends before the frame does */
    SM_ERR_FRAME_SYNC   = -16, /* no sync marker where a frame must start */
    SM_ERR_FRAME_VERSION= -17, /* frame version not supported */
    SM_ERR_FRAME_LENGTH = -18, /* length field or sensor count impossible */
    SM_ERR_FRAME_CRC    = -19  /* CRC-16 does not match */
} sm_status;

/* Static, human-readable text for a status code ("unknown status" for
 * codes this library never returns). Never NULL. */
const char *sm_strerror(int status);

/* ---- Grid ------------------------------------------------------------- */

/* A grid of logits in caller-owned memory, row-major: cell (col, row)
 * covers x in [origin_x + col*res, origin_x + (col+1)*res), y likewise.
 * Set up by sm_grid_init(); read-only afterwards. */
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

/* Binds cfg->cells to `grid` and sets every cell to prior_logit. Both
 * corners must lie in the world range (SM_WORLD_MAX_CELLS). Returns SM_OK,
 * SM_ERR_NULL, SM_ERR_BUFFER (n_cells too small) or SM_ERR_GRID (geometry,
 * or a prior not finite); on failure `grid` and the cells are untouched. */
int sm_grid_init(sm_grid *grid, const sm_grid_config *cfg, float prior_logit);

/* Sets every cell to prior_logit. Returns SM_OK, SM_ERR_NULL, _NOT_INIT or
 * _ARG (prior not finite; the cells are untouched then). */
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

/* One sonar transducer. An occupied cell at bearing phi off the axis and
 * distance d reflects the beam with p_hit = p_max exp(-phi^2 / 2
 * sigma_phi^2) exp(-falloff d); a reading is a no-echo with p_miss, uniform
 * with p_random, and follows the cone otherwise (docs/model.md). */
typedef struct sm_sensor {
    float x_m;             /* mount on the robot, x forward, |x| <= SM_MOUNT_MAX_M */
    float y_m;             /* mount on the robot, y left, |y| <= SM_MOUNT_MAX_M */
    float yaw_rad;         /* beam axis on the robot, from its x; finite */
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

/* Fills `rig` with the default ring paper12: 12 sensors every 30 degrees on
 * a 0.25 m circle facing out, 90 degree cones, 0.1-3 m; p_max 0.59,
 * sigma_phi 0.464 rad, p_miss 0.5, p_random 0.012 (tuned: docs/model.md).
 * Returns SM_OK or SM_ERR_NULL. */
int sm_rig_paper12(sm_rig *rig);

/* Checks every sensor field of a rig (ranges in sm_sensor) and that no cone
 * can hold more than SM_MAX_CONE_CELLS cells at resolution_m. Returns SM_OK
 * or the first failing code, in this order: SM_ERR_NULL, _ARG (resolution),
 * _SENSOR_COUNT, then per sensor _ARG (mount, yaw), _CONE_ANGLE, _Z_RANGE,
 * _P_HIT, _CONE_TOO_BIG; *bad_sensor (may be NULL) gets its index, or -1. */
int sm_rig_check(const sm_rig *rig, float resolution_m, int32_t *bad_sensor);

/* Upper bound on the cells of one cone at a resolution (docs/limits.md).
 * Returns it (INT32_MAX if larger), or SM_ERR_ARG for a cone outside
 * (0, pi], z_max outside (0, SM_RANGE_MAX_M] or a resolution out of range. */
int sm_cone_cells_bound(float cone_rad, float z_max_m, float resolution_m);

/* A pose in the world (robot or sensor): position and heading. */
typedef struct sm_pose {
    float x_m;
    float y_m;
    float theta_rad;       /* heading, counter-clockwise from world x */
} sm_pose;

/* ---- Workspace -------------------------------------------------------- */

/* Size of one workspace: 40 bytes a cone cell, 2 a distance bin (rounded
 * up to 4), 12 a sensor, and 4 (docs/limits.md). */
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

/* Fills *cone with the last cone rasterised in ws: by sm_cone_rasterize, or
 * by an update (cut at the reach of its last applied reading); 0 cells in a
 * zeroed or freshly bound workspace. Returns n_cells, SM_ERR_NULL, or
 * SM_ERR_NOT_INIT for a workspace neither zeroed nor used (*cone kept). */
int sm_workspace_cone(const sm_workspace *ws, sm_cone *cone);

/* ---- Poses and the cone rasteriser ----------------------------------- */

/* World pose of `sensor` on a robot at `robot`, heading wrapped to
 * [-pi, pi]. Returns SM_OK, SM_ERR_NULL, SM_ERR_POSE (robot pose not
 * finite) or SM_ERR_ARG (the sensor's mount not finite); `out` is
 * untouched on failure. */
int sm_sensor_world_pose(const sm_sensor *sensor, const sm_pose *robot,
                         sm_pose *out);

/* The cone into ws (sm_workspace_cone): grid cells whose centres lie
 * within z_max and half the cone angle of the sensor, clipped to the grid,
 * by distance, then |bearing|, then index. Returns the count, or
 * SM_ERR_NULL, _P_HIT (a p_hit lobe sm_rig_check refuses), _NOT_INIT,
 * _POSE, _ARG (z_max outside [0, SM_RANGE_MAX_M], cone angle outside
 * (0, pi]) or _CONE_TOO_BIG; ws empty then (ws untouched for SM_ERR_NULL). */
int sm_cone_rasterize(const sm_grid *grid, const sm_sensor *sensor,
                      const sm_pose *sensor_pose, sm_workspace *ws);

/* ---- Forward sensor model --------------------------------------------- */

/* P(z | cone) and the exact dP/da_i (eqs. 9-17 in O(n), docs/model.md
 * section 1) for n cells in beam order. z = +inf: the free term alone; a
 * finite z >= z_max takes it and the hit terms, as eq. 12 reads (the
 * mapper passes every no-echo as +inf). Returns SM_OK,
 * SM_ERR_NULL, _BUFFER (n outside 0..SM_MAX_CONE_CELLS), _READING (z NaN or
 * < 0) or _ARG (sigma, z_max, a logit, distance or p_hit); outputs kept. */
int sm_fm_cone_gradient(const float *logit, const float *p_hit,
                        const float *dist_m, int32_t n, float z_m,
                        float z_max_m, float sigma_m, float *dP_da,
                        float *likelihood);

/* ratio[i] = (1/P) dP/da_i and log P for the same cone, exact however far
 * P underflows (logs below 1e-20, docs/model.md section 1); log P = -inf
 * and ratio[] 0 when nothing explains z. Arguments and returns as
 * sm_fm_cone_gradient. */
int sm_fm_cone_ratio(const float *logit, const float *p_hit,
                     const float *dist_m, int32_t n, float z_m,
                     float z_max_m, float sigma_m, float *ratio,
                     float *log_likelihood);

/* d log P'/da_i and log P' under `sensor`'s failure mixture P' = c + w P
 * (docs/model.md section 2), exact in logs. Returns as sm_fm_cone_ratio,
 * plus SM_ERR_NULL (no sensor), _Z_RANGE and _P_HIT for its z_min, z_max,
 * p_miss and p_random. */
int sm_fm_cone_mixture(const float *logit, const float *p_hit,
                       const float *dist_m, int32_t n, float z_m,
                       const sm_sensor *sensor, float sigma_m, float *ratio,
                       float *log_likelihood);

/* ---- Mapper ----------------------------------------------------------- */

/* A library built with SM_NO_ISM defined has no inverse model (flash for
 * forward-model firmware): sm_params_default, sm_params_check and
 * sm_mapper_init return SM_ERR_METHOD for SM_METHOD_ISM, and the ism
 * fields are zeroed by the first and not checked. */
typedef enum sm_method {
    SM_METHOD_FM  = 0,     /* forward model, gradient ascent (the paper) */
    SM_METHOD_ISM = 1      /* inverse sensor model, log-odds (baseline) */
} sm_method;

/* Forward-model update: a_i += learning_rate clip(d log P'/da_i, +-grad_max),
 * |a_i| <= logit_max (Algorithm 1 under sm_fm_cone_mixture). With
 * failure_vs_evidence, cells at the prior do not block the beam in the
 * mixture's weight (docs/model.md section 2). An echo z does not raise a
 * cell n if a cell w later in the cone has logit >= shadow_logit and
 * |z - d_w| < |z - d_n| + sigma_m (the confident reflector owns its echo),
 * nor, if a_n < prior_logit, when such a w with d_w >= d_n + 0.75 sigma_m
 * has logit >= shadow_free_logit (free space in front of a reflector):
 * such steps are set to 0, so the update is then no longer the exact
 * gradient; with no cell at either threshold or above it is (docs/model.md
 * section 7). */
typedef struct sm_fm_params {
    float sigma_m;         /* range noise delta of the model, >= 1e-6 (paper: 0.05) */
    float learning_rate;   /* alpha, > 0 (paper: 30) */
    float grad_max;        /* clip of d log P'/da, > 0 */
    float logit_max;       /* logit clamp, in (0, 80]; 9 keeps sigmoid off 0 and 1 */
    int32_t failure_vs_evidence; /* 1: failure terms weigh against the map's evidence */
    float shadow_logit;    /* > 0 (6); +inf, or above logit_max: off */
    float shadow_free_logit; /* > 0 (4); +inf: off */
} sm_fm_params;

/* Inverse-model update: cells nearer than z - hit_width/2 get l_free w,
 * those within hit_width/2 of z get l_occ w, w the sensor's lobe exp(-phi^2
 * / 2 sigma_phi^2); a no-echo clears to no_echo_clear_m if clear_on_no_echo;
 * nothing past free_max_m gets l_free (docs/model.md section 5). */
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

/* Both methods: a reading is applied only if the robot moved min_travel_m
 * or turned min_turn_rad since that sensor's last applied one. A test at 0
 * never passes, so with one at 0 only the other gates; both 0: every
 * reading applies. Skipped ones count in stats.stationary (docs/model.md
 * section 4). */
typedef struct sm_params {
    int32_t method;        /* an sm_method */
    float prior_logit;     /* every cell's starting logit (0 = p 0.5), within
                              the method's logit clamp */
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
    uint64_t readings;     /* readings taken (not gated), moved a cell or not */
    uint64_t no_echo;      /* readings >= z_max or +inf */
    uint64_t short_reads;  /* readings below z_min, raised to z_min */
    uint64_t underflow;    /* forward-model readings skipped: no cell of the
                              cone can explain them (P = 0 even in logs) */
    uint64_t empty_cones;  /* readings whose cone holds no cell centre of the
                              grid (off it, or too narrow or short) */
    uint64_t stationary;   /* readings skipped: robot had not moved since that
                              sensor's last applied reading (sm_params) */
} sm_stats;

/* A grid, a rig, parameters and a workspace bound together; the cells and
 * the workspace are the caller's and must outlive it. Read-only fields,
 * but `grid` may be scrolled (sm_grid_follow / _recenter on &mapper->grid);
 * `stats` is yours to read at any time. */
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

/* Applies one frame, its readings in rig order one after another (>= z_max
 * or +inf: no echo; < z_min: raised to it). All is checked first: on failure
 * only stats.rejected and the workspace's scratch change. Returns SM_OK,
 * SM_ERR_NULL, _NOT_INIT, _SENSOR_COUNT (n_ranges != rig size), _POSE (not
 * finite, outside the world) or _READING (a range NaN or negative). */
int sm_mapper_update(sm_mapper *mapper, const sm_pose *robot_pose,
                     const float *ranges_m, int32_t n_ranges);

/* As sm_mapper_update for the readings of some sensors (ARCOS reports only
 * those that fired): ranges_m[k] is sensor sensor_index[k]'s; n in
 * 0..SM_MAX_SENSORS (sensor_index non-NULL even then). Returns as
 * sm_mapper_update; n or an index outside the rig is _SENSOR_COUNT. */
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

/* Flag bits; senders set the others to 0 (sm_frame_encode sends flags as
 * given) and readers ignore them. */
#define SM_FRAME_FLAG_POSE_VALID 0x01 /* pose fields hold odometry */
#define SM_FRAME_FLAG_SIMULATED  0x02 /* sent by firmware_sim */
#define SM_FRAME_FLAG_ODOM_RESET 0x04 /* odometry restarted since last frame */

typedef struct sm_frame {
    uint32_t seq;            /* +1 per frame sent, wraps */
    uint64_t timestamp_us;   /* sender's clock, microseconds */
    int32_t x_mm;            /* robot pose in odometry coordinates */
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
 * bytes; "123456789" gives 0x29B1. NULL data: 0xFFFF, the CRC of none. */
uint16_t sm_crc16(const uint8_t *data, size_t n);

/* Writes one frame into buf. Returns the bytes written, or SM_ERR_NULL,
 * SM_ERR_SENSOR_COUNT, SM_ERR_BUFFER (cap < sm_frame_size). */
int sm_frame_encode(const sm_frame *frame, uint8_t *buf, size_t cap);

/* Decodes the frame that starts at buf[0] (no scanning). Returns its size
 * in bytes, or SM_ERR_NULL, SM_ERR_FRAME_SHORT, _SYNC, _VERSION, _LENGTH
 * (sensor count outside 1 .. 32, or the length byte disagrees with it) or
 * _CRC; *frame kept on failure. */
int sm_frame_decode(const uint8_t *buf, size_t len, sm_frame *frame);

/* A frame's pose (metres, radians) and ranges (metres, SM_FRAME_NO_ECHO_MM
 * as +inf) for sm_mapper_update. Returns n_sensors, or SM_ERR_NULL,
 * SM_ERR_SENSOR_COUNT or SM_ERR_BUFFER (cap < n_sensors). */
int sm_frame_unpack(const sm_frame *frame, sm_pose *pose, float *ranges_m, size_t cap);

/* The reverse: pose and ranges into the frame, rounded to mm and urad
 * (>= 65.535 m and +inf: no echo); seq, timestamp and flags are the
 * caller's. Returns SM_OK, SM_ERR_NULL, _SENSOR_COUNT, _POSE (not finite,
 * beyond +-2147 km or +-2147 rad) or _READING (a range NaN or negative). */
int sm_frame_pack(sm_frame *frame, const sm_pose *pose, const float *ranges_m,
                  int32_t n_sensors);

/* A streaming decoder: bytes in any chunking in, frames out. After a bad
 * frame it rescans from the byte after the false start, so a frame
 * hidden behind garbage or a corrupted frame is still found. */
typedef struct sm_decoder {
    uint8_t buf[SM_FRAME_MAX_BYTES];
    size_t len;              /* bytes held in buf */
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

/* Takes bytes from in[0..n) until a frame is complete: returns 1 with it in
 * *frame, 0 when all n were taken without one, SM_ERR_NULL, or
 * SM_ERR_NOT_INIT (a decoder sm_decoder_init did not set up: nothing
 * taken); *consumed says how many were taken. After a 1 call again with
 * the rest, even none, until it returns 0 (docs/protocol.md has the loop). */
int sm_decoder_feed(sm_decoder *dec, const uint8_t *in, size_t n,
                    size_t *consumed, sm_frame *frame);

/* ---- Window: a map that follows the robot --------------------------- */
/* A grid whose cells are a view into a larger caller buffer, so that it
 * scrolls by whole cells writing only the cells that scroll in; what
 * scrolls out is handed to a callback. Cost and buffer sizing:
 * docs/limits.md. */

/* Called with each run of cells about to scroll out: logits[0..n) are
 * cells (col .. col+n-1, row) of `grid`, still at its old origin. Must not
 * modify the grid; `user` is sm_grid_recenter's. */
typedef void (*sm_scroll_out_fn)(void *user, const sm_grid *grid,
                                 int32_t col, int32_t row, int32_t n,
                                 const float *logits);

/* Scrolls by whole cells: cell (c, r) then holds what (c + d_col, r + d_row)
 * held, new cells start at prior_logit; grid->cells moves within `buffer`
 * (the memory the grid was set up on, n_buffer floats), so re-read it;
 * on_scroll_out may be NULL. Returns SM_OK,
 * SM_ERR_NULL, _NOT_INIT, _BUFFER or _ARG (prior, |d| >= 2^30, outside the
 * world); nothing changes on failure. */
int sm_grid_recenter(sm_grid *grid, float *buffer, size_t n_buffer,
                     int32_t d_col, int32_t d_row, float prior_logit,
                     sm_scroll_out_fn on_scroll_out, void *user);

/* Recentres on (x_m, y_m) once it is more than margin_cells (>= 0) from
 * the centre cell in either axis. As sm_grid_recenter, plus SM_ERR_ARG for
 * a point not finite or a negative margin. */
int sm_grid_follow(sm_grid *grid, float *buffer, size_t n_buffer,
                   float x_m, float y_m, int32_t margin_cells,
                   float prior_logit, sm_scroll_out_fn on_scroll_out,
                   void *user);

/* --- cdef end --- */

#ifdef __cplusplus
}
#endif

#endif /* SONARMAP_H */
