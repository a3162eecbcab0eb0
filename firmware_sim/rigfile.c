/* Rigs: "paper12", or a rig TOML in the subset sonarbridge reads
 * (Rig.from_toml, Python's one reader; tests/python/test_rig_readers.py holds the
 * two to the same rigs through --print-rig): [defaults], [[sensor]]
 * tables, or a [ring]; numbers only (TOML's forms), each key once; angles
 * as *_deg or *_rad, not both. Keys bare or quoted; a file of dotted keys,
 * inline tables, arrays or multi-line strings is refused by name (the
 * bridge reads those; fuzz_rigagree holds the two readers alike on the
 * rest, control characters and UTF-8 included). Tables for the bridge
 * alone are skipped: its protocols' ([arcos], [mavlink]) and the mapper's
 * [model] (written by `sonarbridge calibrate`; the simulator has its
 * own); a multi-line string there is refused too, as its lines would be
 * read as the rig's. */
#include <ctype.h>
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include "fwsim.h"

#define DEG (3.14159265358979323846 / 180.0)

enum { SEC_TOP, SEC_DEFAULTS, SEC_SENSOR, SEC_RING, SEC_SKIPPED };

/* The tables a file may hold once (TOML refuses a second [ring]). */
static const struct {
    const char *header;
    int section;
} tables_once[] = {
    {"[defaults]", SEC_DEFAULTS}, {"[ring]", SEC_RING},
    {"[arcos]", SEC_SKIPPED}, {"[mavlink]", SEC_SKIPPED}, {"[model]", SEC_SKIPPED},
};
enum { RING_TABLE = 1 }; /* its index in tables_once */

/* The keys of a sensor table: the float they set and the factor from the
 * written unit (degrees or not) to the field's. */
static const struct {
    const char *key;
    size_t offset;
    double scale;
} sensor_keys[] = {
    {"x_m", offsetof(sm_sensor, x_m), 1.0}, {"y_m", offsetof(sm_sensor, y_m), 1.0},
    {"yaw_rad", offsetof(sm_sensor, yaw_rad), 1.0}, {"yaw_deg", offsetof(sm_sensor, yaw_rad), DEG},
    {"cone_rad", offsetof(sm_sensor, cone_rad), 1.0}, {"cone_deg", offsetof(sm_sensor, cone_rad), DEG},
    {"z_min_m", offsetof(sm_sensor, z_min_m), 1.0}, {"z_max_m", offsetof(sm_sensor, z_max_m), 1.0},
    {"p_max", offsetof(sm_sensor, p_max), 1.0},
    {"sigma_phi_rad", offsetof(sm_sensor, sigma_phi_rad), 1.0},
    {"sigma_phi_deg", offsetof(sm_sensor, sigma_phi_rad), DEG},
    {"falloff_per_m", offsetof(sm_sensor, falloff_per_m), 1.0},
    {"p_miss", offsetof(sm_sensor, p_miss), 1.0}, {"p_random", offsetof(sm_sensor, p_random), 1.0},
};

/* Sets one field of a sensor from key = value and marks in mask which key
 * set it (its index + 1). 0 if set; -1 if the key is unknown; else the
 * mark of the key that set the field before in this table (the same key
 * twice, or yaw_deg beside yaw_rad): neither may silently win. */
static int set_field(sm_sensor *s, sm_sensor *mask, const char *key, double v)
{
    size_t k;
    for (k = 0; k < sizeof sensor_keys / sizeof sensor_keys[0]; k++) {
        float *field, *seen;
        if (strcmp(key, sensor_keys[k].key) != 0)
            continue;
        field = (float *)(void *)((char *)s + sensor_keys[k].offset);
        seen = (float *)(void *)((char *)mask + sensor_keys[k].offset);
        if (*seen != 0.0f)
            return (int)*seen;
        *field = (float)(v * sensor_keys[k].scale);
        *seen = (float)(k + 1);
        return 0;
    }
    return -1;
}

