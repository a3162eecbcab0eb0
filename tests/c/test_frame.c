/* The C frame codec against docs/protocol_vectors.txt (shared with the
 * Python decoder), plus a streaming decoder fed in every chunking. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sonarmap.h"
#include "check.h"
#include "sim.h"

static size_t from_hex(const char *hex, uint8_t *out, size_t cap)
{
    size_t n = 0;
    unsigned v;
    while (hex[0] && hex[1] && n < cap && sscanf(hex, "%2x", &v) == 1) {
        out[n++] = (uint8_t)v;
        hex += 2;
    }
    return n;
}

/* "seq=..;t=..;x=..;y=..;th=..;flags=..;r=a,b,c" -> frame */
static int parse_fields(const char *s, sm_frame *f)
{
    unsigned long seq, flags;
    unsigned long long t;
    long x, y, th;
    int used = 0, k = 0;
    if (sscanf(s, "seq=%lu;t=%llu;x=%ld;y=%ld;th=%ld;flags=%lu;r=%n",
               &seq, &t, &x, &y, &th, &flags, &used) != 6 || used == 0)
        return 0;
    memset(f, 0, sizeof *f);
    f->seq = (uint32_t)seq;
    f->timestamp_us = t;
    f->x_mm = (int32_t)x;
    f->y_mm = (int32_t)y;
    f->theta_urad = (int32_t)th;
    f->flags = (uint8_t)flags;
    s += used;
    while (*s && *s != '/' && *s != ' ' && k < SM_FRAME_MAX_SENSORS) {
        f->range_mm[k++] = (uint16_t)strtoul(s, (char **)&s, 10);
        if (*s == ',')
            s++;
    }
    f->n_sensors = (uint8_t)k;
    for (; k < SM_FRAME_MAX_SENSORS; k++)
        f->range_mm[k] = SM_FRAME_NO_ECHO_MM;
    return 1;
}

static int same_frame(const sm_frame *a, const sm_frame *b)
{
    return a->seq == b->seq && a->timestamp_us == b->timestamp_us &&
           a->x_mm == b->x_mm && a->y_mm == b->y_mm &&
           a->theta_urad == b->theta_urad && a->flags == b->flags &&
           a->n_sensors == b->n_sensors &&
           memcmp(a->range_mm, b->range_mm, sizeof a->range_mm) == 0;
}

static int expected_code(const char *expect)
{
    if (!strcmp(expect, "crc")) return SM_ERR_FRAME_CRC;
    if (!strcmp(expect, "version")) return SM_ERR_FRAME_VERSION;
    if (!strcmp(expect, "length")) return SM_ERR_FRAME_LENGTH;
    if (!strcmp(expect, "short")) return SM_ERR_FRAME_SHORT;
    if (!strcmp(expect, "sync")) return SM_ERR_FRAME_SYNC;
    return 1;
}

static unsigned long long counter(const char *spec, const char *name)
{
    const char *p = strstr(spec, name);
    return p ? strtoull(p + strlen(name) + 1, NULL, 10) : ~0ull;
}

/* Feeds bytes in chunks of `chunk` and collects the frames. */
static int feed_all(sm_decoder *d, const uint8_t *b, size_t n, size_t chunk,
                    sm_frame *frames, int cap)
{
    int got = 0;
    size_t at = 0;
    sm_decoder_init(d);
    while (at < n) {
        size_t len = n - at < chunk ? n - at : chunk, used = 0;
        sm_frame f;
        int rc;
        while ((rc = sm_decoder_feed(d, b + at, len, &used, &f)) == 1) {
            if (got < cap)
                frames[got++] = f;
            at += used;
            len -= used;
        }
        at += used;
    }
    return got;
}

