/* firmware_sim: drives a simulated robot along a route through a world and
 * sends its sonar ring's frames, as firmware would, on a pseudo-terminal,
 * a serial device or into a log file. See `firmware_sim --help`. */
#define _GNU_SOURCE
#include <getopt.h>
#include <math.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <sys/inotify.h>
#ifdef __linux__
#include <sys/prctl.h>
#endif
#include <unistd.h>
#include "fwsim.h"

static const char usage[] =
    "usage: firmware_sim --world W.yaml|W.pgm [--route R.csv] [--rig paper12|RIG.toml]\n"
    "                    (--pty | --port DEV [--baud 115200] | --out FILE) [--out FILE]\n"
    "                    [--rate HZ | --fast] [--frames N] [--loop] [--seed N]\n"
    "                    [--speed M_S] [--dt S] [--sigma M] [--p-max P] [--sigma-phi RAD]\n"
    "                    [--specular-deg DEG] [--crosstalk P] [--dropout P]\n"
    "                    [--flip P] [--drop P] [--garbage P] [--truncate P] [--truth FILE]\n"
    "                    [--no-wait | --go-on-stdin] [--wait-timeout S] [--linger S]\n"
    "                    [--protocol native] [--sonar paper|realistic [realistic options]]\n"
    "Drives the route (default: <world stem>_route.csv) at --speed (0.5 m/s), one ring\n"
    "firing every --dt (0.1 s), each reading sampled from the forward model on the world\n"
    "with the simulator's own p_hit (--p-max 0.8, --sigma-phi 0.5 rad) and range noise\n"
    "(--sigma 0.1 m). Harder sonar (off by default): --specular-deg, walls met further than\n"
    "DEG from their normal (estimated from the occupancy gradient) echo nothing back;\n"
    "--crosstalk, a reading becomes a spike uniform in [z_min, true range); --dropout, a\n"
    "sensor reports no echo. --pty prints the slave device as its first line of stdout and waits\n"
    "for a reader to open it (or, with --go-on-stdin, for a line on stdin, then stops when\n"
    "stdin closes: the reader is gone); after the last\n"
    "frame it prints \"sent F frames B bytes\"\n"
    "and keeps the line up until the reader closes it (at most --linger, 30 s). Faults (per byte: --flip, --drop; per frame: --garbage,\n"
    "--truncate) come from their own random stream; --truth gets the clean frames.\n"
    "\n"
    "--sonar paper (default): the forward-model ping above, the paper's simulator.\n"
    "--sonar realistic: how a real ring fails, on top of that ping (docs/sonar.md says\n"
    "where each default comes from; 0 turns an effect off; these options need it, and it\n"
    "replaces --specular-deg, --crosstalk and --dropout):\n"
    "  --escape-deg DEG        incidence at which half the pings mirror away (20)\n"
    "  --escape-width-deg DEG  logistic width of that rise (3; 0: a step at --escape-deg)\n"
    "  --multipath P           a mirrored ping returns via the surface its mirror ray\n"
    "                          meets, as a reading longer than the wall (0.2)\n"
    "  --neighbour-crosstalk P a sensor reports a neighbour's ping (0.003)\n"
    "  --random-dropout P      an independent no-echo (0.002)\n"
    "  --streak-fraction F     share of readings lost in per-sensor streaks, a two-state\n"
    "                          Markov chain (0.03)\n"
    "  --streak-frames N       mean streak length in frames (6)\n"
    "  --quantum-m M           range step of the readings (0.01)\n"
    "  --bias-sd-m M           per-sensor range bias, drawn once per seed (0.01)\n";

volatile sig_atomic_t fw_stop_requested;
static void on_signal(int sig) { (void)sig; fw_stop_requested = 1; }

static int die(const char *msg)
{
    fprintf(stderr, "firmware_sim: %s\n", msg);
    return 1;
}

static double parse_prob(const char *s, const char *name, int *bad)
{
    char *end;
    double v = strtod(s, &end);
    if (end == s || *end || !(v >= 0.0 && v <= 1.0)) {
        fprintf(stderr, "firmware_sim: %s needs a probability in [0, 1], not '%s'\n", name, s);
        *bad = 1;
    }
    return v;
}

