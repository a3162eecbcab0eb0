/* Emit: the frames of the drive onto the wire (link.c), and the
 * handshakes around them: a reader on the pty, stdin's go and lifeline,
 * and the linger after the last frame. */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <string.h>
#include <sys/inotify.h>
#include <sys/stat.h>
#ifdef __linux__
#include <sys/prctl.h>
#endif
#include <unistd.h>
#include "fwsim.h"

/* The parent opens the slave, lets pyserial flush its input, then says
 * go: no frame can fall into that flush. It keeps our stdin open while it
 * reads: its end closing (even by SIGKILL) tells us the reader is gone.
 * On Linux its death also sends SIGTERM, should stdin be shared. */
static int wait_for_go(fw_link *l, char *err, size_t err_len)
{
    char go[16];
    pid_t parent = getppid();
    if (fgets(go, sizeof go, stdin) == NULL) {
        snprintf(err, err_len, "stdin closed before go");
        return -1;
    }
    l->lifeline_fd = fileno(stdin);
#ifdef __linux__
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) {
        snprintf(err, err_len, "the reader died before the first frame");
        return -1;
    }
#else
    (void)parent;
#endif
    return 0;
}

/* Opened without O_TRUNC, emptied only once both are open: an earlier
 * --out is not lost to a --truth that cannot be opened, and an --out made
 * for a run that then does not start is removed. */
static FILE *open_log(const char *path, const char *role, int *created, char *err,
                      size_t err_len)
{
    struct stat st;
    FILE *fp = NULL;
    int fd;
    *created = stat(path, &st) != 0;
    if ((fd = open(path, O_WRONLY | O_CREAT | O_CLOEXEC, 0666)) < 0 ||
        (fp = fdopen(fd, "wb")) == NULL) {
        snprintf(err, err_len, "cannot open the %s file %s: %s", role, path, strerror(errno));
        if (fd >= 0)
            close(fd);
    }
    return fp;
}

/* Regular files only: a pipe or a terminal (/dev/stdout) has no length. */
static void empty_log(FILE *fp)
{
    struct stat st;
    if (fp && fstat(fileno(fp), &st) == 0 && S_ISREG(st.st_mode))
        (void)ftruncate(fileno(fp), 0);
}

static int open_logs(fw_link *l, const fw_options *o, char *err, size_t err_len)
{
    int out_created = 0, truth_created = 0;
    if (o->out_path && (l->out = open_log(o->out_path, "--out", &out_created, err, err_len)) == NULL)
        return -1;
    if (o->truth_path &&
        (l->truth = open_log(o->truth_path, "--truth", &truth_created, err, err_len)) == NULL) {
        if (out_created)
            unlink(o->out_path);
        return -1;
    }
    empty_log(l->out);
    empty_log(l->truth);
    return 0;
}

int fw_emit_open(fw_link *l, const fw_options *o, char *slave, size_t slave_len,
                 char *err, size_t err_len)
{
    memset(l, 0, sizeof *l);
    l->fd = l->pty_slave_fd = l->lifeline_fd = -1;
    l->faults = o->faults;
    sim_rng_seed(&l->rng, o->seed * 0x9E3779B97F4A7C15ull + 1u);
    if (o->use_pty) {
        int watch = -1;
        if (fw_link_open_pty(l, slave, slave_len, err, err_len) != 0)
            return -1;
        if (o->wait_reader && (watch = fw_link_watch_reader(slave, IN_OPEN)) < 0) {
            snprintf(err, err_len, "cannot watch the pseudo-terminal for a reader (inotify); use --no-wait");
            return -1;
        }
        printf("%s\n", slave);
        fflush(stdout);
        if (o->wait_reader && fw_link_wait_event(watch, -1, o->wait_timeout_s) != 0) {
            snprintf(err, err_len, "no reader opened the pseudo-terminal in time");
            return -1;
        }
        if (o->go_on_stdin && wait_for_go(l, err, err_len) != 0)
            return -1;
    } else if (o->port && fw_link_open_port(l, o->port, o->baud, err, err_len) != 0) {
        return -1;
    }
    /* The logs last: a line that never comes up leaves an earlier log as
     * it was. */
    return open_logs(l, o, err, err_len);
}

int fw_emit_frame(fw_link *l, const fw_options *o, long k, const sm_pose *pose,
                  const float *ranges_m, int32_t n_sensors)
{
    sm_frame frame;
    uint8_t bytes[SM_FRAME_MAX_BYTES];
    int n, rc = sm_frame_pack(&frame, pose, ranges_m, n_sensors);
    if (rc != SM_OK) {
        /* The route's waypoints are checked at load; this is the guard. */
        fprintf(stderr, "firmware_sim: frame %ld at (%.3f, %.3f) m: %s; stopped\n", k,
                (double)pose->x_m, (double)pose->y_m, sm_strerror(rc));
        l->failed_frame = 1;
        return -1;
    }
    frame.seq = (uint32_t)k;
    frame.timestamp_us = (uint64_t)llround((double)k * o->dt_s * 1e6);
    frame.flags = SM_FRAME_FLAG_POSE_VALID | SM_FRAME_FLAG_SIMULATED;
    n = sm_frame_encode(&frame, bytes, sizeof bytes);
    if (n < 0 || fw_link_send(l, bytes, (size_t)n) != 0) {
        if (l->failed_log == NULL)    /* a log's failure is said at the close */
            fprintf(stderr, "firmware_sim: the line went away after %ld frames\n", k);
        return -1;
    }
    return 0;
}

int fw_emit_close(fw_link *l, const fw_options *o, const char *slave, int sig)
{
    if (o->use_pty) {
        /* Tell the parent how many bytes are on the line, then keep the
         * line up until the reader has taken them and closed its end:
         * closing the master first would throw away what is in flight. */
        int watch = fw_link_watch_reader(slave, IN_CLOSE_WRITE | IN_CLOSE_NOWRITE);
        printf("sent %llu frames %llu bytes\n", (unsigned long long)l->frames_sent,
               (unsigned long long)l->bytes_sent);
        fflush(stdout);
        if (watch >= 0 && !fw_stop_requested)
            fw_link_wait_event(watch, l->lifeline_fd, o->linger_s);
    }
    fw_link_close(l, 10.0);
    errno = 0;
    if (l->out && fclose(l->out) != 0)
        fw_link_log_failed(l, "--out");
    if (l->truth && fclose(l->truth) != 0)
        fw_link_log_failed(l, "--truth");
    if (l->failed_frame)
        return 1;   /* said when it happened */
    if (l->failed_log) {
        fprintf(stderr, "firmware_sim: cannot write the %s file %s: %s\n", l->failed_log,
                strcmp(l->failed_log, "--out") ? o->truth_path : o->out_path,
                strerror(l->log_errno));
        return 1;
    }
    /* On a line, a stop is how the reader ends the run (README); a log cut
     * short by Ctrl-C must not pass for the whole route. */
    if (sig && !o->use_pty && o->port == NULL) {
        fprintf(stderr, "firmware_sim: interrupted after %llu frames (%s): %s holds %llu bytes\n", (unsigned long long)l->frames_sent,
                sig == SIGINT ? "SIGINT" : "SIGTERM", o->out_path,
                (unsigned long long)l->bytes_sent);
        return 128 + sig;
    }
    fprintf(stderr, "firmware_sim: %llu frame%s, %llu damaged by faults, %llu bytes\n",
            (unsigned long long)l->frames_sent, l->frames_sent == 1 ? "" : "s",
            (unsigned long long)l->frames_damaged, (unsigned long long)l->bytes_sent);
    return 0;
}
