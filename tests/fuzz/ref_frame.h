/* An independent model of the native frame format (docs/protocol.md),
 * written from the document and not from src/frame.c: its own CRC, its
 * own field parsing, its own encoder and the resynchronisation rule as a
 * scan over positions of the whole stream. The decoder harnesses hold
 * the library to it. */
#ifndef SM_REF_FRAME_H
#define SM_REF_FRAME_H

#include <stddef.h>
#include <stdint.h>

#include "sonarmap.h"

/* CRC-16/CCITT-FALSE (poly x^16+x^12+x^5+1, init 0xFFFF, MSB first): a
 * byte table built from the bit-serial definition, one message bit at a
 * time, on first use. */
static inline uint16_t ref_crc(const uint8_t *p, size_t n)
{
    static uint16_t table[256];
    static int ready;
    uint32_t reg = 0xFFFF;
    size_t i;
    if (!ready) {
        int byte, bit;
        for (byte = 0; byte < 256; byte++) {
            uint32_t r = 0;
            for (bit = 7; bit >= 0; bit--) {
                uint32_t top = (r >> 15) & 1u, in = (uint32_t)(byte >> bit) & 1u;
                r = (r << 1) & 0xFFFFu;
                if (top ^ in)
                    r ^= 0x1021u;
            }
            /* r is the register after shifting `byte` into zeros; the
             * register's own top byte enters the same way. */
            table[byte] = (uint16_t)r;
        }
        ready = 1;
    }
    for (i = 0; i < n; i++)
        reg = ((reg << 8) & 0xFFFFu) ^ table[((reg >> 8) ^ p[i]) & 0xFFu];
    return (uint16_t)reg;
}

static inline uint32_t ref_le(const uint8_t *p, int n)
{
    uint32_t v = 0;
    while (n-- > 0)
        v = (v << 8) | p[n];
    return v;
}

/* What one position of the stream holds. */
enum { REF_FRAME, REF_SHORT, REF_NOSYNC, REF_BADHDR, REF_BADCRC };

/* Classifies the bytes at p[0 .. n): the checks in the order the protocol
 * gives them (sync, version, count and length, completeness, CRC). On
 * REF_FRAME, *size is the frame's size and *out its fields. */
static inline int ref_decode(const uint8_t *p, size_t n, sm_frame *out, int *size)
{
    int k, cnt, sz;
    if (n < 1)
        return REF_SHORT;
    if (p[0] != 0xAA)
        return REF_NOSYNC;
    if (n < 2)
        return REF_SHORT;
    if (p[1] != 0x55)
        return REF_NOSYNC;
    if (n < 5)
        return REF_SHORT;
    if (p[2] != 1)
        return REF_BADHDR;
    cnt = p[4];
    sz = 32 + 2 * cnt;
    if (cnt < 1 || cnt > 32 || p[3] != sz)
        return REF_BADHDR;
    if (n < (size_t)sz)
        return REF_SHORT;
    if (ref_crc(p + 2, (size_t)sz - 4) != ref_le(p + sz - 2, 2))
        return REF_BADCRC;
    memset(out, 0, sizeof *out);
    out->n_sensors = (uint8_t)cnt;
    out->flags = p[5];
    out->seq = ref_le(p + 6, 4);
    out->timestamp_us = ((uint64_t)ref_le(p + 14, 4) << 32) | ref_le(p + 10, 4);
    out->x_mm = (int32_t)(int64_t)(int32_t)ref_le(p + 18, 4);
    out->y_mm = (int32_t)(int64_t)(int32_t)ref_le(p + 22, 4);
    out->theta_urad = (int32_t)(int64_t)(int32_t)ref_le(p + 26, 4);
    for (k = 0; k < 32; k++)
        out->range_mm[k] = k < cnt ? (uint16_t)ref_le(p + 30 + 2 * k, 2) : 0xFFFF;
    *size = sz;
    return REF_FRAME;
}

/* Writes a valid frame of cnt (1..32) ranges from the given fields; returns
 * its size. */
static inline int ref_encode(uint8_t *p, int cnt, uint8_t flags, uint32_t seq,
                             uint64_t t_us, uint32_t x, uint32_t y, uint32_t th,
                             const uint16_t *range_mm)
{
    int k, sz = 32 + 2 * cnt;
    uint16_t crc;
    p[0] = 0xAA;
    p[1] = 0x55;
    p[2] = 1;
    p[3] = (uint8_t)sz;
    p[4] = (uint8_t)cnt;
    p[5] = flags;
    for (k = 0; k < 4; k++) {
        p[6 + k] = (uint8_t)(seq >> (8 * k));
        p[10 + k] = (uint8_t)(t_us >> (8 * k));
        p[14 + k] = (uint8_t)(t_us >> (32 + 8 * k));
        p[18 + k] = (uint8_t)(x >> (8 * k));
        p[22 + k] = (uint8_t)(y >> (8 * k));
        p[26 + k] = (uint8_t)(th >> (8 * k));
    }
    for (k = 0; k < cnt; k++) {
        p[30 + 2 * k] = (uint8_t)range_mm[k];
        p[31 + 2 * k] = (uint8_t)(range_mm[k] >> 8);
    }
    crc = ref_crc(p + 2, (size_t)sz - 4);
    p[sz - 2] = (uint8_t)crc;
    p[sz - 1] = (uint8_t)(crc >> 8);
    return sz;
}

static inline int ref_frame_equal(const sm_frame *a, const sm_frame *b)
{
    int k;
    if (a->seq != b->seq || a->timestamp_us != b->timestamp_us || a->x_mm != b->x_mm ||
        a->y_mm != b->y_mm || a->theta_urad != b->theta_urad || a->flags != b->flags ||
        a->n_sensors != b->n_sensors)
        return 0;
    for (k = 0; k < SM_FRAME_MAX_SENSORS; k++)
        if (a->range_mm[k] != b->range_mm[k])
            return 0;
    return 1;
}

#endif
