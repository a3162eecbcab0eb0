/* Run: the robot along its route at constant speed, one ring of sonar
 * readings every dt, each frame handed to emit, in real time unless
 * --fast. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <time.h>
#include "fwsim.h"

static void sleep_until(double t_s)
{
    struct timespec ts;
    double left = t_s - fw_now_s();
    if (left <= 0)
        return;
    if (left > 1e9)
        left = 1e9;   /* 31 years; (time_t)1e300 is undefined (a --rate of 1e-300) */
    ts.tv_sec = (time_t)left;
    ts.tv_nsec = (long)((left - (double)ts.tv_sec) * 1e9);
    nanosleep(&ts, NULL);
}

void fw_run(const fw_options *o, const sim_world *w, const fw_route *route, const sm_rig *rig,
            sim_sonar *sonar, fw_link *l)
{
    /* The sonar's scratch: one cone at a time. */
    static sm_workspace ws;
    double period_s = o->rate_hz > 0 ? 1.0 / o->rate_hz : o->dt_s, t0_s = fw_now_s();
    long k;
    for (k = 0; (o->max_frames < 0 || k < o->max_frames) && !fw_stop_requested; k++) {
        double s_m = o->speed_m_s * o->dt_s * (double)k;
        float ranges[SM_MAX_SENSORS];
        sm_pose pose;
        if (s_m > route->length_m) {
            if (!o->loop)
                break;
            s_m = fmod(s_m, route->length_m);
        }
        pose = fw_route_pose(route, s_m);
        sim_sonar_sample(sonar, w, rig, &pose, &ws, ranges);
        if (!o->fast)
            sleep_until(t0_s + (double)k * period_s);
        if (fw_emit_frame(l, o, k, &pose, ranges, rig->n_sensors) != 0)
            break;
    }
}
