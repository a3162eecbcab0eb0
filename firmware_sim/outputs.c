/* Outputs checked before any work: --out and --truth are never an input
 * (the world's YAML and image, the route, the rig file), never each other,
 * never a directory and never a log the bridge recorded (its sidecar
 * LOG.meta.json beside it). Nothing is opened for writing until this passes,
 * so a refusal creates and truncates nothing. */
#define _GNU_SOURCE
#include <errno.h>
#include <limits.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include "fwsim.h"

/* A file as the kernel knows it (st_dev, st_ino: links and "./" spellings
 * are the same file), or, not there yet, as the path it will be created
 * at: its folder resolved, then its name. */
typedef struct {
    const char *role;       /* "--out", "the world", ... */
    const char *path;
    int exists;
    dev_t dev;
    ino_t ino;
    char where[PATH_MAX + 256];
} named_file;

static void name_file(named_file *f, const char *role, const char *path)
{
    struct stat st;
    const char *slash = strrchr(path, '/');
    char dir[PATH_MAX], real[PATH_MAX];
    memset(f, 0, sizeof *f);
    f->role = role;
    f->path = path;
    if (stat(path, &st) == 0) {
        f->exists = 1;
        f->dev = st.st_dev;
        f->ino = st.st_ino;
        return;
    }
    snprintf(dir, sizeof dir, "%.*s", slash ? (int)(slash - path) + (slash == path) : 1,
             slash ? path : ".");
    if (realpath(dir, real) != NULL)
        snprintf(f->where, sizeof f->where, "%s/%s", real, slash ? slash + 1 : path);
    else
        snprintf(f->where, sizeof f->where, "%s", path);
}

static int same_file(const named_file *a, const named_file *b)
{
    if (a->exists && b->exists)
        return a->dev == b->dev && a->ino == b->ino;
    return !a->exists && !b->exists && !strcmp(a->where, b->where);
}

/* One output against the inputs and the outputs before it. */
static int check_output(const named_file *out, const named_file *others, int n_others,
                        char *err, size_t err_len)
{
    char sidecar[PATH_MAX + 16];
    struct stat st;
    int k;
    if (stat(out->path, &st) == 0 && S_ISDIR(st.st_mode)) {
        snprintf(err, err_len, "%s %s is a directory, not a file", out->role, out->path);
        return -1;
    }
    for (k = 0; k < n_others; k++) {
        if (same_file(out, &others[k])) {
            snprintf(err, err_len, "%s %s is %s %s: choose another %s", out->role, out->path,
                     others[k].role, others[k].path, out->role);
            return -1;
        }
    }
    /* A log with a sidecar was recorded (the bridge's --record, `sonarbridge
     * import`): a frame log written over it would leave the sidecar
     * describing another log, and --replay would map with its rig and grid. */
    snprintf(sidecar, sizeof sidecar, "%s.meta.json", out->path);
    if (stat(sidecar, &st) == 0) {
        snprintf(err, err_len, "%s has a sidecar %s: a recorded log; choose another %s or "
                 "remove both", out->path, sidecar, out->role);
        return -1;
    }
    return 0;
}

int fw_outputs_check(const fw_options *o, char *err, size_t err_len)
{
    char yaml[PATH_MAX], image[PATH_MAX], msg[256];
    named_file files[6];
    int n = 0;
    if (o->out_path == NULL && o->truth_path == NULL)
        return 0;
    /* An unreadable YAML names no image: the load then refuses the world. */
    (void)sim_world_files(o->world_path, yaml, sizeof yaml, image, sizeof image, msg, sizeof msg);
    name_file(&files[n++], "the world", yaml);
    if (image[0])
        name_file(&files[n++], "the world's image", image);
    name_file(&files[n++], "the --route file", o->route_path);
    if (strcmp(o->rig_name, "paper12") != 0)  /* the built-in name reads no file */
        name_file(&files[n++], "the --rig file", o->rig_name);
    if (o->out_path) {
        name_file(&files[n], "--out", o->out_path);
        if (check_output(&files[n], files, n, err, err_len) != 0)
            return -1;
        files[n++].role = "the --out file";
    }
    if (o->truth_path) {
        name_file(&files[n], "--truth", o->truth_path);
        if (check_output(&files[n], files, n, err, err_len) != 0)
            return -1;
    }
    return 0;
}
