/* The cone rasteriser: the grid cells one sonar reading speaks about, in
 * beam order (nearest first). */
#include "sm_internal.h"

#if SM_MAX_CONE_CELLS > 65535
#error "SM_MAX_CONE_CELLS must fit the uint16_t bin counters"
#endif
#if SM_MAX_DIST_BINS < 1 || SM_MAX_DIST_BINS > 1073741824
#error "SM_MAX_DIST_BINS must be in 1 .. 2^30"
#endif

/* Strict beam order: distance, then |bearing|, then cell index. */
static int before(float d_a, float b_a, int32_t c_a, float d_b, float b_b, int32_t c_b)
{
    if (d_a != d_b)
        return d_a < d_b;
    if (b_a != b_b)
        return b_a < b_b;
    return c_a < c_b;
}

/* Bin of a cell at distance d for the counting sort: by d^2, as a
 * sector holds the same number of cells per unit of d^2 at every range,
 * so the bins fill evenly (by d, the far ones would hold twice the
 * average and the near ones none). Monotone in d, as the sort needs.
 * The rasteriser keeps only 0 <= d <= z, and inv_bin = nbins / z^2, so
 * the product is in [0, nbins] (plus rounding): the cast is safe. */
static int32_t dist_bin(float d, float inv_bin, int32_t nbins)
{
    int32_t b = (int32_t)(d * d * inv_bin);
    return b < nbins ? b : nbins - 1;
}

/* Counting sort by distance bin from the staging arrays into the output
 * arrays, then an insertion pass that only moves cells within a bin.
 * About one bin per cell keeps that pass short and the sort O(n). The
 * scan has counted the cells of each bin b into bin_count[b + 1]. */
SM_NOINLINE static void sort_cone(sm_ws *ws, int32_t n, float inv_bin, int32_t nbins)
{
    int32_t i, b, total;
    for (b = 0, total = 0; b < nbins; b++) {
        total += ws->bin_count[b + 1];
        ws->bin_count[b + 1] = (uint16_t)total;
    }
    for (i = 0; i < n; i++) {
        int32_t at = ws->bin_count[dist_bin(ws->u.sort.dist_m[i], inv_bin, nbins)]++;
        ws->cell[at] = ws->u.sort.cell[i];
        ws->dist_m[at] = ws->u.sort.dist_m[i];
        ws->bearing_rad[at] = ws->u.sort.bearing_rad[i];
    }
    for (i = 1; i < n; i++) {
        int32_t c = ws->cell[i], j = i;
        float d = ws->dist_m[i], br = ws->bearing_rad[i];
        if (!(d <= ws->dist_m[i - 1]))
            continue;   /* already in place: the usual case */
        while (j > 0 && before(d, br, c, ws->dist_m[j - 1], ws->bearing_rad[j - 1],
                               ws->cell[j - 1])) {
            ws->cell[j] = ws->cell[j - 1];
            ws->dist_m[j] = ws->dist_m[j - 1];
            ws->bearing_rad[j] = ws->bearing_rad[j - 1];
            j--;
        }
        ws->cell[j] = c;
        ws->dist_m[j] = d;
        ws->bearing_rad[j] = br;
    }
}

/* The bearings of m staged cells, in place: br[] holds |cross| on entry
 * (along[] the other side), the |angle| off the axis on return. */
static inline void bearings(float *restrict br, const float *restrict along, int32_t m)
{
    int32_t j;
    for (j = 0; j < m; j++)
        br[j] = sm_atan2_pos(br[j], along[j]);
}

/* p_hit = p_max * sm_lobe of m cells' bearings. */
static inline void lobe_p_hit(float *restrict ph, const float *restrict br, float p_max,
                              float k_phi, int32_t m)
{
    int32_t j;
    for (j = 0; j < m; j++)
        ph[j] = p_max * sm_lobe(br[j], k_phi);
}

/* ph[] *= exp(-falloff d): p_hit's range falloff (sm_sensor). */
static inline void falloff(float *restrict ph, const float *restrict d, float falloff_per_m,
                           int32_t m)
{
    int32_t j;
    for (j = 0; j < m; j++)
        ph[j] *= sm_exp_neg(-falloff_per_m * d[j]);
}

/* Narrows the offsets [*lo, *hi] along x (metres from the sensor) of one
 * row, vy from the sensor, to n . v >= -margin: the half-plane inside one
 * cone edge, n its inward normal. */