static double parse_pos(const char *s, const char *name, int *bad)
{
    char *end;
    double v = strtod(s, &end);
    if (end == s || *end || !(v > 0.0) || !isfinite(v)) {
        fprintf(stderr, "firmware_sim: %s needs a positive number, not '%s'\n", name, s);
        *bad = 1;
    }
    return v;
}

static double parse_nonneg(const char *s, const char *name, int *bad)
{
    char *end;
    double v = strtod(s, &end);
    if (end == s || *end || !(v >= 0.0) || !isfinite(v)) {
        fprintf(stderr, "firmware_sim: %s needs a number >= 0, not '%s'\n", name, s);
        *bad = 1;
    }
    return v;
}

/* Degrees in [0, 90] to radians. */
static double parse_angle(const char *s, const char *name, int *bad)
{
    double v = parse_nonneg(s, name, bad);
    if (!*bad && v > 90.0) {
        fprintf(stderr, "firmware_sim: %s needs an angle in [0, 90] degrees, not '%s'\n", name, s);
        *bad = 1;
    }
    return v * M_PI / 180.0;
}

static void sleep_until(double t)
{
    struct timespec now, ts;
    double left;
    clock_gettime(CLOCK_MONOTONIC, &now);
    left = t - ((double)now.tv_sec + (double)now.tv_nsec * 1e-9);
    if (left <= 0)
        return;
    ts.tv_sec = (time_t)left;
    ts.tv_nsec = (long)((left - (double)ts.tv_sec) * 1e9);
    nanosleep(&ts, NULL);
}