/* Digits of base from *s into out (with single underscores between them,
 * as TOML allows, left out); the number of digits. */
static int digits(const char **s, int base, char *out, size_t *n, size_t cap)
{
    int count = 0;
    for (;; (*s)++) {
        int c = (unsigned char)**s;
        if (c == '_' && count > 0)
            c = (unsigned char)*++*s;
        if (!(base == 16 ? isxdigit(c) : c >= '0' && c < '0' + base))
            return count && (*s)[-1] == '_' ? -1 : count;
        if (*n + 1 < cap)
            out[(*n)++] = (char)c;
        count++;
    }
}

/* The digits of a hex, octal or binary integer, rounded to the nearest
 * double as Python's float(int) does, at any length (strtoull stops at
 * 2^64): written out as hex, which strtod rounds correctly. */
static double based_integer(const char *digits_in, int base)
{
    char hex[1200] = "0x";
    size_t nd = strlen(digits_in), bits = base == 16 ? 4 : base == 8 ? 3 : 1, total = nd * bits;
    size_t h = 2, i;
    if (base == 16)
        return strtod(strncat(hex, digits_in, sizeof hex - 3), NULL);
    /* Four bits a hex digit, grouped from the right: the first digit takes
     * the top total % 4 bits (four if none are left over). */
    for (i = total % 4 ? total % 4 : 4; ; i += 4) {
        size_t b, d = 0;
        for (b = i < 4 ? 0 : i - 4; b < i; b++) {
            size_t digit = b / bits, shift = bits - 1 - b % bits;
            d = d * 2 + (((size_t)(digits_in[digit] - '0') >> shift) & 1u);
        }
        if (h + 1 < sizeof hex)
            hex[h++] = "0123456789abcdef"[d];
        if (i >= total)
            break;
    }
    hex[h] = 0;
    return strtod(hex, NULL);
}

/* A TOML integer or float (tomllib's grammar: 1_000, 0x1f, 0o17, 0b101,
 * +3, 1e3, inf, nan; not .5, 5. or 01) making up all of s but trailing
 * blanks: 0 with *v, -1 if s is anything else. */
static int toml_number(const char *s, double *v)
{
    char buf[1024];
    size_t n = 0;
    const char *p = s, *start;
    int k;
    if (p[0] == '0' && (p[1] == 'x' || p[1] == 'o' || p[1] == 'b')) {
        int base = p[1] == 'x' ? 16 : p[1] == 'o' ? 8 : 2;
        p += 2;
        if (digits(&p, base, buf, &n, sizeof buf) <= 0)
            return -1;
        buf[n] = 0;
        *v = based_integer(buf, base);
    } else {
        if (*p == '+' || *p == '-')
            buf[n++] = *p++;
        if (!strncmp(p, "inf", 3) || !strncmp(p, "nan", 3)) {
            memcpy(buf + n, p, 3);
            n += 3;
            p += 3;
        } else {
            start = p;
            k = digits(&p, 10, buf, &n, sizeof buf);
            if (k <= 0 || (*start == '0' && k > 1))
                return -1;
            if (*p == '.') {
                buf[n++] = *p++;
                if (digits(&p, 10, buf, &n, sizeof buf) <= 0)
                    return -1;
            }
            if (*p == 'e' || *p == 'E') {
                buf[n++] = *p++;
                if (*p == '+' || *p == '-')
                    buf[n++] = *p++;
                if (digits(&p, 10, buf, &n, sizeof buf) <= 0)
                    return -1;
            }
        }
        buf[n] = 0;
        *v = strtod(buf, NULL);
    }
    while (isspace((unsigned char)*p))
        p++;
    return *p == 0 ? 0 : -1;
}

/* A key as written: bare, or quoted ("x_m", 'x_m') without escapes, as
 * TOML allows; the quotes stripped in place. 0, or -1 if quoted badly. */
