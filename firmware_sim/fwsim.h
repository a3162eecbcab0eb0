/* firmware_sim: a stand-in for robot firmware. Private to the tool; the
 * library's API is include/sonarmap.h, the simulated world and sonar are
 * sim/sim.h's. main.c: parse (options.c), then run (run.c: the route and
 * the sonar), then emit (emit.c: frames onto the wire, link.c). */
#ifndef FWSIM_H
#define FWSIM_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "sonarmap.h"
#include "sim.h"

/* Set by SIGINT/SIGTERM (main.c): stop sending, tidy up, exit. */
#include <signal.h>
extern volatile sig_atomic_t fw_stop_requested;

/* ---- route.c: CSV waypoints x,y in metres, driven at constant speed ---- */
typedef struct {
    double *x, *y;
    int n;
    double length_m;
} fw_route;
int fw_route_load(fw_route *r, const char *path, char *err, size_t err_len);
/* 0 if every waypoint lies on the world's grid; -1 with a message naming
 * the first that does not (a robot driven off its world sees nothing). */
int fw_route_check_world(const fw_route *r, const char *route_path, const sim_world *w,
                         const char *world_path, char *err, size_t err_len);
/* Pose at distance s along the route, heading along the segment. */
sm_pose fw_route_pose(const fw_route *r, double s_m);
void fw_route_free(fw_route *r);

/* ---- rigfile.c: "paper12" or a rig TOML (the subset sonarbridge writes) ---- */
int fw_rig_load(sm_rig *rig, const char *name_or_path, char *err, size_t err_len);
/* The same reader on an open stream (left open; name is for messages):
 * what fw_rig_load does with the file, and what the fuzzer feeds. 0, or -1
 * with err; the rig is written only on success. */
int fw_rig_read(sm_rig *rig, FILE *fp, const char *name, char *err, size_t err_len);
/* The rig as a TOML of [[sensor]] tables with every field (--print-rig). */
void fw_rig_print(const sm_rig *rig, const char *name, FILE *out);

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
    sim_rng rng;            /* faults have their own stream: same readings with or without */
    uint64_t bytes_sent, frames_sent, frames_damaged;
    const char *failed_log; /* "--out" or "--truth": the first that failed a write */
    int failed_frame;       /* 1: a frame could not be packed; the run stopped there */
    int log_errno;          /* its errno, 0: every byte written */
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
 * -1 if a log cannot be written (failed_log, log_errno), the line is
 * gone, the reader is gone (fw_stop_requested is then set too) or a stop
 * was requested while waiting for room on the line. */
int fw_link_send(fw_link *l, const uint8_t *frame, size_t n);
/* Records the first log (role "--out" or "--truth") a write failed, with
 * errno (EIO if none). Returns -1. */
int fw_link_log_failed(fw_link *l, const char *role);
/* Seconds on CLOCK_MONOTONIC: the one clock of the run and the link. */
double fw_now_s(void);
/* Waits until the reader has drained the pty (or timeout), then closes. */
void fw_link_close(fw_link *l, double drain_timeout_s);

/* ---- options.c: the command line ---- */
typedef struct {
    const char *world_path, *route_path, *rig_name;
    const char *port, *out_path, *truth_path;     /* NULL: none */
    int use_pty, fast, loop, wait_reader, go_on_stdin;
    int print_rig;                                /* --print-rig: print it, send nothing */
    long baud, max_frames;                        /* max_frames < 0: the whole route */
    double rate_hz;                               /* 0: one frame per dt_s */
    double speed_m_s, dt_s, wait_timeout_s, linger_s;
    uint64_t seed;
    sim_sonar_model model;
    int realistic;                                /* --sonar realistic, with `real` */
    sim_real_params real;
    fw_faults faults;
    char route_buf[1100];                         /* the default route's path */
} fw_options;
/* Fills o from argv, with the defaults of --help. -1: run; otherwise the
 * exit status (0 after --help; the message is printed). */
int fw_options_parse(fw_options *o, int argc, char **argv);

/* ---- outputs.c: --out and --truth checked before anything is opened ---- */
/* Refuses an output that is an input (the world's YAML or image, the
 * route, the rig file; by st_dev/st_ino, or by resolved path if not there
 * yet), the other output, a directory, or a recorded log (LOG.meta.json
 * beside it). 0, or -1 with err naming both files. */
int fw_outputs_check(const fw_options *o, char *err, size_t err_len);

/* ---- emit.c: frames onto the wire ---- */
/* Opens the pty or port (with --pty prints the slave and waits for the
 * reader, or stdin's go), then --out and --truth: a line that never comes
 * up leaves earlier logs as they were. 0, or -1 with err. */
int fw_emit_open(fw_link *l, const fw_options *o, char *slave, size_t slave_len,
                 char *err, size_t err_len);
/* Frame k (time k * dt) of the robot at pose with its readings, encoded
 * and sent. 0, or -1 once the line is gone. */
int fw_emit_frame(fw_link *l, const fw_options *o, long k, const sm_pose *pose,
                  const float *ranges_m, int32_t n_sensors);
/* After the last frame: the "sent" line, the linger for the reader, the
 * close and the tally on stderr. The exit status: 0; 1 when a log could
 * not be written (said instead of the tally); or 128 + sig when signal sig
 * (0: none) cut a log short (--out alone), said instead of the tally as
 * "interrupted after N frames"; on a line a stop is a hang-up. */
int fw_emit_close(fw_link *l, const fw_options *o, const char *slave, int sig);

/* ---- run.c: the drive ---- */
/* Drives the route, sampling a frame every dt and emitting it (paced by
 * --rate or dt unless --fast), until the route ends (or --frames, a stop
 * request or a dead line). */
void fw_run(const fw_options *o, const sim_world *w, const fw_route *route, const sm_rig *rig,
            sim_sonar *sonar, fw_link *l);

#endif
