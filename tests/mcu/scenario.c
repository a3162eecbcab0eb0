/* The MCU test scenario, compiled for the host and for the Cortex-M4F
 * (qemu mps2-an386) from this one file: frames of a drive down a
 * corridor are encoded, sent through the streaming decoder with garbage
 * and damage between them, and mapped by a recentring 128 x 128 window.
 * Everything printed -- decoded frames, counters, every logit -- is
 * compared between the two builds by tests/mcu/compare.py.
 *
 * The readings are made with integer arithmetic only, so both builds feed
 * the mapper the same bytes; only the mapper's float math may differ
 * (newlib's libm against glibc's). */
#include <stdint.h>
#include <string.h>
#include "sonarmap.h"
#include "platform.h"
#include "sim.h"

#define WIN 128
#define SPARE_ROWS 32
#define N_FRAMES 160
#define N_SENSORS 12

static float cells[WIN * (WIN + SPARE_ROWS)];
static sm_workspace ws;
static sm_mapper mapper;
static sm_decoder decoder;

/* ---- output: hex fields, one record per line -------------------------- */

static char line[WIN * 9 + 32];
static size_t line_len;

static void put(const char *s)
{
    while (*s != '\0' && line_len + 1 < sizeof line)
        line[line_len++] = *s++;
}

static void put_hex(uint32_t v)
{
    static const char digits[] = "0123456789abcdef";
    char s[10];
    int k;
    s[0] = ' ';
    for (k = 0; k < 8; k++)
        s[1 + k] = digits[(v >> (28 - 4 * k)) & 0xFu];
    s[9] = '\0';
    put(s);
}