static int unquote(char *key)
{
    size_t n = strlen(key);
    if (n == 0 || (key[0] != '"' && key[0] != '\''))
        return 0;
    if (n < 2 || key[n - 1] != key[0] || memchr(key + 1, key[0], n - 2) ||
        (key[0] == '"' && memchr(key + 1, '\\', n - 2)))
        return -1;
    memmove(key, key + 1, n - 2);
    key[n - 2] = 0;
    return 0;
}

/* Whether the line s is the table header h ("[ring]", "[[sensor]]"): its
 * name may have blanks around it or quotes, nothing after it but blanks. */
static int is_header(const char *s, const char *h)
{
    char name[64];
    size_t depth = h[1] == '[' ? 2 : 1, k = 0, i;
    for (i = 0; i < depth; i++)
        if (*s++ != '[')
            return 0;
    while (*s == ' ' || *s == '\t')
        s++;
    while (*s && *s != ']' && k + 1 < sizeof name)
        name[k++] = *s++;
    while (k > 0 && (name[k - 1] == ' ' || name[k - 1] == '\t'))
        k--;
    name[k] = 0;
    for (i = 0; i < depth; i++)
        if (*s++ != ']')
            return 0;
    while (isspace((unsigned char)*s))
        s++;
    return *s == 0 && unquote(name) == 0 && strlen(name) == strlen(h) - 2 * depth &&
           strncmp(name, h + depth, strlen(name)) == 0;
}

/* Where the line's comment starts: the first # outside a string (a name
 * may hold one); NULL if none. */
static char *comment_start(char *s)
{
    char quote = 0;
    for (; *s; s++) {
        if (quote == '"' && *s == '\\' && s[1])
            s++;
        else if (quote && *s == quote)
            quote = 0;
        else if (!quote && (*s == '"' || *s == '\''))
            quote = *s;
        else if (!quote && *s == '#')
            return s;
    }
    return NULL;
}

/* Whether s is one TOML string, basic ("...", its escapes checked) or
 * literal ('...'), then blanks: what tomllib takes for a one-line name. */
static int is_string(const char *s)
{
    char q = *s++;
    if (q != '"' && q != '\'')
        return 0;
    for (; *s && *s != q; s++) {
        int k, n;
        if (q == '\'' || *s != '\\')
            continue;
        s++;
        if (strchr("btnfr\"\\", *s) != NULL && *s)
            continue;
        if (*s != 'u' && *s != 'U')
            return 0;
        {
            unsigned long cp = 0;
            n = *s == 'u' ? 4 : 8;
            for (k = 1; k <= n; k++) {
                if (!isxdigit((unsigned char)s[k]))
                    return 0;
                cp = cp * 16 + (unsigned long)(isdigit((unsigned char)s[k]) ? s[k] - '0'
                                               : (tolower((unsigned char)s[k]) - 'a' + 10));
            }
            if (cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF))   /* not a scalar value */
                return 0;
            s += n;
        }
    }
    if (*s++ != q)
        return 0;
    while (isspace((unsigned char)*s))
        s++;
    return *s == 0;
}

int fw_rig_load(sm_rig *rig, const char *name, char *err, size_t err_len)
{
    FILE *fp;
    int rc;
    if (!strcmp(name, "paper12")) {
        sm_rig_paper12(rig);
        return 0;
    }
    if ((fp = fopen(name, "r")) == NULL) {
        snprintf(err, err_len, "rig %s: not paper12 and not a readable file", name);
        return -1;
    }
    rc = fw_rig_read(rig, fp, name, err, err_len);
    fclose(fp);
    return rc;
}

