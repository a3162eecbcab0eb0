/* sm_frame_decode at position 0 of arbitrary bytes against the
 * independent model (ref_frame.h); a decoded frame re-encodes to its
 * bytes and survives the reading conversions; sm_crc16 equals the model's
 * CRC on every input. */
#include "fuzz.h"
#include "ref_frame.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    sm_frame frame, want, back;
    sm_pose pose;
    float ranges[SM_FRAME_MAX_SENSORS];
    uint8_t enc[SM_FRAME_MAX_BYTES];
    int rc, ref, sz = 0, k;

    FUZZ_CHECK(sm_crc16(data, size) == ref_crc(data, size), "crc of %zu bytes", size);
    memset(&frame, 0x5a, sizeof frame);
    back = frame;
    rc = sm_frame_decode(data, size, &frame);
    ref = ref_decode(data, size, &want, &sz);
    switch (ref) {
    case REF_SHORT: FUZZ_CHECK(rc == SM_ERR_FRAME_SHORT, "rc %d, model short", rc); break;
    case REF_NOSYNC: FUZZ_CHECK(rc == SM_ERR_FRAME_SYNC, "rc %d, model sync", rc); break;
    case REF_BADHDR:
        FUZZ_CHECK(rc == SM_ERR_FRAME_VERSION || rc == SM_ERR_FRAME_LENGTH,
                   "rc %d, model bad header", rc);
        break;
    case REF_BADCRC: FUZZ_CHECK(rc == SM_ERR_FRAME_CRC, "rc %d, model crc", rc); break;
    default: FUZZ_CHECK(rc == sz, "rc %d, model frame of %d", rc, sz); break;
    }
    if (rc < 0) {
        FUZZ_CHECK(memcmp(&frame, &back, sizeof frame) == 0, "frame written on failure");
        return 0;
    }
    FUZZ_CHECK(ref_frame_equal(&frame, &want), "fields differ from the model");
    FUZZ_CHECK(sm_frame_encode(&frame, enc, sizeof enc) == sz &&
               memcmp(enc, data, (size_t)sz) == 0, "re-encoding differs");

    /* Frame -> reading -> frame: ranges exact, pose to float32 precision. */
    FUZZ_CHECK(sm_frame_unpack(&frame, &pose, ranges, SM_FRAME_MAX_SENSORS) ==
               frame.n_sensors, "unpack");
    FUZZ_CHECK(isfinite(pose.x_m) && isfinite(pose.y_m) && isfinite(pose.theta_rad),
               "pose not finite");
    for (k = 0; k < frame.n_sensors; k++)
        FUZZ_CHECK(frame.range_mm[k] == SM_FRAME_NO_ECHO_MM ? isinf(ranges[k])
                                                            : isfinite(ranges[k]),
                   "range %d", k);
    rc = sm_frame_pack(&back, &pose, ranges, frame.n_sensors);
    FUZZ_CHECK(rc == SM_OK || rc == SM_ERR_POSE, "pack %d", rc);
    if (rc == SM_OK) {
        for (k = 0; k < frame.n_sensors; k++)
            FUZZ_CHECK(back.range_mm[k] == frame.range_mm[k], "range %d: %u -> %u", k,
                       frame.range_mm[k], back.range_mm[k]);
        /* float32 keeps 24 bits: the round trip is within 2^-23 relative. */
        FUZZ_CHECK(fabs((double)back.x_mm - frame.x_mm) <= 1.0 + fabs((double)frame.x_mm) * 0x1p-22 &&
                   fabs((double)back.y_mm - frame.y_mm) <= 1.0 + fabs((double)frame.y_mm) * 0x1p-22 &&
                   fabs((double)back.theta_urad - frame.theta_urad) <=
                       1.0 + fabs((double)frame.theta_urad) * 0x1p-22,
                   "pose round trip (%d %d %d) -> (%d %d %d)", frame.x_mm, frame.y_mm,
                   frame.theta_urad, back.x_mm, back.y_mm, back.theta_urad);
    } else {
        /* Only an int32 at the edge may fail to come back. */
        FUZZ_CHECK(fabs((double)frame.x_mm) > 2.1e9 || fabs((double)frame.y_mm) > 2.1e9 ||
                   fabs((double)frame.theta_urad) > 2.1e9, "pose refused");
    }
    return 0;
}