static uint32_t float_bits(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

static void end_line(void)
{
    line[line_len++] = '\n';
    line[line_len] = '\0';
    mcu_write(line);
    line_len = 0;
}

/* ---- the corridor: integer-only readings ------------------------------ */

/* The robot drives at heading atan2(3, 4) (cos 0.8, sin 0.6: exact in mm)
 * down a corridor 2.4 m wide whose walls have doorways. For the paper12
 * ring each sensor's range to its wall, and how far along the corridor it
 * hits, are constants (mm); 0 means the beam runs along the corridor. */
static const int32_t wall_mm[N_SENSORS] = {0, 2150, 1136, 950, 1136, 2150,
                                           0, 2150, 1136, 950, 1136, 2150};
static const int32_t along_mm[N_SENSORS] = {0, 2078, 693, 0, -693, -2078,
                                            0, -2078, -693, 0, 693, 2078};
#define HEADING_URAD 643501

/* The project's one generator (sim/rng.c); its integer draw needs no
 * floating point, so the target runs it as the host does. */
static sim_rng rng = SIM_RNG_INIT(12345);
static uint32_t next(void)
{
    return (uint32_t)(sim_rng_u64(&rng) >> 40);
}

/* Left wall (sensors 1-5) has a door 0.9 m wide every 4 m, the right wall
 * every 4 m at another place; a beam through a door gets no echo. */
static int through_door(int32_t k, int32_t at_mm)
{
    int32_t m = ((at_mm % 4000) + 4000) % 4000;
    return k < 6 ? (m >= 1500 && m < 2400) : (m >= 3000 && m < 3900);
}

static void make_frame(int32_t i, sm_frame *f)
{
    int32_t s_mm = 100 * i, k;   /* 0.1 m a frame */
    memset(f, 0, sizeof *f);
    f->seq = (uint32_t)i + (i >= 80 ? 1u : 0u);   /* one frame never sent */
    f->timestamp_us = 4000000000ull + 100000ull * (uint64_t)i;
    f->x_mm = 1000 + s_mm * 4 / 5;
    f->y_mm = -500 + s_mm * 3 / 5;
    f->theta_urad = HEADING_URAD;
    f->flags = SM_FRAME_FLAG_POSE_VALID | SM_FRAME_FLAG_SIMULATED;
    f->n_sensors = N_SENSORS;
    for (k = 0; k < N_SENSORS; k++) {
        uint32_t roll = next() % 100;
        int32_t r = wall_mm[k] + (int32_t)(next() % 41) - 20;
        if (wall_mm[k] == 0 || through_door(k, s_mm + along_mm[k]) || roll < 4)
            f->range_mm[k] = SM_FRAME_NO_ECHO_MM;
        else if (roll < 6)
            f->range_mm[k] = 40;             /* below z_min: raised to it */
        else
            f->range_mm[k] = (uint16_t)r;
    }
}

/* ---- the run ---------------------------------------------------------- */

static void print_frame(const sm_frame *f)
{
    int32_t k;
    put("frame");
    put_hex(f->seq);
    put_hex((uint32_t)(f->timestamp_us >> 32));
    put_hex((uint32_t)f->timestamp_us);
    put_hex((uint32_t)f->x_mm);
    put_hex((uint32_t)f->y_mm);
    put_hex((uint32_t)f->theta_urad);
    put_hex(f->flags);
    put_hex(f->n_sensors);
    for (k = 0; k < f->n_sensors; k++)
        put_hex(f->range_mm[k]);
    end_line();
}

static int map_frame(const sm_frame *f)
{
    sm_pose pose;
    float ranges_m[SM_FRAME_MAX_SENSORS];
    int rc = sm_frame_unpack(f, &pose, ranges_m, SM_FRAME_MAX_SENSORS);
    if (rc < 0)
        return rc;
    rc = sm_grid_follow(&mapper.grid, cells, sizeof cells / sizeof cells[0],
                        pose.x_m, pose.y_m, 4, mapper.params.prior_logit, NULL, NULL);
    if (rc != SM_OK)
        return rc;
    return sm_mapper_update(&mapper, &pose, ranges_m, N_SENSORS);
}

/* Garbage before a frame: random bytes with false sync markers. */
static size_t garbage(uint8_t *out)
{
    size_t n = next() % 8, k;
    for (k = 0; k < n; k++) {
        uint32_t v = next();
        out[k] = (uint8_t)(v % 5 == 0 ? SM_FRAME_SYNC0 : v % 7 == 0 ? SM_FRAME_SYNC1 : v);
    }
    return n;
}

int main(void)
{
    sm_rig rig;
    sm_params params;
    uint8_t bytes[SM_FRAME_MAX_BYTES + 16];
    uint16_t crc = 0xFFFFu;
    int32_t i, r, c, decoded = 0;
    int rc;
    sm_rig_paper12(&rig);
    sm_params_default(&params, SM_METHOD_FM);
    rc = sm_mapper_init(&mapper, &(sm_grid_config){.cells = cells,
            .n_cells = sizeof cells / sizeof cells[0], .width = WIN, .height = WIN,
            .resolution_m = 0.1f, .origin_x_m = -5.4f, .origin_y_m = -6.9f}, &rig,
            &params, &ws);
    if (rc != SM_OK || sm_decoder_init(&decoder) != SM_OK) {
        mcu_write("init failed\n");
        return 1;
    }
    for (i = 0; i < N_FRAMES; i++) {
        sm_frame sent, got;
        size_t n = garbage(bytes), at = 0;
        make_frame(i, &sent);
        n += (size_t)sm_frame_encode(&sent, bytes + n, sizeof bytes - n);
        if (i % 10 == 9)
            bytes[n - 5] ^= 0x10u;          /* a damaged frame: CRC fails */
        /* Feed in chunks of 1..40 bytes. */
        while (at < n) {
            size_t chunk = 1 + next() % 40, used;
            if (chunk > n - at)
                chunk = n - at;
            while ((rc = sm_decoder_feed(&decoder, bytes + at, chunk, &used, &got)) == 1) {
                uint8_t again[SM_FRAME_MAX_BYTES];
                int len = sm_frame_encode(&got, again, sizeof again);
                print_frame(&got);
                decoded++;
                crc ^= sm_crc16(again, (size_t)len);
                if ((rc = map_frame(&got)) != SM_OK) {
                    put("update-error");
                    put_hex((uint32_t)rc);
                    end_line();
                }
                at += used;
                chunk -= used;
            }
            at += used;
        }
    }
    put("decoder");
    put_hex(decoder.frames_ok);
    put_hex((uint32_t)decoder.crc_errors);
    put_hex((uint32_t)decoder.bad_headers);
    put_hex((uint32_t)decoder.bytes_discarded);
    put_hex((uint32_t)decoder.seq_gaps);
    put_hex((uint32_t)decoder.seq_lost);
    put_hex(crc);
    end_line();
    put("stats");
    put_hex((uint32_t)mapper.stats.frames);
    put_hex((uint32_t)mapper.stats.rejected);
    put_hex((uint32_t)mapper.stats.readings);
    put_hex((uint32_t)mapper.stats.no_echo);
    put_hex((uint32_t)mapper.stats.short_reads);
    put_hex((uint32_t)mapper.stats.underflow);
    put_hex((uint32_t)mapper.stats.empty_cones);
    end_line();
    /* Origin: the window followed the robot by whole cells. */
    put("window");
    put_hex((uint32_t)(mapper.grid.cells - cells));
    put_hex(float_bits(mapper.grid.origin_x_m));
    put_hex(float_bits(mapper.grid.origin_y_m));
    end_line();
    for (r = 0; r < WIN; r++) {
        put("row");
        put_hex((uint32_t)r);
        for (c = 0; c < WIN; c++)
            put_hex(float_bits(mapper.grid.cells[r * WIN + c]));
        end_line();
    }
    put("end");
    put_hex((uint32_t)decoded);
    end_line();
    return decoded == 0;
}