static void cut_half_plane(float nx, float ny, float vy, float margin,
                           float *lo, float *hi)
{
    float rhs = -margin - ny * vy;   /* need nx * vx >= rhs */
    if (nx > 0.0f)
        *lo = fmaxf(*lo, rhs / nx);
    else if (nx < 0.0f)
        *hi = fminf(*hi, rhs / nx);
    else if (rhs > 0.0f)
        *hi = *lo - 1.0f;            /* the edge runs along the row, outside it */
}

int sm_cone_rasterize(const sm_grid *grid, const sm_sensor *sensor,
                      const sm_pose *sensor_pose, sm_workspace *ws)
{
    if (grid == NULL || sensor == NULL || sensor_pose == NULL || ws == NULL)
        return SM_ERR_NULL;
    /* The mapper's sensors passed sm_rig_check at init; a caller's here may
     * not have, and its lobe fills p_hit. */
    if (!sm_lobe_ok(sensor)) {
        sm_ws_of(ws)->n_cells = 0;
        return SM_ERR_P_HIT;   /* as sm_rig_check says it */
    }
    /* No cut: the reach is capped at z_max. */
    return sm_cone_within(grid, sensor, sensor_pose, INFINITY, sm_ws_of(ws));
}

int sm_workspace_cone(const sm_workspace *ws, sm_cone *cone)
{
    const sm_ws *w = (const sm_ws *)(const void *)ws;
    if (ws == NULL || cone == NULL)
        return SM_ERR_NULL;
    if (w->n_cells < 0 || w->n_cells > SM_MAX_CONE_CELLS)
        return SM_ERR_NOT_INIT;   /* neither zeroed nor used: garbage */
    cone->cell = w->cell;
    cone->dist_m = w->dist_m;
    cone->bearing_rad = w->bearing_rad;
    cone->p_hit = w->p_hit;
    cone->n_cells = w->n_cells;
    return w->n_cells;
}

