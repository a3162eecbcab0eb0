/* The native frame codec: encode, decode at a position, and a streaming
 * decoder that resynchronises after garbage (docs/protocol.md). */
#include <string.h>
#include "sm_internal.h"

#if SM_FRAME_MAX_BYTES != SM_FRAME_HEADER_BYTES + 2 * SM_FRAME_MAX_SENSORS + 2
#error "SM_FRAME_MAX_BYTES must match the layout"
#endif

/* Byte offsets of the v1 layout. */
enum {
    OFF_VERSION = 2, OFF_LENGTH = 3, OFF_COUNT = 4, OFF_FLAGS = 5,
    OFF_SEQ = 6, OFF_TIME = 10, OFF_X = 18, OFF_Y = 22, OFF_THETA = 26,
    OFF_RANGES = SM_FRAME_HEADER_BYTES
};

uint16_t sm_crc16(const uint8_t *data, size_t n)
{
    uint16_t crc = 0xFFFFu;
    size_t i;
    int b;
    if (data == NULL)
        return crc;
    for (i = 0; i < n; i++) {
        crc ^= (uint16_t)(data[i] << 8);
        for (b = 0; b < 8; b++)
            crc = (uint16_t)((crc & 0x8000u) ? ((unsigned)crc << 1) ^ 0x1021u
                                               : (unsigned)crc << 1);
    }
    return crc;
}

int sm_frame_size(int32_t n_sensors)
{
    if (n_sensors < 1 || n_sensors > SM_FRAME_MAX_SENSORS)
        return SM_ERR_SENSOR_COUNT;
    return SM_FRAME_HEADER_BYTES + 2 * n_sensors + 2;
}

static void put_u16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

static void put_u32(uint8_t *p, uint32_t v)
{
    put_u16(p, (uint16_t)v);
    put_u16(p + 2, (uint16_t)(v >> 16));
}

static uint16_t get_u16(const uint8_t *p)
{
    return (uint16_t)(p[0] | (p[1] << 8));
}

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)get_u16(p) | ((uint32_t)get_u16(p + 2) << 16);
}

int sm_frame_encode(const sm_frame *frame, uint8_t *buf, size_t cap)
{
    int size, k;
    if (frame == NULL || buf == NULL)
        return SM_ERR_NULL;
    if ((size = sm_frame_size(frame->n_sensors)) < 0)
        return size;
    if (cap < (size_t)size)
        return SM_ERR_BUFFER;
    buf[0] = SM_FRAME_SYNC0;
    buf[1] = SM_FRAME_SYNC1;
    buf[OFF_VERSION] = SM_FRAME_VERSION;
    buf[OFF_LENGTH] = (uint8_t)size;
    buf[OFF_COUNT] = frame->n_sensors;
    buf[OFF_FLAGS] = frame->flags;
    put_u32(buf + OFF_SEQ, frame->seq);
    put_u32(buf + OFF_TIME, (uint32_t)frame->timestamp_us);
    put_u32(buf + OFF_TIME + 4, (uint32_t)(frame->timestamp_us >> 32));
    put_u32(buf + OFF_X, (uint32_t)frame->x_mm);
    put_u32(buf + OFF_Y, (uint32_t)frame->y_mm);
    put_u32(buf + OFF_THETA, (uint32_t)frame->theta_urad);
    for (k = 0; k < frame->n_sensors; k++)
        put_u16(buf + OFF_RANGES + 2 * k, frame->range_mm[k]);
    put_u16(buf + size - 2, sm_crc16(buf + OFF_VERSION, (size_t)size - 4));
    return size;
}

/* Two's complement from the wire without implementation-defined casts. */
static int32_t to_i32(uint32_t v)
{
    return v <= 0x7FFFFFFFu ? (int32_t)v : -(int32_t)(~v) - 1;
}

int sm_frame_decode(const uint8_t *buf, size_t len, sm_frame *frame)
{
    int size, k, n;
    if (buf == NULL || frame == NULL)
        return SM_ERR_NULL;
    if (len < 1)
        return SM_ERR_FRAME_SHORT;
    if (buf[0] != SM_FRAME_SYNC0)
        return SM_ERR_FRAME_SYNC;
    if (len < 2)
        return SM_ERR_FRAME_SHORT;
    if (buf[1] != SM_FRAME_SYNC1)
        return SM_ERR_FRAME_SYNC;
    if (len <= OFF_COUNT)
        return SM_ERR_FRAME_SHORT;
    if (buf[OFF_VERSION] != SM_FRAME_VERSION)
        return SM_ERR_FRAME_VERSION;
    n = buf[OFF_COUNT];
    size = sm_frame_size(n);
    if (size < 0 || buf[OFF_LENGTH] != size)
        return SM_ERR_FRAME_LENGTH;
    if (len < (size_t)size)
        return SM_ERR_FRAME_SHORT;
    if (get_u16(buf + size - 2) != sm_crc16(buf + OFF_VERSION, (size_t)size - 4))
        return SM_ERR_FRAME_CRC;
    frame->n_sensors = (uint8_t)n;
    frame->flags = buf[OFF_FLAGS];
    frame->seq = get_u32(buf + OFF_SEQ);
    frame->timestamp_us = (uint64_t)get_u32(buf + OFF_TIME) |
                          ((uint64_t)get_u32(buf + OFF_TIME + 4) << 32);
    frame->x_mm = to_i32(get_u32(buf + OFF_X));
    frame->y_mm = to_i32(get_u32(buf + OFF_Y));
    frame->theta_urad = to_i32(get_u32(buf + OFF_THETA));
    for (k = 0; k < SM_FRAME_MAX_SENSORS; k++)
        frame->range_mm[k] = k < n ? get_u16(buf + OFF_RANGES + 2 * k)
                                   : (uint16_t)SM_FRAME_NO_ECHO_MM;
    return size;
}