static void test_vectors(const char *path)
{
    char line[4096];
    FILE *fp = fopen(path, "r");
    int n_vectors = 0;
    CHECK(fp != NULL, "cannot open %s", path);
    if (fp == NULL)
        return;
    while (fgets(line, sizeof line, fp)) {
        char *name, *expect, *fields, *hex;
        uint8_t bytes[1024];
        size_t n;
        if (line[0] == '#' || line[0] == '\n')
            continue;
        name = strtok(line, "|");
        expect = strtok(NULL, "|");
        fields = strtok(NULL, "|");
        hex = strtok(NULL, "|\n");
        if (!name || !expect || !fields || !hex)
            continue;
        while (*expect == ' ') expect++;
        while (*fields == ' ') fields++;
        while (*hex == ' ') hex++;
        expect[strcspn(expect, " ")] = 0;
        n = from_hex(hex, bytes, sizeof bytes);
        n_vectors++;
        if (!strncmp(expect, "stream:", 7)) {
            sm_frame frames[8], want[2];
            sm_decoder d;
            size_t chunk;
            const char *second = strchr(fields, '/');
            CHECK(parse_fields(fields, &want[0]) && second && parse_fields(second + 1, &want[1]),
                  "%s: fields", name);
            for (chunk = 1; chunk <= n; chunk += (chunk < 8 ? 1 : 37)) {
                int got = feed_all(&d, bytes, n, chunk, frames, 8);
                CHECK(got == 2 && same_frame(&frames[0], &want[0]) &&
                      same_frame(&frames[1], &want[1]), "%s chunk %zu: %d frames", name, chunk, got);
                CHECK(d.frames_ok == counter(expect, "frames_ok") &&
                      d.crc_errors == counter(expect, "crc_errors") &&
                      d.bad_headers == counter(expect, "bad_headers") &&
                      d.bytes_discarded == counter(expect, "bytes_discarded") &&
                      d.seq_gaps == counter(expect, "seq_gaps") &&
                      d.seq_lost == counter(expect, "seq_lost"),
                      "%s chunk %zu: ok %llu crc %llu bad %llu discarded %llu gaps %llu lost %llu",
                      name, chunk, (unsigned long long)d.frames_ok,
                      (unsigned long long)d.crc_errors, (unsigned long long)d.bad_headers,
                      (unsigned long long)d.bytes_discarded, (unsigned long long)d.seq_gaps,
                      (unsigned long long)d.seq_lost);
            }
            continue;
        }
        {
            sm_frame got, want;
            uint8_t again[SM_FRAME_MAX_BYTES];
            int rc = sm_frame_decode(bytes, n, &got), want_rc = expected_code(expect);
            if (want_rc == 1) {
                CHECK(rc == (int)n, "%s: decode returned %d for %zu bytes", name, rc, n);
                CHECK(parse_fields(fields, &want) && same_frame(&got, &want), "%s: fields differ", name);
                CHECK(sm_frame_encode(&want, again, sizeof again) == (int)n &&
                      memcmp(again, bytes, n) == 0, "%s: re-encoding differs", name);
            } else {
                CHECK(rc == want_rc, "%s: decode returned %d, expected %d", name, rc, want_rc);
            }
        }
    }
    fclose(fp);
    CHECK(n_vectors >= 6, "only %d vectors", n_vectors);
    printf("frame vectors: %d read from %s\n", n_vectors, path);
}

/* The simulation's generator (sim/rng.c). */
static sim_rng rng = SIM_RNG_INIT(0x2545F4914F6CDD1Dull);
static uint32_t next(void) { return (uint32_t)(sim_rng_u64(&rng) >> 32); }

/* Good frames with random garbage between them, fed in random chunks:
 * every frame comes out, in order, and nothing else does unless the
 * garbage happens to hold a valid frame (it cannot: garbage is < 32 B). */