int main(int argc, char **argv)
{
    enum { O_WORLD = 256, O_ROUTE, O_RIG, O_PTY, O_PORT, O_BAUD, O_OUT, O_RATE, O_FAST,
           O_FRAMES, O_LOOP, O_SEED, O_SPEED, O_DT, O_SIGMA, O_PMAX, O_SIGPHI, O_FLIP,
           O_DROP, O_GARBAGE, O_TRUNC, O_TRUTH, O_NOWAIT, O_WAITTO, O_LINGER, O_GOSTDIN, O_PROTO,
           O_HELP, O_SPECULAR, O_CROSSTALK, O_DROPOUT, O_SONAR, O_ESCAPE, O_ESCWIDTH,
           O_MULTIPATH, O_NBXTALK, O_RDROP, O_STREAKF, O_STREAKN, O_QUANTUM, O_BIAS };
    static const struct option opts[] = {
        {"world", 1, 0, O_WORLD}, {"route", 1, 0, O_ROUTE}, {"rig", 1, 0, O_RIG},
        {"pty", 0, 0, O_PTY}, {"port", 1, 0, O_PORT}, {"baud", 1, 0, O_BAUD},
        {"out", 1, 0, O_OUT}, {"rate", 1, 0, O_RATE}, {"fast", 0, 0, O_FAST},
        {"frames", 1, 0, O_FRAMES}, {"loop", 0, 0, O_LOOP}, {"seed", 1, 0, O_SEED},
        {"speed", 1, 0, O_SPEED}, {"dt", 1, 0, O_DT}, {"sigma", 1, 0, O_SIGMA},
        {"p-max", 1, 0, O_PMAX}, {"sigma-phi", 1, 0, O_SIGPHI}, {"flip", 1, 0, O_FLIP},
        {"drop", 1, 0, O_DROP}, {"garbage", 1, 0, O_GARBAGE}, {"truncate", 1, 0, O_TRUNC},
        {"truth", 1, 0, O_TRUTH}, {"no-wait", 0, 0, O_NOWAIT}, {"wait-timeout", 1, 0, O_WAITTO},
        {"linger", 1, 0, O_LINGER}, {"go-on-stdin", 0, 0, O_GOSTDIN},
        {"specular-deg", 1, 0, O_SPECULAR}, {"crosstalk", 1, 0, O_CROSSTALK},
        {"dropout", 1, 0, O_DROPOUT}, {"protocol", 1, 0, O_PROTO}, {"help", 0, 0, O_HELP},
        {"sonar", 1, 0, O_SONAR}, {"escape-deg", 1, 0, O_ESCAPE}, {"escape-width-deg", 1, 0, O_ESCWIDTH},
        {"multipath", 1, 0, O_MULTIPATH}, {"neighbour-crosstalk", 1, 0, O_NBXTALK},
        {"random-dropout", 1, 0, O_RDROP}, {"streak-fraction", 1, 0, O_STREAKF},
        {"streak-frames", 1, 0, O_STREAKN}, {"quantum-m", 1, 0, O_QUANTUM},
        {"bias-sd-m", 1, 0, O_BIAS}, {0, 0, 0, 0}};
    const char *world_path = NULL, *route_path = NULL, *rig_name = "paper12", *port = NULL;
    const char *out_path = NULL, *truth_path = NULL;
    int use_pty = 0, fast = 0, loop = 0, wait_reader = 1, go_on_stdin = 0, bad = 0, c;
    long baud = 115200, max_frames = -1;
    double rate_hz = 0, speed = 0.5, dt = 0.1, wait_timeout = 30.0, linger_s = 30.0;
    unsigned long long seed = 1;
    fw_sonar_model model = {0.1f, 0.8f, 0.5f, 0.0f, 0.0, 0.0};
    fw_real_params real_p;
    static fw_real_state real;
    int realistic = 0, real_opts = 0, hard_opts = 0;
    fw_link link;
    fw_world world;
    fw_route route;
    sm_rig rig;
    static sm_workspace ws;
    char err[1024], slave[256], route_buf[1100];
    double t0;
    long k;

    fw_real_preset(&real_p);
    memset(&link, 0, sizeof link);
    link.fd = link.pty_slave_fd = link.lifeline_fd = -1;
    while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
        switch (c) {
        case O_WORLD: world_path = optarg; break;
        case O_ROUTE: route_path = optarg; break;
        case O_RIG: rig_name = optarg; break;
        case O_PTY: use_pty = 1; break;
        case O_PORT: port = optarg; break;
        case O_BAUD: baud = (long)parse_pos(optarg, "--baud", &bad); break;
        case O_OUT: out_path = optarg; break;
        case O_RATE: rate_hz = parse_pos(optarg, "--rate", &bad); break;
        case O_FAST: fast = 1; break;
        case O_FRAMES: max_frames = (long)parse_pos(optarg, "--frames", &bad); break;
        case O_LOOP: loop = 1; break;
        case O_SEED: seed = strtoull(optarg, NULL, 0); break;
        case O_SPEED: speed = parse_pos(optarg, "--speed", &bad); break;
        case O_DT: dt = parse_pos(optarg, "--dt", &bad); break;
        case O_SIGMA: model.sigma_m = (float)parse_pos(optarg, "--sigma", &bad); break;
        case O_PMAX: model.p_max = (float)parse_prob(optarg, "--p-max", &bad); break;
        case O_SIGPHI: model.sigma_phi_rad = (float)parse_pos(optarg, "--sigma-phi", &bad); break;
        case O_SPECULAR: {
            double deg = parse_pos(optarg, "--specular-deg", &bad);
            if (deg >= 90.0) {
                fprintf(stderr, "firmware_sim: --specular-deg needs an angle below 90, not '%s'\n", optarg);
                bad = 1;
            }
            model.specular_rad = (float)(deg * M_PI / 180.0);
            hard_opts = 1;
            break;
        }
        case O_CROSSTALK: model.crosstalk = parse_prob(optarg, "--crosstalk", &bad); hard_opts = 1; break;
        case O_DROPOUT: model.dropout = parse_prob(optarg, "--dropout", &bad); hard_opts = 1; break;
        case O_SONAR:
            if (!strcmp(optarg, "realistic"))
                realistic = 1;
            else if (!strcmp(optarg, "paper"))
                realistic = 0;
            else {
                fprintf(stderr, "firmware_sim: --sonar takes paper or realistic, not '%s'\n", optarg);
                bad = 1;
            }
            break;
        case O_ESCAPE: real_p.escape_mid_rad = parse_angle(optarg, "--escape-deg", &bad); real_opts = 1; break;
        case O_ESCWIDTH: real_p.escape_width_rad = parse_angle(optarg, "--escape-width-deg", &bad); real_opts = 1; break;
        case O_MULTIPATH: real_p.multipath = parse_prob(optarg, "--multipath", &bad); real_opts = 1; break;
        case O_NBXTALK: real_p.crosstalk = parse_prob(optarg, "--neighbour-crosstalk", &bad); real_opts = 1; break;
        case O_RDROP: real_p.dropout = parse_prob(optarg, "--random-dropout", &bad); real_opts = 1; break;
        case O_STREAKF: real_p.streak_fraction = parse_prob(optarg, "--streak-fraction", &bad); real_opts = 1; break;
        case O_STREAKN: real_p.streak_frames = parse_pos(optarg, "--streak-frames", &bad); real_opts = 1; break;
        case O_QUANTUM: real_p.quantum_m = parse_nonneg(optarg, "--quantum-m", &bad); real_opts = 1; break;
        case O_BIAS: real_p.bias_sd_m = parse_nonneg(optarg, "--bias-sd-m", &bad); real_opts = 1; break;
        case O_FLIP: link.faults.flip = parse_prob(optarg, "--flip", &bad); break;
        case O_DROP: link.faults.drop = parse_prob(optarg, "--drop", &bad); break;
        case O_GARBAGE: link.faults.garbage = parse_prob(optarg, "--garbage", &bad); break;
        case O_TRUNC: link.faults.truncate = parse_prob(optarg, "--truncate", &bad); break;
        case O_TRUTH: truth_path = optarg; break;
        case O_NOWAIT: wait_reader = 0; break;
        case O_WAITTO: wait_timeout = parse_pos(optarg, "--wait-timeout", &bad); break;
        case O_LINGER: linger_s = parse_pos(optarg, "--linger", &bad); break;
        case O_GOSTDIN: go_on_stdin = 1; wait_reader = 0; break;
        case O_PROTO:
            if (strcmp(optarg, "native") != 0) {
                fprintf(stderr, "firmware_sim: protocol '%s' is not implemented (native only)\n", optarg);
                bad = 1;
            }
            break;
        case O_HELP: fputs(usage, stdout); return 0;
        default: bad = 1;
        }
    }
    if (bad || optind != argc) {
        fputs(usage, stderr);
        return 2;
    }
    if (world_path == NULL)
        return die("--world is required");
    if (real_opts && !realistic)
        return die("the realistic sonar's options need --sonar realistic");
    if (hard_opts && realistic)
        return die("--specular-deg, --crosstalk and --dropout belong to --sonar paper; "
                   "realistic has its own (see --help)");
    if (use_pty + (port != NULL) > 1)
        return die("choose one of --pty and --port");
    if (!use_pty && port == NULL && out_path == NULL)
        return die("nowhere to send frames: give --pty, --port DEV or --out FILE");

    if (fw_world_load(&world, world_path, err, sizeof err) != 0)
        return die(err);
    if (route_path == NULL) {
        const char *dot = strrchr(world_path, '.');
        snprintf(route_buf, sizeof route_buf, "%.*s_route.csv",
                 (int)(dot ? dot - world_path : (long)strlen(world_path)), world_path);
        route_path = route_buf;
    }
    if (fw_route_load(&route, route_path, err, sizeof err) != 0)
        return die(err);
    if (fw_rig_load(&rig, rig_name, err, sizeof err) != 0)
        return die(err);
    {
        int32_t bad_sensor;
        int rc = sm_rig_check(&rig, world.resolution_m, &bad_sensor);
        if (rc != SM_OK) {
            snprintf(err, sizeof err, "rig %s, sensor %d: %s", rig_name, (int)bad_sensor, sm_strerror(rc));
            return die(err);
        }
    }
    if (realistic && fw_real_init(&real, &real_p, &rig, seed, err, sizeof err) != 0)
        return die(err);
    if (out_path && (link.out = fopen(out_path, "wb")) == NULL)
        return die("cannot open the --out file");
    if (truth_path && (link.truth = fopen(truth_path, "wb")) == NULL)
        return die("cannot open the --truth file");
    fw_rng_seed(&link.rng, seed * 0x9E3779B97F4A7C15ull + 1u);
    if (use_pty) {
        int watch = -1;
        if (fw_link_open_pty(&link, slave, sizeof slave, err, sizeof err) != 0)
            return die(err);
        if (wait_reader && (watch = fw_link_watch_reader(slave, IN_OPEN)) < 0)
            return die("cannot watch the pseudo-terminal for a reader (inotify); use --no-wait");
        printf("%s\n", slave);
        fflush(stdout);
        if (wait_reader && fw_link_wait_event(watch, -1, wait_timeout) != 0)
            return die("no reader opened the pseudo-terminal in time");
        if (go_on_stdin) {
            /* The parent opens the slave, lets pyserial flush its input,
             * then says go: no frame can fall into that flush. */
            char go[16];
            pid_t parent = getppid();
            if (fgets(go, sizeof go, stdin) == NULL)
                return die("stdin closed before go");
            /* The parent keeps our stdin open while it reads: its end
             * closing (even by SIGKILL) tells us the reader is gone. On
             * Linux its death also sends SIGTERM, should stdin be shared. */
            link.lifeline_fd = fileno(stdin);
#ifdef __linux__
            prctl(PR_SET_PDEATHSIG, SIGTERM);
            if (getppid() != parent)
                return die("the reader died before the first frame");
#else
            (void)parent;
#endif
        }
    } else if (port && fw_link_open_port(&link, port, baud, err, sizeof err) != 0) {
        return die(err);
    }
    {
        /* No SA_RESTART: a write blocked on a full, unread line returns. */
        struct sigaction sa;
        memset(&sa, 0, sizeof sa);
        sa.sa_handler = on_signal;
        sigaction(SIGINT, &sa, NULL);
        sigaction(SIGTERM, &sa, NULL);
        signal(SIGPIPE, SIG_IGN);
    }

    {
        fw_rng rng, fault_rng;
        double period = rate_hz > 0 ? 1.0 / rate_hz : dt;
        struct timespec ts;
        fw_rng_seed(&rng, seed);
        fw_rng_seed(&fault_rng, seed * 0xD1B54A32D192ED03ull + 7u);
        clock_gettime(CLOCK_MONOTONIC, &ts);
        t0 = (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
        for (k = 0; (max_frames < 0 || k < max_frames) && !fw_stop_requested; k++) {
            double s = speed * dt * (double)k;
            float ranges[SM_MAX_SENSORS];
            sm_frame frame;
            sm_pose pose;
            uint8_t bytes[SM_FRAME_MAX_BYTES];
            int n;
            if (s > route.length_m) {
                if (!loop)
                    break;
                s = fmod(s, route.length_m);
            }
            pose = fw_route_pose(&route, s);
            fw_sonar_sample(&world, &rig, &pose, &model, &rng, &fault_rng,
                            realistic ? &real : NULL, &ws, ranges);
            if (sm_frame_pack(&frame, &pose, ranges, rig.n_sensors) != SM_OK)
                return die("a reading does not fit the frame format");
            frame.seq = (uint32_t)k;
            frame.timestamp_us = (uint64_t)llround((double)k * dt * 1e6);
            frame.flags = SM_FRAME_FLAG_POSE_VALID | SM_FRAME_FLAG_SIMULATED;
            n = sm_frame_encode(&frame, bytes, sizeof bytes);
            if (!fast)
                sleep_until(t0 + (double)k * period);
            if (n < 0 || fw_link_send(&link, bytes, (size_t)n) != 0) {
                fprintf(stderr, "firmware_sim: the line went away after %ld frames\n", k);
                break;
            }
        }
    }
    if (use_pty) {
        /* Tell the parent how many bytes are on the line, then keep the
         * line up until the reader has taken them and closed its end:
         * closing the master first would throw away what is in flight. */
        int watch = fw_link_watch_reader(slave, IN_CLOSE_WRITE | IN_CLOSE_NOWRITE);
        printf("sent %llu frames %llu bytes\n", (unsigned long long)link.frames_sent,
               (unsigned long long)link.bytes_sent);
        fflush(stdout);
        if (watch >= 0 && !fw_stop_requested)
            fw_link_wait_event(watch, link.lifeline_fd, linger_s);
    }
    fw_link_close(&link, 10.0);
    if (link.out)
        fclose(link.out);
    if (link.truth)
        fclose(link.truth);
    fprintf(stderr, "firmware_sim: %llu frames, %llu damaged by faults, %llu bytes\n",
            (unsigned long long)link.frames_sent, (unsigned long long)link.frames_damaged,
            (unsigned long long)link.bytes_sent);
    fw_world_free(&world);
    fw_route_free(&route);
    return 0;
}
