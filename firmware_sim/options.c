/* firmware_sim's command line: the options of --help into fw_options,
 * each value checked, and the combinations that cannot work refused. */
#define _GNU_SOURCE
#include <ctype.h>
#include <errno.h>
#include <float.h>
#include <getopt.h>
#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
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
    "       firmware_sim [--rig paper12|RIG.toml] --print-rig\n"
    "                    prints the rig as read: every field of every sensor, as TOML\n"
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
    "Beside --pty or --port, --out logs the bytes sent. --out and --truth may not be an\n"
    "input, each other, a directory or a recorded log (LOG.meta.json beside it).\n"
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

/* A positive number stored as a float: one that float32 holds as neither
 * inf (1e39 was taken as a sigma of inf) nor 0. */
static float parse_pos_float(const char *s, const char *name, int *bad)
{
    double v = parse_pos(s, name, bad);
    float f = (float)v;
    if (!*bad && !(isfinite(f) && f >= FLT_MIN)) {
        fprintf(stderr, "firmware_sim: %s needs a positive number a float holds (%g to %g), not '%s'\n",
                name, (double)FLT_MIN, (double)FLT_MAX, s);
        *bad = 1;
    }
    return f;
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

/* A whole number in [lo, hi], decimal digits only: strtoull alone takes
 * "abc" as 0, "1x" as 1, "-1" as 2^64 - 1 and clamps an overflow. */
static unsigned long long parse_whole(const char *s, const char *name, unsigned long long lo,
                                      unsigned long long hi, int *bad)
{
    char *end;
    unsigned long long v;
    errno = 0;
    v = strtoull(s, &end, 10);
    if (!isdigit((unsigned char)*s) || *end || errno == ERANGE || v < lo || v > hi) {
        fprintf(stderr, "firmware_sim: %s needs a whole number in [%llu, %llu], not '%s'\n",
                name, lo, hi, s);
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

static int refuse(const char *msg)
{
    fprintf(stderr, "firmware_sim: %s\n", msg);
    return 1;
}

#define SEE_HELP "(firmware_sim --help lists every option)"

/* getopt's own complaint is silenced (opterr = 0): one line of ours, the
 * word as typed (without any "=value"), instead of its line and the usage. */
static int refuse_word(const char *word, int c, const struct option *opts)
{
    int len = (int)strcspn(word, "="), k, matches = 0;
    if (optopt > 0 && optopt < 256) {   /* a short option: "-qz" may be mid-word */
        fprintf(stderr, "firmware_sim: unknown option '-%c' " SEE_HELP "\n", optopt);
        return 1;
    }
    if (c == ':') {
        fprintf(stderr, "firmware_sim: %.*s needs a value " SEE_HELP "\n", len, word);
        return 1;
    }
    if (optopt >= 256 && strchr(word, '=')) {
        fprintf(stderr, "firmware_sim: %.*s takes no value " SEE_HELP "\n", len, word);
        return 1;
    }
    /* getopt_long takes a unique prefix (--wor for --world), refuses one
     * that fits several. */
    for (k = 0; opts[k].name && !strncmp(word, "--", 2) && len > 2; k++)
        matches += !strncmp(opts[k].name, word + 2, (size_t)len - 2);
    if (matches > 1)
        fprintf(stderr, "firmware_sim: ambiguous option '%.*s' " SEE_HELP "\n", len, word);
    else
        fprintf(stderr, "firmware_sim: unknown option '%.*s' " SEE_HELP "\n", len, word);
    return 1;
}

int fw_options_parse(fw_options *o, int argc, char **argv)
{
    enum { O_WORLD = 256, O_ROUTE, O_RIG, O_PTY, O_PORT, O_BAUD, O_OUT, O_RATE, O_FAST,
           O_FRAMES, O_LOOP, O_SEED, O_SPEED, O_DT, O_SIGMA, O_PMAX, O_SIGPHI, O_FLIP,
           O_DROP, O_GARBAGE, O_TRUNC, O_TRUTH, O_NOWAIT, O_WAITTO, O_LINGER, O_GOSTDIN, O_PROTO,
           O_HELP, O_SPECULAR, O_CROSSTALK, O_DROPOUT, O_SONAR, O_ESCAPE, O_ESCWIDTH,
           O_MULTIPATH, O_NBXTALK, O_RDROP, O_STREAKF, O_STREAKN, O_QUANTUM, O_BIAS, O_PRINTRIG };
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
        {"bias-sd-m", 1, 0, O_BIAS}, {"print-rig", 0, 0, O_PRINTRIG}, {0, 0, 0, 0}};
    int bad = 0, real_opts = 0, hard_opts = 0, c;
    memset(o, 0, sizeof *o);
    o->rig_name = "paper12";
    o->wait_reader = 1;
    o->baud = 115200;
    o->max_frames = -1;
    o->speed_m_s = 0.5;
    o->dt_s = 0.1;
    o->wait_timeout_s = 30.0;
    o->linger_s = 30.0;
    o->seed = 1;
    sim_sonar_paper(&o->model);
    sim_real_preset(&o->real);
    opterr = 0;
    while ((c = getopt_long(argc, argv, ":", opts, NULL)) != -1) {
        switch (c) {
        case O_WORLD: o->world_path = optarg; break;
        case O_ROUTE: o->route_path = optarg; break;
        case O_RIG: o->rig_name = optarg; break;
        case O_PTY: o->use_pty = 1; break;
        case O_PORT: o->port = optarg; break;
        case O_BAUD: o->baud = (long)parse_whole(optarg, "--baud", 1, 1000000000, &bad); break;
        case O_OUT: o->out_path = optarg; break;
        case O_RATE: o->rate_hz = parse_pos(optarg, "--rate", &bad); break;
        case O_FAST: o->fast = 1; break;
        case O_FRAMES: o->max_frames = (long)parse_whole(optarg, "--frames", 1, LONG_MAX, &bad); break;
        case O_LOOP: o->loop = 1; break;
        case O_SEED: o->seed = parse_whole(optarg, "--seed", 0, UINT64_MAX, &bad); break;
        case O_SPEED: o->speed_m_s = parse_pos(optarg, "--speed", &bad); break;
        case O_DT: o->dt_s = parse_pos(optarg, "--dt", &bad); break;
        case O_SIGMA: o->model.sigma_m = parse_pos_float(optarg, "--sigma", &bad); break;
        case O_PMAX: o->model.p_max = (float)parse_prob(optarg, "--p-max", &bad); break;
        case O_SIGPHI: o->model.sigma_phi_rad = parse_pos_float(optarg, "--sigma-phi", &bad); break;
        case O_SPECULAR: {
            double deg = parse_pos(optarg, "--specular-deg", &bad);
            if (deg >= 90.0) {
                fprintf(stderr, "firmware_sim: --specular-deg needs an angle below 90, not '%s'\n", optarg);
                bad = 1;
            }
            o->model.specular_rad = (float)(deg * M_PI / 180.0);
            hard_opts = 1;
            break;
        }
        case O_CROSSTALK: o->model.crosstalk = parse_prob(optarg, "--crosstalk", &bad); hard_opts = 1; break;
        case O_DROPOUT: o->model.dropout = parse_prob(optarg, "--dropout", &bad); hard_opts = 1; break;
        case O_SONAR:
            if (!strcmp(optarg, "realistic"))
                o->realistic = 1;
            else if (!strcmp(optarg, "paper"))
                o->realistic = 0;
            else {
                fprintf(stderr, "firmware_sim: --sonar takes paper or realistic, not '%s'\n", optarg);
                bad = 1;
            }
            break;
        case O_ESCAPE: o->real.escape_mid_rad = parse_angle(optarg, "--escape-deg", &bad); real_opts = 1; break;
        case O_ESCWIDTH: o->real.escape_width_rad = parse_angle(optarg, "--escape-width-deg", &bad); real_opts = 1; break;
        case O_MULTIPATH: o->real.multipath = parse_prob(optarg, "--multipath", &bad); real_opts = 1; break;
        case O_NBXTALK: o->real.crosstalk = parse_prob(optarg, "--neighbour-crosstalk", &bad); real_opts = 1; break;
        case O_RDROP: o->real.dropout = parse_prob(optarg, "--random-dropout", &bad); real_opts = 1; break;
        case O_STREAKF: o->real.streak_fraction = parse_prob(optarg, "--streak-fraction", &bad); real_opts = 1; break;
        case O_STREAKN: o->real.streak_frames = parse_pos(optarg, "--streak-frames", &bad); real_opts = 1; break;
        case O_QUANTUM: o->real.quantum_m = parse_nonneg(optarg, "--quantum-m", &bad); real_opts = 1; break;
        case O_BIAS: o->real.bias_sd_m = parse_nonneg(optarg, "--bias-sd-m", &bad); real_opts = 1; break;
        case O_FLIP: o->faults.flip = parse_prob(optarg, "--flip", &bad); break;
        case O_DROP: o->faults.drop = parse_prob(optarg, "--drop", &bad); break;
        case O_GARBAGE: o->faults.garbage = parse_prob(optarg, "--garbage", &bad); break;
        case O_TRUNC: o->faults.truncate = parse_prob(optarg, "--truncate", &bad); break;
        case O_TRUTH: o->truth_path = optarg; break;
        case O_NOWAIT: o->wait_reader = 0; break;
        case O_WAITTO: o->wait_timeout_s = parse_pos(optarg, "--wait-timeout", &bad); break;
        case O_LINGER: o->linger_s = parse_pos(optarg, "--linger", &bad); break;
        case O_GOSTDIN: o->go_on_stdin = 1; o->wait_reader = 0; break;
        case O_PROTO:
            if (strcmp(optarg, "native") != 0) {
                fprintf(stderr, "firmware_sim: protocol '%s' is not implemented (native only)\n", optarg);
                bad = 1;
            }
            break;
        case O_PRINTRIG: o->print_rig = 1; break;
        case O_HELP: fputs(usage, stdout); return 0;
        default: return refuse_word(argv[optind - 1], c, opts);
        }
    }
    /* A bad value has had its line. Status 1 for every mistake, as the
     * bridge's command lines. */
    if (bad)
        return 1;
    if (optind != argc) {
        fprintf(stderr, "firmware_sim: unexpected argument '%s' " SEE_HELP "\n", argv[optind]);
        return 1;
    }
    if (o->print_rig)
        return -1;
    if (o->world_path == NULL)
        return refuse("--world is required");
    if (real_opts && !o->realistic)
        return refuse("the realistic sonar's options need --sonar realistic");
    if (hard_opts && o->realistic)
        return refuse("--specular-deg, --crosstalk and --dropout belong to --sonar paper; "
                      "realistic has its own (see --help)");
    if (o->use_pty + (o->port != NULL) > 1)
        return refuse("choose one of --pty and --port");
    if (o->fast && o->rate_hz > 0)
        return refuse("choose one of --rate and --fast");
    if (!o->use_pty && o->port == NULL && o->out_path == NULL)
        return refuse("nowhere to send frames: give --pty, --port DEV or --out FILE");
    if (o->route_path == NULL) {
        const char *dot = strrchr(o->world_path, '.');
        snprintf(o->route_buf, sizeof o->route_buf, "%.*s_route.csv",
                 (int)(dot ? dot - o->world_path : (long)strlen(o->world_path)), o->world_path);
        o->route_path = o->route_buf;
    }
    return -1;
}
