/* firmware_sim: a stand-in for robot firmware. Private to the tool; the
 * library's API is include/sonarmap.h. Unlike the library this is a host
 * program: it may allocate (worlds are large) and use doubles. */
#ifndef FWSIM_H
#define FWSIM_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "sonarmap.h"

/* Set by SIGINT/SIGTERM (main.c): stop sending, tidy up, exit. */
#include <signal.h>
extern volatile sig_atomic_t fw_stop_requested;

/* ---- rng.c: the simulator's own deterministic generator ---- */
typedef struct { uint64_t s; } fw_rng;
void fw_rng_seed(fw_rng *r, uint64_t seed);
uint64_t fw_rng_u64(fw_rng *r);
double fw_rng_uniform(fw_rng *r);           /* [0, 1) */
double fw_rng_normal(fw_rng *r);            /* N(0, 1) */

/* ---- world.c: a ROS map_server PGM + YAML, dark = occupied ---- */
typedef struct {
    int32_t width, height;          /* cells */
    float resolution_m;
    float origin_x_m, origin_y_m;
    uint8_t *occupied;              /* width*height, row 0 at the lowest y */
    float *cells;                   /* geometry for the rasteriser only */
    sm_grid grid;
} fw_world;
/* Loads the YAML, or a PGM with its YAML beside it. 0 or -1 with a
 * message in err. */
int fw_world_load(fw_world *w, const char *path, char *err, size_t err_len);
void fw_world_free(fw_world *w);
/* The occupancy gradient (Sobel, 3 x 3) at a cell: along a wall's normal,
 * pointing into the wall; (0, 0) for an isolated cell. */
void fw_world_normal(const fw_world *w, int32_t cell, double *gx, double *gy);
/* A wall's unit normal at a cell, from the principal axes of the occupied
 * cells within two cells of it (a one-cell wall has no Sobel gradient);
 * 0 where there is no one direction: a corner, a post, a blob. */
int fw_world_wall_normal(const fw_world *w, int32_t cell, double *nx, double *ny);
void fw_world_cell_centre(const fw_world *w, int32_t cell, double *x_m, double *y_m);
/* Distance from (x, y) along (dx, dy) to the first occupied cell after
 * leaving the occupied cells the march starts in (within two cells), or
 * +inf past max_m, past the world's edge or if it never leaves. */
double fw_world_march(const fw_world *w, double x_m, double y_m, double dx, double dy,
                      double max_m);

/* ---- route.c: CSV waypoints x,y in metres, driven at constant speed ---- */
typedef struct {
    double *x, *y;
    int n;
    double length_m;
} fw_route;
int fw_route_load(fw_route *r, const char *path, char *err, size_t err_len);
/* Pose at distance s along the route, heading along the segment. */
sm_pose fw_route_pose(const fw_route *r, double s_m);
void fw_route_free(fw_route *r);

/* ---- rigfile.c: "paper12" or a rig TOML (the subset sonarbridge writes) ---- */
int fw_rig_load(sm_rig *rig, const char *name_or_path, char *err, size_t err_len);

/* ---- sonar.c: readings sampled from the forward model on the world ---- */
typedef struct {
    float sigma_m;                  /* range noise */
    float p_max, sigma_phi_rad;     /* the simulator's p_hit, not the mapper's */
    /* Harder than the paper's simulator (0: off). */
    float specular_rad;             /* a wall seen further than this off its normal sends no echo back */
    double crosstalk;               /* chance a reading is a spike, uniform in [z_min, true range) */
    double dropout;                 /* chance a sensor reports no echo */
} fw_sonar_model;
/* --sonar realistic (realsonar.c, docs/sonar.md): failure modes of a real
 * ring on top of the forward-model ping. 0 turns an effect off. */
typedef struct {
    double escape_mid_rad;          /* incidence at which half the pings mirror away */
    double escape_width_rad;        /* logistic scale of that rise */
    double multipath;               /* chance a mirrored ping returns via a second surface */
    double crosstalk;               /* chance a sensor reports a neighbour's ping */
    double dropout;                 /* chance of an independent no-echo */
    double streak_fraction;         /* share of readings lost in streaks (Markov chain) */
    double streak_frames;           /* mean streak length, frames (>= 1) */
    double quantum_m;               /* range quantisation step */
    double bias_sd_m;               /* per-sensor range bias, drawn once per seed */
} fw_real_params;
/* The preset of --sonar realistic. */
void fw_real_preset(fw_real_params *p);

