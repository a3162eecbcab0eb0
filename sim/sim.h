/* sim: the simulated world and sonar that firmware_sim, bench and the C
 * tests share (docs/sonar.md). Host code over include/sonarmap.h: it may
 * allocate (worlds are large) and uses doubles; never linked into the
 * library or the MCU build. Every symbol is sim_ / SIM_. */
#ifndef SIM_H
#define SIM_H

#include <stddef.h>
#include <stdio.h>
#include <stdint.h>

#include "sonarmap.h"

/* ---- rng.c: the one deterministic generator ----------------------------
 * splitmix64: a seed fixes every draw on every platform. */
typedef struct { uint64_t s; } sim_rng;
/* A seeded state, for static initialisers: static sim_rng r = SIM_RNG_INIT(7); */
#define SIM_RNG_INIT(seed) {(uint64_t)(seed) ^ 0x5DEECE66Dull}
void sim_rng_seed(sim_rng *r, uint64_t seed);
uint64_t sim_rng_u64(sim_rng *r);
double sim_rng_uniform(sim_rng *r);         /* [0, 1) */
double sim_rng_normal(sim_rng *r);          /* N(0, 1) */

/* ---- world.c: a true occupancy world and rays through it ---------------- */
typedef struct {
    int32_t width, height;          /* cells */
    float resolution_m;
    float origin_x_m, origin_y_m;
    uint8_t *occupied;              /* width*height, 1 = occupied, row 0 at the lowest y */
    float *cells;                   /* geometry for the rasteriser only */
    sm_grid grid;                   /* over `cells`: the cones are the library's */
} sim_world;
/* An all-free world of width x height cells (sm_grid_init's limits);
 * fill w->occupied afterwards. 0, or -1 with a message in err. */
int sim_world_alloc(sim_world *w, int32_t width, int32_t height, float resolution_m,
                    float origin_x_m, float origin_y_m, char *err, size_t err_len);
void sim_world_free(sim_world *w);
void sim_world_cell_centre(const sim_world *w, int32_t cell, double *x_m, double *y_m);
/* The occupancy gradient (Sobel, 3 x 3) at a cell: along a wall's normal,
 * pointing into the wall; (0, 0) for an isolated cell. */
void sim_world_normal(const sim_world *w, int32_t cell, double *gx, double *gy);
/* A wall's unit normal at a cell, from the principal axes of the occupied
 * cells within two cells of it (a one-cell wall has no Sobel gradient);
 * 0 where there is no one direction: a corner, a post, a blob. */
int sim_world_wall_normal(const sim_world *w, int32_t cell, double *nx, double *ny);
/* The ray cast: distance from (x, y) along (dx, dy) to the first occupied
 * cell after leaving the occupied cells the march starts in (within two
 * cells), or +inf past max_m, past the world's edge or if it never leaves. */
double sim_world_march(const sim_world *w, double x_m, double y_m, double dx, double dy,
                       double max_m);

/* ---- rosmap.c: a world from a ROS map_server pair (YAML + PGM) ---------- */
/* map_server's rule (docs/sonar.md, "Reading a world"): a pixel's
 * occupancy is p = 1 - v / maxval (negate 0) or v / maxval (negate 1);
 * the cell is occupied iff p > occupied_thresh. Free and unknown cells
 * are both "not occupied" to the simulator. */
int sim_map_occupied(long pixel, long maxval, int negate, double occupied_thresh);
/* Loads the YAML, or a PGM with its YAML beside it (same stem), with its
 * occupied_thresh (0.65 if absent) and negate (0). 0, or -1 with a
 * message in err. */
int sim_world_load(sim_world *w, const char *path, char *err, size_t err_len);
/* The files sim_world_load reads for `path`: its YAML (the path, or the
 * PGM's stem + ".yaml") and the image the YAML names, relative to its
 * folder. 0; -1 with a message in err (image "") if the YAML is unreadable
 * or incomplete. */
int sim_world_files(const char *path, char *yaml, size_t yaml_len, char *image, size_t image_len,
                    char *err, size_t err_len);

