/* The wire: a pseudo-terminal, a serial device or nothing, a log of what
 * was sent, and the fault injection between the encoder and the wire. */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <stdlib.h>
#include <string.h>
#include <sys/inotify.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>
#include "fwsim.h"

double fw_now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

int fw_link_open_pty(fw_link *l, char *slave_path, size_t len, char *err, size_t err_len)
{
    struct termios tio;
    int m = posix_openpt(O_RDWR | O_NOCTTY);
    const char *name;
    if (m < 0 || grantpt(m) != 0 || unlockpt(m) != 0 || (name = ptsname(m)) == NULL) {
        snprintf(err, err_len, "cannot open a pseudo-terminal: %s", strerror(errno));
        if (m >= 0)
            close(m);
        return -1;
    }
    snprintf(slave_path, len, "%s", name);
    /* Our own slave descriptor: the line stays up between readers, and raw
     * mode set on it holds for whoever opens the slave next. */
    l->pty_slave_fd = open(slave_path, O_RDWR | O_NOCTTY);
    if (l->pty_slave_fd < 0 || tcgetattr(l->pty_slave_fd, &tio) != 0) {
        snprintf(err, err_len, "cannot open %s: %s", slave_path, strerror(errno));
        close(m);
        return -1;
    }
    cfmakeraw(&tio);
    tcsetattr(l->pty_slave_fd, TCSANOW, &tio);
    /* Our own slave descriptor means the master never sees a hang-up: a
     * reader that dies leaves a full queue and a write that blocks for
     * ever. Non-blocking writes wait in poll() instead, watching the stop
     * flag and the lifeline (write_all). */
    fcntl(m, F_SETFL, fcntl(m, F_GETFL) | O_NONBLOCK);
    l->fd = m;
    return 0;
}

static speed_t baud_constant(long baud)
{
    switch (baud) {
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    case 460800: return B460800;
    case 921600: return B921600;
    default: return 0;
    }
}

int fw_link_open_port(fw_link *l, const char *dev, long baud, char *err, size_t err_len)
{
    struct termios tio;
    speed_t sp = baud_constant(baud);
    int fd;
    if (sp == 0) {
        snprintf(err, err_len, "unsupported baud rate %ld", baud);
        return -1;
    }
    fd = open(dev, O_RDWR | O_NOCTTY);
    if (fd < 0) {
        snprintf(err, err_len, "cannot open %s: %s%s", dev, strerror(errno),
                 errno == EACCES ? " (add yourself to the dialout group)" : "");
        return -1;
    }
    if (tcgetattr(fd, &tio) == 0) {
        cfmakeraw(&tio);
        cfsetispeed(&tio, sp);
        cfsetospeed(&tio, sp);
        tcsetattr(fd, TCSANOW, &tio);
    }
    l->fd = fd;
    return 0;
}

/* 1 if the lifeline is at EOF (or broken): whoever reads us is gone. */
static int lifeline_cut(int fd)
{
    char c;
    struct pollfd p = {fd, POLLIN, 0};
    if (fd < 0 || poll(&p, 1, 0) <= 0)
        return 0;
    return read(fd, &c, 1) <= 0;
}

/* The poll() timeout bounds how late a stop flag set just before poll()
 * is seen (a signal there does not interrupt it). */
#define WAIT_SLICE_MS 100

int fw_link_watch_reader(const char *slave_path, uint32_t events)
{
    int in = inotify_init1(IN_CLOEXEC);
    if (in >= 0 && inotify_add_watch(in, slave_path, events) < 0) {
        close(in);
        in = -1;
    }
    return in;
}

int fw_link_wait_event(int watch_fd, int lifeline_fd, double timeout_s)
{
    char buf[4096];
    double deadline = fw_now_s() + timeout_s;
    int rc = -1;
    for (;;) {
        struct pollfd p[2] = {{watch_fd, POLLIN, 0}, {lifeline_fd, POLLIN, 0}};
        double left = deadline - fw_now_s();
        int n;
        if (left <= 0 || fw_stop_requested)
            break;
        if (lifeline_cut(lifeline_fd)) {
            fw_stop_requested = 1;
            break;
        }
        n = poll(p, lifeline_fd >= 0 ? 2 : 1, left * 1000 < WAIT_SLICE_MS ? (int)(left * 1000) + 1
                                                                        : WAIT_SLICE_MS);
        if (n > 0 && (p[0].revents & POLLIN) && read(watch_fd, buf, sizeof buf) > 0) {
            rc = 0;
            break;
        }
        if (n < 0 && (errno != EINTR || fw_stop_requested))
            break;
    }
    close(watch_fd);
    return rc;
}

