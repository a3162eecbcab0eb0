/* Rigs: "paper12", or a rig TOML in the subset sonarbridge reads
 * (Rig.from_toml, Python's one reader; tests/python/test_rig_readers.py holds the
 * two to the same rigs through --print-rig): [defaults], [[sensor]]
 * tables, or a [ring]; numbers only; angles as *_deg or *_rad. Tables for
 * the bridge alone are skipped: its protocols' ([arcos], [mavlink]) and
 * the mapper's [model] (written by `sonarbridge calibrate`; the simulator
 * has its own). */
#include <ctype.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fwsim.h"

enum { SEC_TOP, SEC_DEFAULTS, SEC_SENSOR, SEC_RING, SEC_SKIPPED };

/* Sets one field of a sensor from key = value; 0 if the key is unknown. */
static int set_field(sm_sensor *s, const char *key, double v)
{
    const double deg = 3.14159265358979323846 / 180.0;
    if (!strcmp(key, "x_m")) s->x_m = (float)v;
    else if (!strcmp(key, "y_m")) s->y_m = (float)v;
    else if (!strcmp(key, "yaw_rad")) s->yaw_rad = (float)v;
    else if (!strcmp(key, "yaw_deg")) s->yaw_rad = (float)(v * deg);
    else if (!strcmp(key, "cone_rad")) s->cone_rad = (float)v;
    else if (!strcmp(key, "cone_deg")) s->cone_rad = (float)(v * deg);
    else if (!strcmp(key, "z_min_m")) s->z_min_m = (float)v;
    else if (!strcmp(key, "z_max_m")) s->z_max_m = (float)v;
    else if (!strcmp(key, "p_max")) s->p_max = (float)v;
    else if (!strcmp(key, "sigma_phi_rad")) s->sigma_phi_rad = (float)v;
    else if (!strcmp(key, "sigma_phi_deg")) s->sigma_phi_rad = (float)(v * deg);
    else if (!strcmp(key, "falloff_per_m")) s->falloff_per_m = (float)v;
    else if (!strcmp(key, "p_miss")) s->p_miss = (float)v;
    else if (!strcmp(key, "p_random")) s->p_random = (float)v;
    else return 0;
    return 1;
}