int sm_frame_unpack(const sm_frame *frame, sm_pose *pose,
                    float *ranges_m, size_t cap)
{
    int32_t k, n;
    if (frame == NULL || pose == NULL || ranges_m == NULL)
        return SM_ERR_NULL;
    n = frame->n_sensors;
    if (n < 1 || n > SM_FRAME_MAX_SENSORS)
        return SM_ERR_SENSOR_COUNT;
    if (cap < (size_t)n)
        return SM_ERR_BUFFER;
    pose->x_m = (float)frame->x_mm * 1.0e-3f;
    pose->y_m = (float)frame->y_mm * 1.0e-3f;
    pose->theta_rad = (float)frame->theta_urad * 1.0e-6f;
    for (k = 0; k < n; k++)
        ranges_m[k] = frame->range_mm[k] == SM_FRAME_NO_ECHO_MM
                          ? INFINITY : (float)frame->range_mm[k] * 1.0e-3f;
    return n;
}

/* Rounds v * scale to int32; 0 if it is not finite or does not fit. */
static int to_fixed(float v, float scale, int32_t *out)
{
    float f = v * scale;
    if (!sm_finite(f) || f >= 2147483520.0f || f <= -2147483520.0f)
        return 0;
    *out = (int32_t)(f >= 0.0f ? f + 0.5f : f - 0.5f);
    return 1;
}

int sm_frame_pack(sm_frame *frame, const sm_pose *pose,
                  const float *ranges_m, int32_t n_sensors)
{
    int32_t k, x, y, th;
    uint16_t mm[SM_FRAME_MAX_SENSORS];
    if (frame == NULL || pose == NULL || ranges_m == NULL)
        return SM_ERR_NULL;
    if (n_sensors < 1 || n_sensors > SM_FRAME_MAX_SENSORS)
        return SM_ERR_SENSOR_COUNT;
    if (!to_fixed(pose->x_m, 1.0e3f, &x) || !to_fixed(pose->y_m, 1.0e3f, &y) ||
        !to_fixed(pose->theta_rad, 1.0e6f, &th))
        return SM_ERR_POSE;
    for (k = 0; k < n_sensors; k++) {
        float r = ranges_m[k] * 1.0e3f;
        if (isnan(r) || r < 0.0f)
            return SM_ERR_READING;
        mm[k] = r >= 65534.5f ? (uint16_t)SM_FRAME_NO_ECHO_MM : (uint16_t)(r + 0.5f);
    }
    frame->x_mm = x;
    frame->y_mm = y;
    frame->theta_urad = th;
    frame->n_sensors = (uint8_t)n_sensors;
    for (k = 0; k < SM_FRAME_MAX_SENSORS; k++)
        frame->range_mm[k] = k < n_sensors ? mm[k] : (uint16_t)SM_FRAME_NO_ECHO_MM;
    return SM_OK;
}

int sm_decoder_init(sm_decoder *dec)
{
    if (dec == NULL)
        return SM_ERR_NULL;
    memset(dec, 0, sizeof *dec);
    return SM_OK;
}

/* Drops the first `n` buffered bytes as garbage. */
static void discard(sm_decoder *dec, size_t n)
{
    memmove(dec->buf, dec->buf + n, dec->len - n);
    dec->len -= n;
    dec->bytes_discarded += n;
}

int sm_decoder_feed(sm_decoder *dec, const uint8_t *in, size_t n,
                    size_t *consumed, sm_frame *frame)
{
    size_t used = 0;
    if (dec == NULL || consumed == NULL || frame == NULL || (n > 0 && in == NULL))
        return SM_ERR_NULL;
    /* A decoder that skipped sm_decoder_init (or was overwritten): with
     * len past buf the copies below would run off it. */
    if (dec->len > sizeof dec->buf) {
        *consumed = 0;
        return SM_ERR_NOT_INIT;
    }
    for (;;) {
        int rc = sm_frame_decode(dec->buf, dec->len, frame);
        if (rc > 0) {
            if (dec->have_seq && frame->seq != dec->last_seq + 1u) {
                uint32_t jump = frame->seq - dec->last_seq - 1u;
                dec->seq_gaps++;
                if (jump < 0x80000000u)
                    dec->seq_lost += jump;
            }
            dec->last_seq = frame->seq;
            dec->have_seq = 1;
            dec->frames_ok++;
            memmove(dec->buf, dec->buf + rc, dec->len - (size_t)rc);
            dec->len -= (size_t)rc;
            *consumed = used;
            return 1;
        }
        if (rc == SM_ERR_FRAME_SHORT) {
            /* Need more bytes; take as many as the frame can still need. */
            size_t room = sizeof dec->buf - dec->len, take = n - used;
            if (take == 0) {
                *consumed = used;
                return 0;
            }
            if (take > room)
                take = room;
            memcpy(dec->buf + dec->len, in + used, take);
            dec->len += take;
            used += take;
            continue;
        }
        /* A false start: rescan from the byte after it. */
        if (rc == SM_ERR_FRAME_CRC)
            dec->crc_errors++;
        else if (rc != SM_ERR_FRAME_SYNC)
            dec->bad_headers++;
        if (rc == SM_ERR_FRAME_SYNC) {
            /* Skip straight to the next possible sync byte. */
            size_t i = 1;
            while (i < dec->len && dec->buf[i] != SM_FRAME_SYNC0)
                i++;
            discard(dec, i);
        } else {
            discard(dec, 1);
        }
    }
}