static int write_all(fw_link *l, const uint8_t *p, size_t n)
{
    while (n > 0) {
        ssize_t w;
        if (lifeline_cut(l->lifeline_fd))
            fw_stop_requested = 1;       /* nobody wants the rest */
        if (fw_stop_requested)
            return -1;
        w = write(l->fd, p, n);
        if (w < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
            struct pollfd q[2] = {{l->fd, POLLOUT, 0}, {l->lifeline_fd, POLLIN, 0}};
            poll(q, l->lifeline_fd >= 0 ? 2 : 1, WAIT_SLICE_MS);
            continue;
        }
        if (w < 0) {
            if (errno == EINTR && !fw_stop_requested)
                continue;
            return -1;
        }
        p += w;
        n -= (size_t)w;
    }
    return 0;
}

int fw_link_log_failed(fw_link *l, const char *role)
{
    if (l->failed_log == NULL) {
        l->failed_log = role;
        l->log_errno = errno ? errno : EIO;
    }
    return -1;
}

static int write_log(fw_link *l, FILE *fp, const char *role, const void *p, size_t n)
{
    errno = 0;
    return fp && fwrite(p, 1, n, fp) != n ? fw_link_log_failed(l, role) : 0;
}

static int emit(fw_link *l, const uint8_t *p, size_t n)
{
    if (n == 0)
        return 0;
    if (write_log(l, l->out, "--out", p, n) != 0)
        return -1;
    if (l->fd >= 0 && write_all(l, p, n) != 0)
        return -1;
    l->bytes_sent += n;
    return 0;
}

int fw_link_send(fw_link *l, const uint8_t *frame, size_t n)
{
    uint8_t wire[2 * SM_FRAME_MAX_BYTES + 64];
    size_t len = 0, i, keep = n;
    const fw_faults *f = &l->faults;
    int damaged = 0;
    if (write_log(l, l->truth, "--truth", frame, n) != 0)
        return -1;
    if (f->garbage > 0 && sim_rng_uniform(&l->rng) < f->garbage) {
        size_t g = 1 + sim_rng_u64(&l->rng) % 40;
        for (i = 0; i < g; i++)
            wire[len++] = (uint8_t)sim_rng_u64(&l->rng);
    }
    if (f->truncate > 0 && sim_rng_uniform(&l->rng) < f->truncate) {
        keep = (size_t)(sim_rng_u64(&l->rng) % n);
        damaged = 1;
    }
    for (i = 0; i < keep; i++) {
        uint8_t b = frame[i];
        if (f->drop > 0 && sim_rng_uniform(&l->rng) < f->drop) {
            damaged = 1;
            continue;
        }
        if (f->flip > 0 && sim_rng_uniform(&l->rng) < f->flip) {
            b ^= (uint8_t)(1u << (sim_rng_u64(&l->rng) % 8));
            damaged = 1;
        }
        wire[len++] = b;
    }
    l->frames_sent++;
    l->frames_damaged += (uint64_t)damaged;
    return emit(l, wire, len);
}

void fw_link_close(fw_link *l, double drain_timeout_s)
{
    errno = 0;
    if (l->out && fflush(l->out) != 0)
        fw_link_log_failed(l, "--out");
    if (l->truth && fflush(l->truth) != 0)
        fw_link_log_failed(l, "--truth");
    if (l->pty_slave_fd >= 0) {
        /* The reader shares the slave's input queue with our descriptor:
         * wait until it has taken everything before hanging up, or the
         * last frames die with the line. The kernel moves bytes from the
         * master to that queue asynchronously, so an empty queue must stay
         * empty for a while (20 looks, 10 ms apart) to count. Told to
         * stop, nobody wants the rest: hang up at once. */
        double deadline = fw_now_s() + drain_timeout_s;
        int pending = 0, quiet = 0;
        if (!fw_stop_requested)
            tcdrain(l->fd);
        while (!fw_stop_requested && !lifeline_cut(l->lifeline_fd) && quiet < 20 &&
               fw_now_s() < deadline &&
               ioctl(l->pty_slave_fd, FIONREAD, &pending) == 0) {
            struct timespec ts = {0, 10 * 1000 * 1000};
            quiet = pending > 0 ? 0 : quiet + 1;
            nanosleep(&ts, NULL);
        }
        close(l->pty_slave_fd);
        l->pty_slave_fd = -1;
    } else if (l->fd >= 0) {
        tcdrain(l->fd);
    }
    if (l->fd >= 0)
        close(l->fd);
    l->fd = -1;
}