static void test_stream_with_garbage(void)
{
    static uint8_t stream[200000];
    static sm_frame sent[1500], got[1600];
    size_t n = 0;
    int k, n_got;
    sm_decoder d;
    for (k = 0; k < 1500; k++) {
        int j, g = (int)(next() % 24);
        sm_frame *f = &sent[k];
        memset(f, 0, sizeof *f);
        f->seq = (uint32_t)k;
        f->timestamp_us = (uint64_t)k * 100000u;
        f->n_sensors = (uint8_t)(1 + next() % SM_FRAME_MAX_SENSORS);
        f->x_mm = (int32_t)(next() % 100000) - 50000;
        for (j = 0; j < SM_FRAME_MAX_SENSORS; j++)
            f->range_mm[j] = j < f->n_sensors ? (uint16_t)next() : SM_FRAME_NO_ECHO_MM;
        for (j = 0; j < g; j++)
            stream[n++] = (next() % 4 == 0) ? SM_FRAME_SYNC0 : (uint8_t)next();
        n += (size_t)sm_frame_encode(f, stream + n, sizeof stream - n);
    }
    n_got = feed_all(&d, stream, n, 1 + next() % 200, got, 1600);
    CHECK(n_got == 1500, "decoded %d of 1500", n_got);
    for (k = 0; k < n_got && k < 1500; k++)
        if (!same_frame(&got[k], &sent[k])) {
            CHECK(0, "frame %d differs", k);
            break;
        }
    CHECK(d.crc_errors + d.bad_headers <= d.bytes_discarded, "counters");
}

static void test_reading_conversions(void)
{
    sm_frame f;
    sm_pose pose = {-1.2345f, 70.0f, -3.14159f}, back;
    float ranges[3] = {0.25f, 1.0f / 0.0f, 2.9996f}, out[3];
    CHECK(sm_frame_pack(&f, &pose, ranges, 3) == SM_OK, "pack");
    CHECK(f.x_mm == -1235 && f.y_mm == 70000 && f.theta_urad == -3141590, "pose %d %d %d",
          (int)f.x_mm, (int)f.y_mm, (int)f.theta_urad);
    CHECK(f.range_mm[0] == 250 && f.range_mm[1] == SM_FRAME_NO_ECHO_MM && f.range_mm[2] == 3000, "ranges");
    CHECK(sm_frame_unpack(&f, &back, out, 3) == 3 && out[1] > 1e30f && out[0] == 0.25f, "unpack");
    ranges[0] = -0.1f;
    CHECK(sm_frame_pack(&f, &pose, ranges, 3) == SM_ERR_READING, "negative range");
    pose.x_m = 3.0e6f;
    ranges[0] = 0.1f;
    CHECK(sm_frame_pack(&f, &pose, ranges, 3) == SM_ERR_POSE, "pose out of range");
    CHECK(sm_crc16((const uint8_t *)"123456789", 9) == 0x29B1, "CRC-16/CCITT-FALSE check value");
}

/* A decoder that never went through sm_decoder_init: its len is garbage.
 * Before the guard, feeding it ran memcpy and the resync scan off buf
 * (ASan: stack-buffer-overflow in sm_decoder_feed). */
static void test_decoder_not_init(void)
{
    sm_decoder d;
    sm_frame f;
    uint8_t bytes[64];
    size_t used = 12345;
    memset(&d, 0, sizeof d);
    memset(bytes, SM_FRAME_SYNC0, sizeof bytes);
    d.len = sizeof d.buf + 1;
    CHECK(sm_decoder_feed(&d, bytes, sizeof bytes, &used, &f) == SM_ERR_NOT_INIT &&
          used == 0 && d.len == sizeof d.buf + 1 && d.bytes_discarded == 0,
          "uninitialised decoder: refused, nothing taken");
    d.len = (size_t)-1;
    CHECK(sm_decoder_feed(&d, bytes, sizeof bytes, &used, &f) == SM_ERR_NOT_INIT,
          "len SIZE_MAX refused");
    CHECK(sm_decoder_init(&d) == SM_OK && sm_decoder_feed(&d, bytes, sizeof bytes, &used, &f) == 0 &&
          used == sizeof bytes, "after init it takes the bytes");
    CHECK(sm_crc16(NULL, 5) == 0xFFFFu, "CRC of NULL is the init value");
}

int main(int argc, char **argv)
{
    test_decoder_not_init();
    test_vectors(argc > 1 ? argv[1] : "docs/protocol_vectors.txt");
    test_stream_with_garbage();
    test_reading_conversions();
    printf("%d passed, %d failed\n", n_pass, n_fail);
    return n_fail != 0;
}