int sm_cone_within(const sm_grid *grid, const sm_sensor *sensor,
                   const sm_pose *sensor_pose, float reach_m, sm_ws *ws)
{
    float sx, sy, ax, ay, z, cos_half, sin_half, tan_half, half, res;
    float margin, n1x, n1y, n2x, n2y, k_phi, bins_f, inv_bin;
    int32_t r0, r1, r, c, n = 0, e, nbins;
    if (grid == NULL || sensor == NULL || sensor_pose == NULL || ws == NULL)
        return SM_ERR_NULL;
    ws->n_cells = 0;
    if (!sm_grid_ready(grid))
        return SM_ERR_NOT_INIT;
    if (!sm_pose_in_world(sensor_pose, grid->resolution_m))
        return SM_ERR_POSE;
    sx = sensor_pose->x_m;
    sy = sensor_pose->y_m;
    /* The rest of the sensor is the caller's to validate (sm_rig_check);
     * these ranges keep every quantity below finite, and sm_floor_cell would
     * refuse a NaN all the same. */
    if (!(sensor->z_max_m >= 0.0f && sensor->z_max_m <= SM_RANGE_MAX_M) ||
        !(sensor->cone_rad > 0.0f && sensor->cone_rad <= SM_PI_F))
        return SM_ERR_ARG;
    /* Cells are kept by distance alone, so a shorter reach is a prefix of
     * the full cone in beam order. The reach is internal (>= 0); a NaN one
     * would fall to z_max (a negative one would act as its magnitude). */
    z = reach_m < sensor->z_max_m ? reach_m : sensor->z_max_m;
    half = 0.5f * sensor->cone_rad;
    ax = cosf(sensor_pose->theta_rad);
    ay = sinf(sensor_pose->theta_rad);
    cos_half = cosf(half);
    /* Below 0.05 rad cosf(half) is within a few ulp of 1, and the test
     * along >= d cos(half) then passes cells up to sqrt(2 ulp) = 3.5e-4 rad
     * off the axis (a 1e-6 rad cone became 700 times wider); there the
     * sine side decides: |cross| <= along tan(half). */
    tan_half = half < 0.05f ? tanf(half) : -1.0f;
    res = grid->resolution_m;

    /* Rows span the disc of radius z, one row of slack each way; within a
     * row the arc and the edges' half-planes bound the columns (the exact
     * test below decides). */
    sin_half = sinf(half);
    if (!sm_floor_cell(sy - z, grid->origin_y_m, res, 0.5f, &r0) ||
        !sm_floor_cell(sy + z, grid->origin_y_m, res, 0.5f, &r1))
        return SM_ERR_ARG;
    r1++;
    if (r0 < 0) r0 = 0;
    if (r1 > grid->height - 1) r1 = grid->height - 1;

    /* Row by row, only the columns between the arc and the two edges
     * (grown by a millimetre-scale margin and a column each way, so
     * rounding never loses a cell); the exact test below decides. */
    /* Bins for the sort, counted during the scan: about one per cell of
     * the whole sector (half z^2 / res^2 cells; fewer if it is clipped).
     * 1.5 per cell moved fewer cells but cost as much in the prefix sum. */
    bins_f = half * z * z / (res * res);   /* finite, >= 0: all three checked */
    if (!sm_to_i32(bins_f, 0, SM_MAX_DIST_BINS, &nbins))
        nbins = SM_MAX_DIST_BINS;
    if (nbins < 16)
        nbins = SM_MAX_DIST_BINS < 16 ? SM_MAX_DIST_BINS : 16;
    /* z^2 floored so that a (degenerate) z of 0 cannot make 0 * inf. */
    inv_bin = (float)nbins / (z * z > 1.0e-30f ? z * z : 1.0e-30f);
    memset(ws->bin_count, 0, (size_t)(nbins + 1) * sizeof ws->bin_count[0]);

    /* Inward normals of the two edges, the axis turned by -half and +half
     * and then by a right angle inwards: only bounds, so their rounding
     * (an ulp) is far inside the margin. */
    margin = 0.01f * res;
    n1x = ax * sin_half - ay * cos_half;
    n1y = ax * cos_half + ay * sin_half;
    n2x = ay * cos_half + ax * sin_half;
    n2y = ay * sin_half - ax * cos_half;
    for (r = r0; r <= r1; r++) {
        float vy = grid->origin_y_m + ((float)r + 0.5f) * res - sy;
        float w2 = (z + margin) * (z + margin) - vy * vy, lo, hi;
        int32_t ca, cb;
        if (w2 < 0.0f)
            continue;
        hi = sqrtf(w2);
        lo = -hi;
        /* A wedge of at most pi (cone_rad <= pi) is the meet of its edges'
         * half-planes. */
        cut_half_plane(n1x, n1y, vy, margin, &lo, &hi);
        cut_half_plane(n2x, n2y, vy, margin, &lo, &hi);
        if (lo > hi)
            continue;
        if (!sm_floor_cell(sx + lo, grid->origin_x_m, res, 0.5f, &ca) ||
            !sm_floor_cell(sx + hi, grid->origin_x_m, res, 0.5f, &cb))
            return SM_ERR_ARG;
        cb++;
        if (ca < 0) ca = 0;
        if (cb > grid->width - 1) cb = grid->width - 1;
        for (c = ca; c <= cb; c++) {
            float vx = grid->origin_x_m + ((float)c + 0.5f) * res - sx;
            float d2 = vx * vx + vy * vy, d, along;
            if (d2 > z * z)
                continue;
            d = sqrtf(d2);
            along = vx * ax + vy * ay;
            /* along >= 0 first: a denormal tan(half) makes along tan(half)
             * -0 behind the apex, which |cross| = 0 would pass. */
            if (tan_half < 0.0f ? along < d * cos_half
                                : !(along >= 0.0f && fabsf(vy * ax - vx * ay) <= along * tan_half))
                continue;
            if (n >= SM_MAX_CONE_CELLS)
                return SM_ERR_CONE_TOO_BIG;
            ws->u.sort.cell[n] = r * grid->width + c;
            ws->u.sort.dist_m[n] = d;
            ws->u.sort.bearing_rad[n] = fabsf(vy * ax - vx * ay);
            ws->u.sort.along_m[n] = along;
            ws->bin_count[dist_bin(d, inv_bin, nbins) + 1]++;
            n++;
        }
    }
    /* Bearings before the sort (its tie-break), p_hit after it, both in
     * blocks (vectorised). */
    for (c = 0; c < n; c += SM_BLOCK)
        cells(bearings, sm_block_len(n - c), &ws->u.sort.bearing_rad[c], &ws->u.sort.along_m[c]);
    sort_cone(ws, n, inv_bin, nbins);
    k_phi = sm_k_phi(sensor);
    for (c = 0; c < n; c += SM_BLOCK) {
        e = sm_block_len(n - c);
        cells(lobe_p_hit, e, &ws->p_hit[c], &ws->bearing_rad[c], sensor->p_max, k_phi);
        if (sensor->falloff_per_m > 0.0f)
            cells(falloff, e, &ws->p_hit[c], &ws->dist_m[c], sensor->falloff_per_m);
    }
    ws->n_cells = n;
    return n;
}
