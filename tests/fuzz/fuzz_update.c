/* Frames -> sm_mapper_update on a small grid: both methods, fuzzed rig
 * and parameter fields, arbitrary poses and ranges, native frames, sensor
 * subsets and window shifts in between. After every call the map holds
 * no NaN or infinity and stays inside the method's logit clamp; a call
 * that fails leaves the map bit for bit as it was and counts one
 * rejection; a mapper_init that fails touches neither mapper nor cells.
 *
 * The rig and parameters start from sm_rig_paper12 and sm_params_default
 * and only the fields named here are overwritten, so fields added to the
 * structs later keep their defaults. */
#include "fuzz.h"

#define SIDE_MAX 32
#define BUF_MAX (SIDE_MAX * SIDE_MAX * 2)

static float buf[BUF_MAX], before[BUF_MAX];
static sm_workspace ws;

static void fuzz_params(fz *f, sm_params *p)
{
    uint16_t which = fz_u16(f);
    if (which & 0x0001) p->prior_logit = fz_float(f, -2.0f, 2.0f);
    if (which & 0x0002) p->fm.sigma_m = fz_float(f, 0.0f, 0.5f);
    if (which & 0x0004) p->fm.learning_rate = fz_float(f, 0.0f, 100.0f);
    if (which & 0x0008) p->fm.grad_max = fz_float(f, 0.0f, 10.0f);
    if (which & 0x0010) p->fm.logit_max = fz_float(f, 0.0f, 90.0f);
    if (which & 0x0020) p->fm.failure_vs_evidence = (int32_t)fz_int(f, 0, 2);
    if (which & 0x0040) p->fm.shadow_logit = fz_float(f, -1.0f, 12.0f);
    if (which & 0x0080) p->fm.shadow_free_logit = fz_float(f, -1.0f, 12.0f);
    if (which & 0x0100) p->ism.l_occ = fz_float(f, 0.0f, 3.0f);
    if (which & 0x0200) p->ism.l_free = fz_float(f, -3.0f, 0.0f);
    if (which & 0x0400) p->ism.hit_width_m = fz_float(f, 0.0f, 0.5f);
    if (which & 0x0800) p->ism.logit_min = fz_float(f, -10.0f, 0.0f);
    if (which & 0x1000) p->ism.logit_max = fz_float(f, 0.0f, 10.0f);
    if (which & 0x2000) p->ism.clear_on_no_echo = (int32_t)fz_int(f, 0, 2);
}