/* ---- textline.c: one line of a text file --------------------------------- */
/* One line of fp into buf (cap >= 1 bytes, NUL-terminated, without its
 * '\n'; the rest of a longer line is read and dropped): its length as
 * stored, or -1 at the end of the file. *flags gets SIM_LINE_LONG for a
 * line cut short, SIM_LINE_BAD for a byte TOML refuses anywhere: a control
 * character other than tab (or CR before LF), or not UTF-8. */
enum { SIM_LINE_LONG = 1, SIM_LINE_BAD = 2 };
long sim_read_line(FILE *fp, char *buf, size_t cap, int *flags);

/* ---- sonar.c: readings sampled from the forward model on the world ----- */
/* --sonar paper: the cone's cells nearest first; each occupied one
 * reflects with the simulator's p_hit (deliberately not the mapper's:
 * DESIGN.md section 4); the first reflection gives its distance plus
 * Gaussian noise; none gives no echo. The optional harder effects:
 * specular walls, cross-talk spikes, dropped readings. */
typedef struct {
    float sigma_m;                  /* range noise */
    float p_max, sigma_phi_rad;     /* the simulator's p_hit lobe */
    float specular_rad;             /* a wall seen further than this off its normal sends no echo back (0: off) */
    double crosstalk;               /* chance a reading is a spike, uniform in [z_min, true range) */
    double dropout;                 /* chance a sensor reports no echo */
} sim_sonar_model;
/* The paper's simulator: 0.1 m noise, p_max 0.8, sigma_phi 0.5 rad, no
 * harder effect. */
void sim_sonar_paper(sim_sonar_model *m);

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
} sim_real_params;
/* The preset of --sonar realistic. */
void sim_real_preset(sim_real_params *p);

/* The realistic layer's own streams and per-sensor state (streaks,
 * biases, neighbours), so a seed fixes a run and the paper ping is the
 * same with or without it. */
typedef struct {
    sim_real_params p;
    sim_rng rng;                    /* a fixed number of draws per sensor and frame */
    sim_rng escape_rng;             /* one draw per reflecting cell of a ping */
    double p_enter, p_stay;         /* the streak chain's transitions */
    uint8_t in_streak[SM_MAX_SENSORS];
    float bias_m[SM_MAX_SENSORS];
    int32_t neighbour[SM_MAX_SENSORS][2];   /* nearest yaw either side, -1 if none */
} sim_real_state;
/* 0, or -1 with a message for parameters out of range. */
int sim_real_init(sim_real_state *st, const sim_real_params *p, const sm_rig *rig,
                  uint64_t seed, char *err, size_t err_len);
/* 1 if a ping reflected by `cell` mirrors away instead of echoing: more
 * likely the further the beam is off the wall's normal. u is uniform. */
int sim_real_escapes(const sim_real_state *st, const sim_world *w, const sm_pose *sensor_pose,
                     int32_t cell, double u);
/* The extra path of a ping mirrored by `cell` to the surface its mirror
 * ray meets within max_m, and back the same way; +inf if none. */
double sim_real_mirror_m(const sim_world *w, const sm_pose *sensor_pose, int32_t cell, double max_m);
/* The frame's own pings in, the readings out: streaks, dropouts,
 * cross-talk, bias and quantisation. */
void sim_real_frame(sim_real_state *st, const sm_rig *rig, const float *own_m,
                    const double (*u)[4], float *ranges_m);

/* A seeded sonar: the model, its streams and (realistic) the layer. */
typedef struct {
    sim_sonar_model model;
    sim_rng rng;                    /* the pings */
    sim_rng fault_rng;              /* the harder effects: same pings with or without them */
    int realistic;
    sim_real_state real;
} sim_sonar;
/* real NULL: the paper's sonar (with model's harder effects); else the
 * realistic layer with those parameters (model's harder effects must be
 * off). 0, or -1 with a message in err. */
int sim_sonar_init(sim_sonar *s, const sim_sonar_model *model, const sim_real_params *real,
                   const sm_rig *rig, uint64_t seed, char *err, size_t err_len);
/* One frame of ranges (metres, +inf for no echo) for a robot at `pose`,
 * rig->n_sensors of them. ws is the rasteriser's scratch. Returns the
 * number of cone cells visited. */
int64_t sim_sonar_sample(sim_sonar *s, const sim_world *w, const sm_rig *rig,
                         const sm_pose *pose, sm_workspace *ws, float *ranges_m);

#endif
