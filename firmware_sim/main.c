/* firmware_sim: drives a simulated robot along a route through a world and
 * sends its sonar ring's frames, as firmware would, on a pseudo-terminal,
 * a serial device or into a log file. See `firmware_sim --help`.
 * Parse (options.c), load, then run (run.c) into emit (emit.c). */
#define _POSIX_C_SOURCE 200809L
#include <signal.h>
#include <string.h>
#include <unistd.h>
#include "fwsim.h"

volatile sig_atomic_t fw_stop_requested;
static volatile sig_atomic_t caught_signal;   /* SIGINT or SIGTERM, 0: none */
static void on_signal(int sig)
{
    caught_signal = sig;
    fw_stop_requested = 1;
}

static int die(const char *msg)
{
    fprintf(stderr, "firmware_sim: %s\n", msg);
    return 1;
}

/* The rig, checked against the world's resolution, also as the sonar
 * samples it: with the simulator's p_hit lobe (--p-max, --sigma-phi) in
 * place of each sensor's, which the rasteriser would otherwise refuse at
 * every ping, leaving a ring that never echoes. */
static int load_rig(sm_rig *rig, const char *name, const sim_sonar_model *model,
                    float resolution_m, char *err, size_t err_len)
{
    sm_rig sampled;
    int32_t bad_sensor, k;
    int rc;
    if (fw_rig_load(rig, name, err, err_len) != 0)
        return -1;
    if ((rc = sm_rig_check(rig, resolution_m, &bad_sensor)) != SM_OK) {
        snprintf(err, err_len, "rig %s, sensor %d: %s", name, (int)bad_sensor, sm_strerror(rc));
        return -1;
    }
    sampled = *rig;
    for (k = 0; k < sampled.n_sensors; k++) {
        sampled.sensor[k].p_max = model->p_max;
        sampled.sensor[k].sigma_phi_rad = model->sigma_phi_rad;
    }
    if ((rc = sm_rig_check(&sampled, resolution_m, &bad_sensor)) != SM_OK) {
        snprintf(err, err_len, "--p-max %g with --sigma-phi %g: %s", (double)model->p_max,
                 (double)model->sigma_phi_rad, sm_strerror(rc));
        return -1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    static fw_options opt;
    static sim_sonar sonar;
    struct sigaction sa;
    sim_world world;
    fw_route route;
    fw_link link;
    sm_rig rig;
    char err[1024], slave[256] = "";
    int rc = fw_options_parse(&opt, argc, argv);
    if (rc >= 0)
        return rc;
    if (opt.print_rig) {
        if (fw_rig_load(&rig, opt.rig_name, err, sizeof err) != 0)
            return die(err);
        fw_rig_print(&rig, opt.rig_name, stdout);
        return 0;
    }
    if (fw_outputs_check(&opt, err, sizeof err) != 0 ||
        sim_world_load(&world, opt.world_path, err, sizeof err) != 0)
        return die(err);
    if (fw_route_load(&route, opt.route_path, err, sizeof err) != 0) {
        if (opt.route_path == opt.route_buf && access(opt.route_path, F_OK) != 0)   /* derived from --world */
            snprintf(err, sizeof err, "route %.900s: cannot open (no route beside the world): give "
                     "--route R.csv", opt.route_path);
        return die(err);
    }
    if (fw_route_check_world(&route, opt.route_path, &world, opt.world_path, err, sizeof err) != 0 ||
        load_rig(&rig, opt.rig_name, &opt.model, world.resolution_m, err, sizeof err) != 0 ||
        sim_sonar_init(&sonar, &opt.model, opt.realistic ? &opt.real : NULL, &rig, opt.seed,
                       err, sizeof err) != 0 ||
        fw_emit_open(&link, &opt, slave, sizeof slave, err, sizeof err) != 0)
        return die(err);
    /* No SA_RESTART: a write blocked on a full, unread line returns. */
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);

    fw_run(&opt, &world, &route, &rig, &sonar, &link);
    rc = fw_emit_close(&link, &opt, slave, caught_signal);
    sim_world_free(&world);
    fw_route_free(&route);
    return rc;
}
