/* yaml_read.h - the typed reading of a libyaml document that the job
 * reader is built from (yaml_read.c), apart from the job's schema
 * (job_yaml.c): located messages (FILE:LINE:COL, or the --set override),
 * scalars read as numbers, integers, durations, strings and names of a
 * table, mappings walked against a table of keys with "did you mean", the
 * bounded read of the file and the event pre-pass.  Private to src/job/.
 */
#ifndef REPOSE_JOB_YAML_READ_H
#define REPOSE_JOB_YAML_READ_H

#include <stddef.h>
#include <yaml.h>

#include "job_yaml_internal.h"

/* Limits.  A real job file is a few hundred bytes and 3 levels deep (a
 * batch printed by `repose validate` up to a few MiB); the limits sit far
 * above that and far below what hurts.  Nesting is capped
 * because libyaml's scanner costs O(depth) per token (1 MiB of '[' takes
 * minutes unbounded); anchors because each alias is resolved by a linear
 * search over them.  The walk reads each node of the file at most twice
 * (a source's shape is read before its other keys), so only aliases can
 * use up RD_MAX_VISITS. */
#define RD_MAX_FILE_BYTES (16L * 1024L * 1024L)
#define RD_MAX_STRING 4096
#define RD_MAX_DEPTH 32
#define RD_MAX_NODES 100000
#define RD_MAX_ANCHORS 256
#define RD_MAX_VISITS (2 * RD_MAX_NODES)
#define RD_PATH_MAX 256   /* key paths are built from known keys and indices */
#define RD_SHOW_MAX 60    /* bytes of a user's scalar quoted in a message */

typedef struct {
    const char *file;      /* the job path as given, first in every message */
    yaml_document_t *doc;
    rp_job *job;
    rp_error *err;
    long visits;           /* nodes visited so far, aliases each time */
    const char *const *sets; /* the overrides applied to doc (job_set.c) */
    size_t n_sets;
    size_t *str_tags;      /* file positions of scalars tagged !!str explicitly, sorted */
    size_t n_str_tags;
} rd_ctx;

/* Called for each key of a mapping that is in its table; path is the
 * value's full key path. */
typedef rp_status (*rd_key_fn)(rd_ctx *r, int key, const yaml_node_t *key_node,
                               const yaml_node_t *value, const char *path, void *obj);

const char *rd_where(const rd_ctx *r, const yaml_node_t *node, char *buf, size_t size);
rp_status rd_fail(rd_ctx *r, const yaml_node_t *node, const char *path,
                         const char *fmt, ...) __attribute__((format(printf, 4, 5)));
const char *rd_show_text(const char *s, size_t len, char buf[RD_SHOW_MAX + 8]);
const char *rd_show(const yaml_node_t *n, char buf[RD_SHOW_MAX + 8]);
int rd_is_null(const yaml_node_t *n);
const char *rd_kind(const yaml_node_t *n, char buf[RD_SHOW_MAX + 16]);
const char *rd_list(const char *const *names, int n, char *buf, size_t size);
size_t rd_levenshtein(const char *a, size_t na, const char *b);
const char *rd_suggest(const char *s, size_t len, const char *const *names, int n);
rp_status rd_node(rd_ctx *r, int id, const yaml_node_t *from, const char *path,
                         yaml_node_t **out);
rp_status rd_scalar(rd_ctx *r, const yaml_node_t *n, const char *path,
                           const char *what, const char **text, size_t *len);
int rd_tagged_string(const rd_ctx *r, const yaml_node_t *n);
int rd_is_nonfinite_word(const char *s);
size_t rd_decimal_prefix(const char *s, size_t len, int *octal_like);
rp_status rd_decimal(rd_ctx *r, const yaml_node_t *node, const char *path,
                            const char *s, size_t n, double *out);
rp_status rd_number(rd_ctx *r, const yaml_node_t *n, const char *path, double *out);
rp_status rd_int(rd_ctx *r, const yaml_node_t *n, const char *path, int *out);
rp_status rd_duration(rd_ctx *r, const yaml_node_t *n, const char *path, double *out);
rp_status rd_string(rd_ctx *r, const yaml_node_t *n, const char *path, const char **out);
rp_status rd_enum(rd_ctx *r, const yaml_node_t *n, const char *path,
                         const char *const *names, int n_names, int *out);
rp_status rd_require(rd_ctx *r, const yaml_node_t *n, const char *path, int ok,
                            const char *rule);
rp_status rd_number_min(rd_ctx *r, const yaml_node_t *n, const char *path,
                               double min, int strict, double *out);
rp_status rd_duration_min(rd_ctx *r, const yaml_node_t *n, const char *path,
                                 int strict, double *out);
rp_status rd_paper_range(rd_ctx *r, const yaml_node_t *n, const char *path,
                                double v, double lo, double hi);
rp_status rd_oom(rd_ctx *r);
rp_status rd_map(rd_ctx *r, const yaml_node_t *map, const char *path,
                        const char *const *keys, int n_keys, rd_key_fn fn, void *obj,
                        unsigned *seen_out);
rp_status rd_read_file(const char *path, unsigned char **out, size_t *n_out,
                              rp_error *err);
const char *rd_at(const char *name, int is_set, yaml_mark_t m, size_t n, char *buf,
                         size_t size);
rp_status rd_str_tags(rd_ctx *r, const unsigned char *text, size_t n);

#endif
