/* sm_decoder_feed on a byte stream in random chunks, against the
 * independent model of ref_frame.h: the frames delivered are exactly the
 * valid frames the rescan rule finds, in order, each re-encoding to the
 * input bytes it came from, and every counter agrees with the model.
 *
 * Input: byte 0 picks the mode (bit 0) and the largest chunk; bytes 1-2
 * seed the chunk sizes. Raw mode: the rest is the stream. Script mode: the
 * rest is a list of operations that build the stream from valid frames
 * (the model's own encoder), garbage, bit flips, truncations and fake sync
 * bytes -- the corruption stream of issue 12. */
#include "fuzz.h"
#include "ref_frame.h"
#include "sim.h"

#define STREAM_MAX 8192
#define FRAMES_MAX (STREAM_MAX / 34 + 1)

static uint8_t stream[STREAM_MAX];
static sm_frame got[FRAMES_MAX];

static size_t build_script(fz *f, uint8_t *out)
{
    size_t len = 0;
    uint32_t seq = fz_u32(f);
    while (f->n > 0 && len + SM_FRAME_MAX_BYTES + 8 <= STREAM_MAX) {
        uint8_t op = fz_u8(f) % 6, k;
        if (op <= 1) {              /* a valid frame, seq +1 or a jump */
            uint16_t mm[32];
            int cnt = 1 + fz_u8(f) % 32, i;
            uint8_t flags = fz_u8(f);
            uint64_t t = fz_u32(f);
            uint32_t x = fz_u32(f), y = fz_u32(f), th = fz_u32(f);
            seq = op == 0 ? seq + 1u : fz_u32(f);
            t |= (uint64_t)fz_u8(f) << 40;
            for (i = 0; i < cnt; i++)
                mm[i] = fz_u16(f);
            len += (size_t)ref_encode(out + len, cnt, flags, seq, t, x, y, th, mm);
        } else if (op == 2) {       /* garbage */
            for (k = fz_u8(f) % 48; k > 0; k--)
                out[len++] = fz_u8(f);
        } else if (op == 3) {       /* a bit flip in the last 96 bytes */
            size_t back = 1 + fz_u8(f) % 96;
            if (back <= len)
                out[len - back] ^= (uint8_t)(1u << (fz_u8(f) % 8));
        } else if (op == 4) {       /* truncation */
            size_t cut = fz_u8(f) % 96;
            len = cut < len ? len - cut : 0;
        } else {                    /* a fake sync and header start */
            out[len++] = 0xAA;
            out[len++] = 0x55;
            for (k = fz_u8(f) % 4; k > 0; k--)
                out[len++] = fz_u8(f);
        }
    }
    return len;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz f = {data, size};
    sm_decoder dec;
    sm_frame frame, want;
    uint8_t mode = fz_u8(&f), enc[SM_FRAME_MAX_BYTES];
    sim_rng rng = SIM_RNG_INIT(fz_u16(&f));    /* the chunking, from the input */
    size_t max_chunk = 1 + (size_t)(mode >> 1) * (mode >> 1) / 16, len, fed = 0;
    size_t n_got = 0, p, kept_bytes = 0;
    uint64_t crc = 0, bad = 0, gaps = 0, lost = 0, seen = 0;
    uint32_t last = 0;
    int rc, sz;

    if (mode & 1) {
        len = build_script(&f, stream);
    } else {
        len = f.n < STREAM_MAX ? f.n : STREAM_MAX;
        memcpy(stream, f.p, len);
    }

    FUZZ_CHECK(sm_decoder_init(&dec) == SM_OK, "init");
    while (fed < len) {
        size_t chunk, used = 0, off = 0;
        chunk = (size_t)(sim_rng_u64(&rng) % (max_chunk + 1));  /* 0 is a valid chunk too */
        if (chunk > len - fed)
            chunk = len - fed;
        for (;;) {
            rc = sm_decoder_feed(&dec, stream + fed + off, chunk - off, &used, &frame);
            FUZZ_CHECK(rc == 0 || rc == 1, "rc %d", rc);
            FUZZ_CHECK(used <= chunk - off, "consumed %zu of %zu", used, chunk - off);
            FUZZ_CHECK(dec.len <= SM_FRAME_MAX_BYTES, "len %u", (unsigned)dec.len);
            off += used;
            if (rc == 0) {
                FUZZ_CHECK(off == chunk, "0 returned with %zu of %zu taken", off, chunk);
                break;
            }
            FUZZ_CHECK(n_got < FRAMES_MAX, "more frames than the stream can hold");
            got[n_got++] = frame;
        }
        fed += chunk;
    }

    /* The model: a scan over positions of the whole stream. */
    p = 0;
    for (;;) {
        rc = ref_decode(stream + p, len - p, &want, &sz);
        if (rc == REF_SHORT)
            break;
        if (rc != REF_FRAME) {
            crc += rc == REF_BADCRC;
            bad += rc == REF_BADHDR;
            p++;
            continue;
        }
        FUZZ_CHECK(seen < n_got, "model frame %llu at byte %zu not delivered",
                   (unsigned long long)seen, p);
        FUZZ_CHECK(ref_frame_equal(&got[seen], &want), "frame %llu differs",
                   (unsigned long long)seen);
        FUZZ_CHECK(sm_frame_encode(&got[seen], enc, sizeof enc) == sz, "re-encode size");
        FUZZ_CHECK(memcmp(enc, stream + p, (size_t)sz) == 0,
                   "frame %llu does not re-encode to its input bytes", (unsigned long long)seen);
        if (seen > 0 && want.seq != last + 1u) {
            gaps++;
            if (want.seq - last - 1u < 0x80000000u)
                lost += want.seq - last - 1u;
        }
        last = want.seq;
        seen++;
        kept_bytes += (size_t)sz;
        p += (size_t)sz;
    }
    FUZZ_CHECK(seen == n_got, "delivered %zu frames, model %llu", n_got,
               (unsigned long long)seen);
    FUZZ_CHECK(dec.frames_ok == seen, "frames_ok");
    FUZZ_CHECK(dec.crc_errors == crc, "crc_errors %llu, model %llu",
               (unsigned long long)dec.crc_errors, (unsigned long long)crc);
    FUZZ_CHECK(dec.bad_headers == bad, "bad_headers %llu, model %llu",
               (unsigned long long)dec.bad_headers, (unsigned long long)bad);
    FUZZ_CHECK(dec.seq_gaps == gaps && dec.seq_lost == lost, "seq counters");
    FUZZ_CHECK(dec.len == len - p && memcmp(dec.buf, stream + p, dec.len) == 0,
               "buffered tail: %u bytes, model %zu", (unsigned)dec.len, len - p);
    FUZZ_CHECK(dec.bytes_discarded + kept_bytes + dec.len == len, "byte accounting");
    /* Nothing more comes out of the tail without new bytes. */
    FUZZ_CHECK(sm_decoder_feed(&dec, NULL, 0, &p, &frame) == 0 && p == 0, "tail");
    return 0;
}