static int read_rig(sm_rig *rig, FILE *fp, const char *name, char *err, size_t err_len)
{
    char line[511];
    long len;
    int flags, section = SEC_TOP, lineno = 0, n = 0, ring_count = 0, k, set;
    int ring_has_count = 0, ring_has_radius = 0, ring_has_first = 0, have_name = 0;
    unsigned seen = 0; /* bits of tables_once */
    double ring_radius = 0.0, ring_first_deg = 0.0;
    sm_sensor defaults, default_mask, *cur = NULL;
    sm_sensor tables[SM_MAX_SENSORS], masks[SM_MAX_SENSORS];
    sm_rig p12;
    sm_rig_paper12(&p12);
    defaults = p12.sensor[0]; /* paper12's cone, range and p_hit */
    defaults.x_m = defaults.y_m = defaults.yaw_rad = 0.0f;
    memset(&default_mask, 0, sizeof default_mask);
    while ((len = sim_read_line(fp, line, sizeof line, &flags)) >= 0) {
        char *s = line, *eq, *key, *end, *hash;
        double v;
        lineno++;
        if (flags & SIM_LINE_BAD) {
            snprintf(err, err_len, "rig %s:%d: a control character or bytes not UTF-8 (TOML "
                     "takes neither)", name, lineno);
            return -1;
        }
        hash = comment_start(s);
        /* Longer than the buffer: the rest was a comment if one began
         * here (TOML allows any length; it is skipped), else refused,
         * where it once became a line of its own. */
        if ((flags & SIM_LINE_LONG) && hash == NULL) {
            snprintf(err, err_len, "rig %s:%d: line longer than %d characters", name, lineno,
                     (int)sizeof line - 1);
            return -1;
        }
        if (hash != NULL)
            *hash = 0;
        while (isspace((unsigned char)*s))
            s++;
        if (section == SEC_SKIPPED && (strstr(s, "\"\"\"") || strstr(s, "'''"))) {
            /* Its lines would be read as the rig's: a [[sensor]] in one
             * became a sensor the bridge does not have. */
            snprintf(err, err_len, "rig %s:%d: a multi-line string (firmware_sim reads the "
                     "bridge's tables only as far as to skip them)", name, lineno);
            return -1;
        }
        if (*s == 0 || (section == SEC_SKIPPED && *s != '['))
            continue;
        if (is_header(s, "[[sensor]]")) {
            if (n == SM_MAX_SENSORS) {
                snprintf(err, err_len, "rig %s:%d: more than %d sensors", name, lineno, SM_MAX_SENSORS);
                return -1;
            }
            section = SEC_SENSOR;
            cur = &tables[n];
            memset(cur, 0, sizeof *cur);
            memset(&masks[n], 0, sizeof masks[n]);
            n++;
            continue;
        }
        for (k = 0; k < (int)(sizeof tables_once / sizeof tables_once[0]); k++)
            if (is_header(s, tables_once[k].header))
                break;
        if (k < (int)(sizeof tables_once / sizeof tables_once[0])) {
            if (seen & (1u << k)) {
                snprintf(err, err_len, "rig %s:%d: %s given twice", name, lineno,
                         tables_once[k].header);
                return -1;
            }
            seen |= 1u << k;
            section = tables_once[k].section;
            continue;
        }
        if (is_header(s, "[sensor]")) {
            snprintf(err, err_len, "rig %s:%d: [sensor] is a single table: write [[sensor]] "
                     "(double brackets) above each sensor", name, lineno);
            return -1;
        }
        if (*s == '[') {
            s[strcspn(s, "\r\n")] = 0;
            snprintf(err, err_len, "rig %s:%d: unknown table %s", name, lineno, s);
            return -1;
        }
        if ((eq = strchr(s, '=')) == NULL) {
            snprintf(err, err_len, "rig %s:%d: expected key = value", name, lineno);
            return -1;
        }
        *eq = 0;
        key = s;
        for (end = eq; end > key && isspace((unsigned char)end[-1]);)
            *--end = 0;
        s = eq + 1;
        while (isspace((unsigned char)*s))
            s++;
        /* TOML this reader leaves to the bridge, refused by name. */
        if ((key[0] != '"' && key[0] != '\'' && strchr(key, '.')) || *s == '{' || *s == '[' ||
            !strncmp(s, "\"\"\"", 3) || !strncmp(s, "'''", 3)) {
            snprintf(err, err_len, "rig %s:%d: %s: dotted keys, inline tables, arrays and "
                     "multi-line strings are TOML firmware_sim does not read", name, lineno, key);
            return -1;
        }
        if (unquote(key) != 0) {
            snprintf(err, err_len, "rig %s:%d: a key in quotes must be one string", name, lineno);
            return -1;
        }
        if (section == SEC_TOP && !strcmp(key, "name")) {
            /* The name is the bridge's; here it need only be a string, once. */
            if (!is_string(s)) {
                snprintf(err, err_len, "rig %s:%d: name must be a string (name = \"my-robot\")",
                         name, lineno);
                return -1;
            }
            if (have_name++) {
                snprintf(err, err_len, "rig %s:%d: name given twice", name, lineno);
                return -1;
            }
            continue;
        }
        if (toml_number(s, &v) != 0 || !isfinite(v)) {
            snprintf(err, err_len, "rig %s:%d: %s must be a number", name, lineno, key);
            return -1;
        }
        if (section == SEC_RING) {
            int *has = !strcmp(key, "count") ? &ring_has_count
                     : !strcmp(key, "radius_m") ? &ring_has_radius
                     : !strcmp(key, "first_yaw_deg") ? &ring_has_first : NULL;
            if (has == NULL)
                goto unknown;
            if ((*has)++) {
                snprintf(err, err_len, "rig %s:%d: [ring] %s given twice", name, lineno, key);
                return -1;
            }
            if (has == &ring_has_count) {
                if (v != floor(v) || v < 1.0 || v > SM_MAX_SENSORS) {
                    snprintf(err, err_len, "rig %s:%d: [ring] count must be a whole 1..%d",
                             name, lineno, SM_MAX_SENSORS);
                    return -1;
                }
                ring_count = (int)v;
            } else if (has == &ring_has_radius) {
                if (v < 0.0) {
                    snprintf(err, err_len, "rig %s:%d: [ring] radius_m must be >= 0 (the sensors "
                             "face outwards from the centre)", name, lineno);
                    return -1;
                }
                ring_radius = v;
            } else {
                ring_first_deg = v;
            }
            continue;
        }
        if (section == SEC_DEFAULTS)
            set = set_field(&defaults, &default_mask, key, v);
        else if (section == SEC_SENSOR)
            set = set_field(cur, &masks[n - 1], key, v);
        else
            goto unknown;
        if (set < 0)
            goto unknown;
        if (set > 0) {
            const char *before = sensor_keys[set - 1].key;
            if (!strcmp(before, key))
                snprintf(err, err_len, "rig %s:%d: %s given twice", name, lineno, key);
            else
                snprintf(err, err_len, "rig %s:%d: give %s or %s, not both", name, lineno, before, key);
            return -1;
        }
        continue;
unknown:
        snprintf(err, err_len, "rig %s:%d: unknown key '%s'", name, lineno, key);
        return -1;
    }
    if ((seen & 1u << RING_TABLE) && (!ring_has_count || !ring_has_radius)) {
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
        double yaw = ring_first_deg * DEG +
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
}

int fw_rig_read(sm_rig *rig, FILE *fp, const char *name, char *err, size_t err_len)
{
    int rc = read_rig(rig, fp, name, err, err_len);
    /* The message quotes the file (keys, tables): its control characters,
     * a carriage return or a terminal escape, would garble the one line. */
    if (rc != 0 && err_len > 0) {
        char *c;
        for (c = err; *c; c++)
            if ((unsigned char)*c < 0x20 || *c == 0x7f)
                *c = '?';
    }
    return rc;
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