int fw_rig_load(sm_rig *rig, const char *name, char *err, size_t err_len)
{
    FILE *fp;
    char line[512];
    int section = SEC_TOP, lineno = 0, n = 0, ring_count = 0, k, have_ring = 0;
    int ring_has_count = 0, ring_has_radius = 0;
    double ring_radius = 0.0, ring_first_deg = 0.0;
    sm_sensor defaults, default_mask, *cur = NULL;
    sm_sensor tables[SM_MAX_SENSORS], masks[SM_MAX_SENSORS];
    sm_rig p12;
    sm_rig_paper12(&p12);
    if (!strcmp(name, "paper12")) {
        *rig = p12;
        return 0;
    }
    if ((fp = fopen(name, "r")) == NULL) {
        snprintf(err, err_len, "rig %s: not paper12 and not a readable file", name);
        return -1;
    }
    defaults = p12.sensor[0]; /* paper12's cone, range and p_hit */
    defaults.x_m = defaults.y_m = defaults.yaw_rad = 0.0f;
    memset(&default_mask, 0, sizeof default_mask);
    while (fgets(line, sizeof line, fp)) {
        char *s = line, *eq, *key, *end, *hash;
        double v;
        lineno++;
        if ((hash = strchr(s, '#')) != NULL)
            *hash = 0;
        while (isspace((unsigned char)*s))
            s++;
        if (*s == 0 || (section == SEC_SKIPPED && *s != '['))
            continue;
        if (!strncmp(s, "[[sensor]]", 10)) {
            if (n == SM_MAX_SENSORS) {
                snprintf(err, err_len, "rig %s:%d: more than %d sensors", name, lineno, SM_MAX_SENSORS);
                goto fail;
            }
            section = SEC_SENSOR;
            cur = &tables[n];
            memset(cur, 0, sizeof *cur);
            memset(&masks[n], 0, sizeof masks[n]);
            n++;
            continue;
        }
        if (!strncmp(s, "[defaults]", 10)) { section = SEC_DEFAULTS; continue; }
        if (!strncmp(s, "[ring]", 6)) { section = SEC_RING; have_ring = 1; continue; }
        if (!strncmp(s, "[arcos]", 7) || !strncmp(s, "[mavlink]", 9) || !strncmp(s, "[model]", 7)) {
            section = SEC_SKIPPED;
            continue;
        }
        if (*s == '[') {
            s[strcspn(s, "\r\n")] = 0;
            snprintf(err, err_len, "rig %s:%d: unknown table %s", name, lineno, s);
            goto fail;
        }
        if ((eq = strchr(s, '=')) == NULL) {
            snprintf(err, err_len, "rig %s:%d: expected key = value", name, lineno);
            goto fail;
        }
        *eq = 0;
        key = s;
        for (end = eq; end > key && isspace((unsigned char)end[-1]); end--)
            *--end = 0;
        s = eq + 1;
        while (isspace((unsigned char)*s))
            s++;
        if (section == SEC_TOP && !strcmp(key, "name"))
            continue;
        v = strtod(s, &end);
        if (end == s || !isfinite(v)) {
            snprintf(err, err_len, "rig %s:%d: %s must be a number", name, lineno, key);
            goto fail;
        }
        if (section == SEC_RING) {
            if (!strcmp(key, "count")) { ring_count = (int)v; ring_has_count = 1; }
            else if (!strcmp(key, "radius_m")) { ring_radius = v; ring_has_radius = 1; }
            else if (!strcmp(key, "first_yaw_deg")) ring_first_deg = v;
            else goto unknown;
        } else if (section == SEC_DEFAULTS) {
            if (!set_field(&defaults, key, v)) goto unknown;
            set_field(&default_mask, key, 1.0);
        } else if (section == SEC_SENSOR) {
            if (!set_field(cur, key, v)) goto unknown;
            set_field(&masks[n - 1], key, 1.0);
        } else {
            goto unknown;
        }
        continue;
unknown:
        snprintf(err, err_len, "rig %s:%d: unknown key '%s'", name, lineno, key);
        goto fail;
    }
    fclose(fp);
    if (have_ring && (!ring_has_count || !ring_has_radius)) {
        snprintf(err, err_len, "rig %s: [ring] needs count and radius_m", name);
        return -1;
    }
    /* As Rig.from_dict: each sensor's mount from its table or [defaults]. */
    for (k = 0; k < n; k++) {
        const char *missing = masks[k].x_m == 0.0f && default_mask.x_m == 0.0f ? "x_m"
                            : masks[k].y_m == 0.0f && default_mask.y_m == 0.0f ? "y_m"
                            : masks[k].yaw_rad == 0.0f && default_mask.yaw_rad == 0.0f ? "yaw_deg"
                            : NULL;
        if (missing) {
            snprintf(err, err_len, "rig %s sensor %d: needs %s", name, k, missing);
            return -1;
        }
    }
    if (n + ring_count < 1 || n + ring_count > SM_MAX_SENSORS) {
        snprintf(err, err_len, "rig %s: needs 1..%d sensors", name, SM_MAX_SENSORS);
        return -1;
    }
    rig->n_sensors = n + ring_count;
    /* A sensor table's fields override the defaults; unset ones inherit. */
    for (k = 0; k < n; k++) {
        /* sm_sensor is all floats: copied through arrays, not indexed
         * past its first field. */
        float dst[sizeof(sm_sensor) / sizeof(float)], src[sizeof dst / sizeof dst[0]],
              msk[sizeof dst / sizeof dst[0]];
        size_t f;
        memcpy(dst, &defaults, sizeof dst);
        memcpy(src, &tables[k], sizeof src);
        memcpy(msk, &masks[k], sizeof msk);
        for (f = 0; f < sizeof dst / sizeof dst[0]; f++)
            if (msk[f] != 0.0f)
                dst[f] = src[f];
        memcpy(&rig->sensor[k], dst, sizeof dst);
    }
    for (k = 0; k < ring_count; k++) {
        double yaw = ring_first_deg * 3.14159265358979323846 / 180.0 +
                     2.0 * 3.14159265358979323846 * k / ring_count;
        sm_sensor s = defaults;
        s.x_m = (float)(ring_radius * cos(yaw));
        s.y_m = (float)(ring_radius * sin(yaw));
        s.yaw_rad = (float)yaw;
        rig->sensor[n + k] = s;
    }
    for (k = rig->n_sensors; k < SM_MAX_SENSORS; k++)
        memset(&rig->sensor[k], 0, sizeof rig->sensor[k]);
    return 0;
fail:
    fclose(fp);
    return -1;
}

void fw_rig_print(const sm_rig *rig, const char *name, FILE *out)
{
    int32_t k;
    fprintf(out, "# firmware_sim --rig %s, as it reads it\n", name);
    for (k = 0; k < rig->n_sensors; k++) {
        const sm_sensor *s = &rig->sensor[k];
        fprintf(out, "\n[[sensor]]\nx_m = %.9g\ny_m = %.9g\nyaw_rad = %.9g\ncone_rad = %.9g\n"
                     "z_min_m = %.9g\nz_max_m = %.9g\np_max = %.9g\nsigma_phi_rad = %.9g\n"
                     "falloff_per_m = %.9g\np_miss = %.9g\np_random = %.9g\n",
                (double)s->x_m, (double)s->y_m, (double)s->yaw_rad, (double)s->cone_rad,
                (double)s->z_min_m, (double)s->z_max_m, (double)s->p_max,
                (double)s->sigma_phi_rad, (double)s->falloff_per_m, (double)s->p_miss,
                (double)s->p_random);
    }
}
