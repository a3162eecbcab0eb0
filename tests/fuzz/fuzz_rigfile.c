/* firmware_sim's rig TOML reader (fw_rig_read, firmware_sim/rigfile.c) on
 * any bytes as a file. It refuses with -1 and one line naming the file,
 * leaving the rig untouched, or returns 1..SM_MAX_SENSORS sensors, the
 * rest zeroed. sm_rig_check (what firmware_sim runs next) accepts such a
 * rig exactly when every sensor is in the header's ranges (fuzz.h), and
 * what --print-rig writes (fw_rig_print) reads back to the same bits. The
 * input is the file's text as it is (seeds: tests/fuzz/seeds.py). */
#include "fuzz.h"
#include "fwsim.h"

#define NAME "f.toml"

/* fw_rig_read on n bytes; errors as fw_rig_read's, the stream closed. */
static int read_rig(sm_rig *rig, const void *bytes, size_t n, char *err, size_t err_len)
{
    static char buf[1 << 20];
    FILE *fp;
    int rc;
    if (n > sizeof buf)
        n = sizeof buf;
    memcpy(buf, bytes, n);
    /* fmemopen refuses a 0-byte buffer on older C libraries: an empty
     * file is a buffer whose first byte ends the stream at once. */
    if ((fp = fmemopen(buf, n > 0 ? n : 1, "r")) == NULL)
        abort();
    if (n == 0)
        (void)fgetc(fp);
    rc = fw_rig_read(rig, fp, NAME, err, err_len);
    fclose(fp);
    return rc;
}

static void check_message(const char *err, size_t err_len)
{
    size_t len = strnlen(err, err_len);
    FUZZ_CHECK(len < err_len, "message not terminated");
    FUZZ_CHECK(len > 0 && strncmp(err, "rig " NAME, strlen("rig " NAME)) == 0,
               "message does not name the file: '%s'", err);
    for (; *err; err++)     /* one line, no terminal escapes from the file */
        FUZZ_CHECK((unsigned char)*err >= 0x20 && *err != 0x7f, "control character 0x%02x",
                   (unsigned char)*err);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    sm_rig rig, untouched, again;
    char err[256], err2[256];
    char *printed = NULL;
    size_t printed_len = 0;
    FILE *out;
    int32_t k, bad = -7;
    int rc, all_in = 1;

    memset(&rig, 0xA5, sizeof rig);
    untouched = rig;
    memset(err, 0, sizeof err);
    rc = read_rig(&rig, data, size, err, sizeof err);
    FUZZ_CHECK(rc == 0 || rc == -1, "rc %d", rc);
    if (rc != 0) {
        check_message(err, sizeof err);
        FUZZ_CHECK(memcmp(&rig, &untouched, sizeof rig) == 0, "a refused file changed the rig");
        return 0;
    }
    FUZZ_CHECK(rig.n_sensors >= 1 && rig.n_sensors <= SM_MAX_SENSORS, "%d sensors",
               (int)rig.n_sensors);
    for (k = rig.n_sensors; k < SM_MAX_SENSORS; k++) {
        static const sm_sensor zero;
        FUZZ_CHECK(memcmp(&rig.sensor[k], &zero, sizeof zero) == 0, "sensor %d past the rig set",
                   (int)k);
    }
    for (k = 0; k < rig.n_sensors; k++)
        if (!fz_sensor_in_ranges(&rig.sensor[k]))
            all_in = 0;
    /* The reader takes only finite numbers; beyond float32's range they
     * round to infinity, which sm_rig_check then refuses. */
    rc = sm_rig_check(&rig, SM_RESOLUTION_MAX_M, &bad);
    FUZZ_CHECK((rc == SM_OK) == all_in, "sm_rig_check %d, the ranges say %d", rc, all_in);
    FUZZ_CHECK(rc == SM_OK ? bad == -1 : bad >= 0 && bad < rig.n_sensors, "bad_sensor %d",
               (int)bad);

    /* --print-rig's text reads back to the same rig, bit for bit (%.9g
     * holds a float32 exactly). Infinities print as "inf", which the
     * reader refuses: only rigs of finite fields go round. */
    for (k = 0; k < rig.n_sensors * (int32_t)(sizeof(sm_sensor) / sizeof(float)); k++) {
        float v;
        memcpy(&v, (const char *)rig.sensor + k * sizeof(float), sizeof v);
        if (!isfinite(v))
            return 0;
    }
    if ((out = open_memstream(&printed, &printed_len)) == NULL)
        abort();
    fw_rig_print(&rig, NAME, out);
    fclose(out);
    memset(&again, 0, sizeof again);
    rc = read_rig(&again, printed, printed_len, err2, sizeof err2);
    FUZZ_CHECK(rc == 0, "--print-rig's text refused: %s\n%s", err2, printed);
    FUZZ_CHECK(again.n_sensors == rig.n_sensors, "%d sensors read back, %d printed",
               (int)again.n_sensors, (int)rig.n_sensors);
    for (k = 0; k < rig.n_sensors; k++)
        FUZZ_CHECK(memcmp(&again.sensor[k], &rig.sensor[k], sizeof rig.sensor[k]) == 0,
                   "sensor %d differs after --print-rig", (int)k);
    free(printed);
    return 0;
}