/* The map after a successful update: finite and inside the clamp. */
static void check_map(const sm_mapper *m)
{
    const size_t n = (size_t)m->grid.width * (size_t)m->grid.height;
    float lo, hi;
    size_t i;
    if (m->params.method == SM_METHOD_FM) {
        hi = m->params.fm.logit_max;
        lo = -hi;
    } else {
        lo = m->params.ism.logit_min;
        hi = m->params.ism.logit_max;
    }
    for (i = 0; i < n; i++)
        FUZZ_CHECK(isfinite(m->grid.cells[i]) && m->grid.cells[i] >= lo &&
                   m->grid.cells[i] <= hi, "cell %zu = %g outside [%g, %g]", i,
                   (double)m->grid.cells[i], (double)lo, (double)hi);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    fz f = {data, size};
    sm_mapper m, m_before;
    sm_rig rig;
    sm_params params;
    sm_pose pose;
    float ranges[SM_MAX_SENSORS + 1], res, ox, oy;
    int32_t index[SM_MAX_SENSORS + 1], w, h, spare, k, n;
    size_t n_buf, n_view, i;
    uint32_t which;
    int rc, ops = 0;

    sm_params_default(&params, fz_u8(&f) & 1);
    fuzz_params(&f, &params);
    sm_rig_paper12(&rig);
    if (fz_u8(&f) & 1)
        rig.n_sensors = (int32_t)fz_int(&f, 0, SM_MAX_SENSORS + 1);
    which = fz_u32(&f);
    for (k = 0; k < SM_MAX_SENSORS; k++)
        if (which & (1u << k))
            fz_sensor(&f, &rig.sensor[k]);
    w = 1 + fz_u8(&f) % SIDE_MAX;
    h = 1 + fz_u8(&f) % SIDE_MAX;
    spare = fz_u8(&f) % (h + 1);
    n_buf = (size_t)w * (size_t)(h + spare);
    res = fz_float(&f, 0.02f, 0.5f);
    ox = fz_float(&f, -10.0f, 10.0f);
    oy = fz_float(&f, -10.0f, 10.0f);

    for (i = 0; i < BUF_MAX; i++)
        buf[i] = 1234.5f;
    memset(&m, 0xa5, sizeof m);
    m_before = m;
    rc = sm_mapper_init(&m, &(sm_grid_config){.cells = buf, .n_cells = n_buf, .width = w,
            .height = h, .resolution_m = res, .origin_x_m = ox, .origin_y_m = oy}, &rig,
            &params, &ws);
    if (rc != SM_OK) {
        FUZZ_CHECK(memcmp(&m, &m_before, sizeof m) == 0, "mapper written on error %d", rc);
        for (i = 0; i < BUF_MAX; i++)
            FUZZ_CHECK(buf[i] == 1234.5f, "cells written on error %d", rc);
        return 0;
    }
    n_view = (size_t)w * (size_t)h;
    check_map(&m);

    while (f.n > 0 && ops++ < 8) {
        uint8_t op = fz_u8(&f) % 6;
        sm_stats st = m.stats;
        /* Poses around the grid, so cones hit, clip and miss it. */
        pose.x_m = m.grid.origin_x_m + res * fz_float(&f, -40.0f, 40.0f + w);
        pose.y_m = m.grid.origin_y_m + res * fz_float(&f, -40.0f, 40.0f + h);
        pose.theta_rad = fz_float(&f, -7.0f, 7.0f);
        if (op == 4) {                          /* the window scrolls */
            int32_t dc = fz_shift(&f, w), dr = fz_shift(&f, h);
            rc = fz_u8(&f) & 1
                     ? sm_grid_follow(&m.grid, buf, n_buf, pose.x_m, pose.y_m,
                                      (int32_t)fz_int(&f, 0, 4), params.prior_logit, NULL, NULL)
                     : sm_grid_recenter(&m.grid, buf, n_buf, dc, dr, params.prior_logit,
                                        NULL, NULL);
            FUZZ_CHECK(rc == SM_OK || rc == SM_ERR_ARG, "window: %d", rc);
            FUZZ_CHECK(isfinite(m.grid.origin_x_m) && isfinite(m.grid.origin_y_m), "origin");
            check_map(&m);
            continue;
        }
        n = rig.n_sensors;
        if (op == 3)                            /* a wrong sensor count */
            n = (int32_t)fz_int(&f, -1, SM_MAX_SENSORS + 1);
        if (n < 0 || n > SM_MAX_SENSORS + 1)
            n = 0;
        for (k = 0; k < n; k++)
            ranges[k] = fz_float(&f, 0.0f, 4.0f);
        memcpy(before, m.grid.cells, n_view * sizeof(float));
        if (op == 2) {                          /* a subset, indices fuzzed */
            for (k = 0; k < n; k++)
                index[k] = (int32_t)fz_int(&f, -1, rig.n_sensors);
            rc = sm_mapper_update_subset(&m, &pose, index, ranges, n);
        } else if (op == 1) {                   /* a native frame: mm and microradians */
            sm_frame fr;
            memset(&fr, 0, sizeof fr);
            fr.n_sensors = (uint8_t)fz_int(&f, 1, SM_FRAME_MAX_SENSORS);
            fr.x_mm = (int32_t)fz_u32(&f);
            fr.y_mm = (int32_t)fz_u32(&f);
            fr.theta_urad = (int32_t)fz_u32(&f);
            if ((fz_u8(&f) & 1) && fabsf(pose.x_m) < 2.0e6f && fabsf(pose.y_m) < 2.0e6f) {
                /* near the grid, in mm */
                fr.x_mm = (int32_t)(pose.x_m * 1000.0f);
                fr.y_mm = (int32_t)(pose.y_m * 1000.0f);
            }
            for (k = 0; k < fr.n_sensors; k++)
                fr.range_mm[k] = fz_u16(&f);
            n = sm_frame_unpack(&fr, &pose, ranges, SM_MAX_SENSORS + 1);
            FUZZ_CHECK(n == fr.n_sensors, "unpack %d", n);
            rc = sm_mapper_update(&m, &pose, ranges, n);
        } else {
            rc = sm_mapper_update(&m, &pose, ranges, n);
        }
        if (rc != SM_OK) {
            FUZZ_CHECK(rc == SM_ERR_POSE || rc == SM_ERR_READING || rc == SM_ERR_SENSOR_COUNT,
                       "update: %d", rc);
            FUZZ_CHECK(memcmp(before, m.grid.cells, n_view * sizeof(float)) == 0,
                       "map changed on error %d", rc);
            FUZZ_CHECK(m.stats.rejected == st.rejected + 1, "rejected not counted");
            st.rejected++;
            FUZZ_CHECK(memcmp(&st, &m.stats, sizeof st) == 0, "stats changed on error");
            continue;
        }
        FUZZ_CHECK(m.stats.rejected == st.rejected, "rejected on success");
        check_map(&m);
    }
    return 0;
}