/* The realistic layer's own stream and per-sensor state (streaks, biases,
 * neighbours), so a seed fixes a run and the paper ping is the same with
 * or without it. */
typedef struct {
    fw_real_params p;
    fw_rng rng;                     /* a fixed number of draws per sensor and frame */
    fw_rng escape_rng;              /* one draw per reflecting cell of a ping */
    double p_enter, p_stay;         /* the streak chain's transitions */
    uint8_t in_streak[SM_MAX_SENSORS];
    float bias_m[SM_MAX_SENSORS];
    int32_t neighbour[SM_MAX_SENSORS][2];   /* nearest yaw either side, -1 if none */
} fw_real_state;
/* 0, or -1 with a message for parameters out of range. */
int fw_real_init(fw_real_state *st, const fw_real_params *p, const sm_rig *rig,
                 uint64_t seed, char *err, size_t err_len);
/* 1 if a ping reflected by `cell` mirrors away instead of echoing: more
 * likely the further the beam is off the wall's normal. u is uniform. */
int fw_real_escapes(const fw_real_state *st, const fw_world *w, const sm_pose *sensor_pose,
                    int32_t cell, double u);
/* The extra path of a ping mirrored by `cell` to the surface its mirror
 * ray meets within max_m, and back the same way; +inf if none. */
double fw_real_mirror_m(const fw_world *w, const sm_pose *sensor_pose, int32_t cell, double max_m);
/* The frame's own pings in, the readings out: streaks, dropouts,
 * cross-talk, bias and quantisation. */
void fw_real_frame(fw_real_state *st, const sm_rig *rig, const float *own_m,
                   const double (*u)[4], float *ranges_m);

/* One frame of ranges (metres, +inf for no echo) for a robot at `pose`.
 * The harder-sonar draws come from fault_rng, so the same seed gives the
 * same clean readings with or without them; real (NULL: the paper's
 * sonar) adds the realistic layer from its own stream. */
void fw_sonar_sample(const fw_world *w, const sm_rig *rig, const sm_pose *pose,
                     const fw_sonar_model *model, fw_rng *rng, fw_rng *fault_rng,
                     fw_real_state *real, sm_workspace *ws, float *ranges_m);

/* ---- link.c: the wire, with faults ---- */
typedef struct {
    double flip, drop, garbage, truncate;   /* probabilities */
} fw_faults;
typedef struct {
    int fd;                 /* pty master or serial device, -1 if none */
    int pty_slave_fd;       /* kept open so readers never see EIO */
    int lifeline_fd;        /* EOF here: the reader's process is gone (our
                             * stdin under --go-on-stdin); -1 if none */
    FILE *out;              /* --out log: the bytes as sent */
    FILE *truth;            /* --truth: the clean frames */
    fw_faults faults;
    fw_rng rng;             /* faults have their own stream: same readings with or without */
    uint64_t bytes_sent, frames_sent, frames_damaged;
} fw_link;
int fw_link_open_pty(fw_link *l, char *slave_path, size_t len, char *err, size_t err_len);
int fw_link_open_port(fw_link *l, const char *dev, long baud, char *err, size_t err_len);
/* An inotify watch on the pty slave for `events` (IN_OPEN: a reader
 * arrives; IN_CLOSE_*: it leaves), set up before the event can happen so
 * none slips by unseen; -1 if inotify fails. */
int fw_link_watch_reader(const char *slave_path, uint32_t events);
/* Blocks until the watched event; closes the watch. 0, or -1 on timeout,
 * a stop request or a cut lifeline (fd -1: none). */
int fw_link_wait_event(int watch_fd, int lifeline_fd, double timeout_s);
/* Sends one encoded frame through the faults; writes the truth copy.
 * -1 if the line is gone, the reader is gone (fw_stop_requested is then
 * set too) or a stop was requested while waiting for room on the line. */
int fw_link_send(fw_link *l, const uint8_t *frame, size_t n);
/* Waits until the reader has drained the pty (or timeout), then closes. */
void fw_link_close(fw_link *l, double drain_timeout_s);

#endif
