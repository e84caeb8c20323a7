/* job_yaml.c - reading a job file into an rp_job: file -> YAML document
 * (libyaml) -> overrides applied -> checked struct.  The file is read whole (at most 16 MiB, room for
 * the printed list of a batch of RP_JOB_MAX_DEMS tiles),
 * parsed once as an event stream to bound its nesting, node and anchor
 * counts before anything is built, then loaded with libyaml's document
 * API and walked along the job's schema, which is the only thing that
 * decides what may appear where: every key is looked up in the table of
 * its mapping, every value is read as the type of its key, and each error
 * names FILE:LINE:COL of the offending node and the full key path
 * ("sources[1].radius_m"; list indices count from 0).  Each value is checked
 * on its own here; the rules between keys are rp_job_finish's (job.c), which
 * gets a callback to find where a key sits.  Overrides (--set, job_set.c)
 * are applied to the document between loading and walking, and their
 * nodes are located by the override instead of a line.  `dem:` entries go
 * to job_dem.c, which expands patterns.  Hostile files: the limits
 * below keep time and memory proportional to the file's size, and the
 * walk counts every node it visits, so aliases used over and over (a
 * "billion laughs" document) run out of budget instead of out of memory.
 */
#include "job_yaml_internal.h"

#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <yaml.h>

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
} rd_ctx;

/* Called for each key of a mapping that is in its table; path is the
 * value's full key path. */
typedef rp_status (*rd_key_fn)(rd_ctx *r, int key, const yaml_node_t *key_node,
                               const yaml_node_t *value, const char *path, void *obj);

/* ---- messages ---- */

/* Where node came from: "FILE:LINE:COL", or the override that put it
 * there ("--set solver.r2=8"). */
static const char *rd_where(const rd_ctx *r, const yaml_node_t *node, char *buf, size_t size)
{
    if (node->start_mark.index == RP_JOB_SET_MARK && node->start_mark.line < r->n_sets)
        rp_job_set_show(r->sets[node->start_mark.line], buf, size);
    else
        snprintf(buf, size, "%s:%zu:%zu", r->file, node->start_mark.line + 1,
                 node->start_mark.column + 1);
    return buf;
}

static rp_status rd_fail(rd_ctx *r, const yaml_node_t *node, const char *path,
                         const char *fmt, ...) __attribute__((format(printf, 4, 5)));
static rp_status rd_fail(rd_ctx *r, const yaml_node_t *node, const char *path,
                         const char *fmt, ...)
{
    char body[RP_ERROR_MSG_MAX], where[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(body, sizeof body, fmt, ap);
    va_end(ap);
    return rp_fail(r->err, RP_ERR_JOB, "%s: %s%s%s", rd_where(r, node, where, sizeof where),
                   path, path[0] ? ": " : "", body);
}

/* A user's scalar, quoted in a message: cut to RD_SHOW_MAX bytes, with
 * control bytes (possible through "\x01" escapes) shown as '?'. */
static const char *rd_show_text(const char *s, size_t len, char buf[RD_SHOW_MAX + 8])
{
    size_t n = len < RD_SHOW_MAX ? len : RD_SHOW_MAX;
    for (size_t k = 0; k < n; k++) {
        unsigned char c = (unsigned char)s[k];
        buf[k] = c < 0x20 || c == 0x7f ? '?' : (char)c;
    }
    strcpy(buf + n, len > n ? "..." : "");
    return buf;
}

static const char *rd_show(const yaml_node_t *n, char buf[RD_SHOW_MAX + 8])
{
    return rd_show_text((const char *)n->data.scalar.value, n->data.scalar.length, buf);
}

/* YAML's null: an empty plain scalar, ~ or null.  A section given as null
 * ("solver:" with every key commented out) counts as empty. */
static int rd_is_null(const yaml_node_t *n)
{
    if (n->type != YAML_SCALAR_NODE || n->data.scalar.style != YAML_PLAIN_SCALAR_STYLE)
        return 0;
    const char *s = (const char *)n->data.scalar.value;
    return n->data.scalar.length == 0 || strcmp(s, "~") == 0 || strcmp(s, "null") == 0
        || strcmp(s, "Null") == 0 || strcmp(s, "NULL") == 0;
}

/* What a node is, for "expected X, got Y". */
static const char *rd_kind(const yaml_node_t *n, char buf[RD_SHOW_MAX + 16])
{
    char shown[RD_SHOW_MAX + 8];
    if (n->type == YAML_MAPPING_NODE)
        return "a mapping";
    if (n->type == YAML_SEQUENCE_NODE)
        return "a list";
    if (rd_is_null(n))
        return "an empty value";
    snprintf(buf, RD_SHOW_MAX + 16, "<%s>", rd_show(n, shown));
    return buf;
}

/* The names of a table joined with ", ", for messages. */
static const char *rd_list(const char *const *names, int n, char *buf, size_t size)
{
    size_t used = 0;
    buf[0] = '\0';
    for (int k = 0; k < n && used < size; k++) {
        int w = snprintf(buf + used, size - used, "%s%s", k ? ", " : "", names[k]);
        if (w < 0)
            break;
        used += (size_t)w;
    }
    return buf;
}

/* Edit distance, for "did you mean"; b is a short table entry. */
static size_t rd_levenshtein(const char *a, size_t na, const char *b)
{
    size_t nb = strlen(b);
    size_t row[64];
    if (nb >= sizeof row / sizeof *row)
        return (size_t)-1;
    for (size_t j = 0; j <= nb; j++)
        row[j] = j;
    for (size_t i = 1; i <= na; i++) {
        size_t diag = row[0];
        row[0] = i;
        for (size_t j = 1; j <= nb; j++) {
            size_t up = row[j];
            size_t best = diag + (a[i - 1] != b[j - 1]);
            if (up + 1 < best)
                best = up + 1;
            if (row[j - 1] + 1 < best)
                best = row[j - 1] + 1;
            row[j] = best;
            diag = up;
        }
    }
    return row[nb];
}

/* The nearest name in the table: edit distance <= 2, else a prefix either
 * way ("repose_angle" -> "repose_angle_deg"); NULL when nothing is near. */
static const char *rd_suggest(const char *s, size_t len, const char *const *names, int n)
{
    const char *best = NULL;
    size_t best_d = 3;
    for (int k = 0; k < n; k++) {
        size_t nk = strlen(names[k]);
        if ((len > nk ? len - nk : nk - len) > 2)
            continue;
        size_t d = rd_levenshtein(s, len, names[k]);
        if (d < best_d) {
            best_d = d;
            best = names[k];
        }
    }
    for (int k = 0; !best && k < n; k++) {
        size_t nk = strlen(names[k]);
        if (len >= 3 && ((len < nk && strncmp(names[k], s, len) == 0)
                         || (nk < len && strncmp(names[k], s, nk) == 0)))
            best = names[k];
    }
    return best;
}

/* ---- scalars ---- */

static rp_status rd_node(rd_ctx *r, int id, const yaml_node_t *from, const char *path,
                         yaml_node_t **out)
{
    yaml_node_t *n = yaml_document_get_node(r->doc, id);
    if (!n)
        return rp_fail(r->err, RP_ERR_INTERNAL, "%s: libyaml gave a dangling node", r->file);
    if (++r->visits > RD_MAX_VISITS)
        return rd_fail(r, from, path, "more than %d nodes to read (each use of an alias "
                       "counts): refusing the file", RD_MAX_VISITS);
    *out = n;
    return RP_OK;
}

/* A non-null scalar of at most RD_MAX_STRING bytes; what names the
 * expected type for the message. */
static rp_status rd_scalar(rd_ctx *r, const yaml_node_t *n, const char *path,
                           const char *what, const char **text, size_t *len)
{
    char kind[RD_SHOW_MAX + 16];
    if (n->type != YAML_SCALAR_NODE || rd_is_null(n))
        return rd_fail(r, n, path, "expected %s, got %s", what, rd_kind(n, kind));
    if (n->data.scalar.length > RD_MAX_STRING)
        return rd_fail(r, n, path, "a string of %zu bytes is longer than the limit of %d",
                       n->data.scalar.length, RD_MAX_STRING);
    *text = (const char *)n->data.scalar.value;
    *len = n->data.scalar.length;
    return RP_OK;
}

/* YAML 1.1's spellings of infinity and not-a-number. */
static int rd_is_nonfinite_word(const char *s)
{
    static const char *const words[] = {
        ".inf", ".Inf", ".INF", "+.inf", "+.Inf", "+.INF", "-.inf", "-.Inf", "-.INF",
        ".nan", ".NaN", ".NAN"
    };
    for (size_t k = 0; k < sizeof words / sizeof *words; k++)
        if (strcmp(s, words[k]) == 0)
            return 1;
    return 0;
}

/* Length of the longest prefix of s that is a decimal number, in the form
 * that YAML's schemas and strtod read alike:
 *   [-+]? ( digits [ "." digits* ] | "." digits ) ( [eE] [-+]? digits )?
 * so no hex, no "inf"/"nan" words, no underscores, no sexagesimal.
 * *octal_like is set for an integer part with a superfluous leading zero
 * ("010"), which YAML 1.1 reads as octal and YAML 1.2 as decimal. */
static size_t rd_decimal_prefix(const char *s, size_t len, int *octal_like)
{
    size_t k = 0, int_digits = 0, frac_digits = 0;
    *octal_like = 0;
    if (k < len && (s[k] == '-' || s[k] == '+'))
        k++;
    size_t int_start = k;
    while (k < len && s[k] >= '0' && s[k] <= '9')
        k++, int_digits++;
    if (int_digits > 1 && s[int_start] == '0')
        *octal_like = 1;
    if (k < len && s[k] == '.') {
        k++;
        while (k < len && s[k] >= '0' && s[k] <= '9')
            k++, frac_digits++;
        if (int_digits == 0 && frac_digits == 0)
            return 0;
    }
    if (int_digits == 0 && frac_digits == 0)
        return 0;
    if (k < len && (s[k] == 'e' || s[k] == 'E')) {
        size_t e = k + 1;
        if (e < len && (s[e] == '-' || s[e] == '+'))
            e++;
        size_t exp_start = e;
        while (e < len && s[e] >= '0' && s[e] <= '9')
            e++;
        if (e > exp_start)
            k = e;
    }
    return k;
}

/* The first n bytes of s as a finite double, or why not. */
static rp_status rd_decimal(rd_ctx *r, const yaml_node_t *node, const char *path,
                            const char *s, size_t n, double *out)
{
    char shown[RD_SHOW_MAX + 8];
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    /* strtod must stop exactly where the grammar did: anything else means
     * a locale with another decimal point, or a form the grammar refused. */
    if (end != s + n)
        return rd_fail(r, node, path, "expected a number, got <%s>", rd_show(node, shown));
    if (!isfinite(v))
        return rd_fail(r, node, path, "<%s> must be finite", rd_show(node, shown));
    *out = v;
    return RP_OK;
}

static rp_status rd_number(rd_ctx *r, const yaml_node_t *n, const char *path, double *out)
{
    char shown[RD_SHOW_MAX + 8];
    const char *s;
    size_t len;
    int octal_like;
    rp_status st = rd_scalar(r, n, path, "a number", &s, &len);
    if (st != RP_OK)
        return st;
    if (n->data.scalar.style != YAML_PLAIN_SCALAR_STYLE)
        return rd_fail(r, n, path, "expected a number, got the quoted string <%s> "
                       "(write numbers without quotes)", rd_show(n, shown));
    if (rd_is_nonfinite_word(s))
        return rd_fail(r, n, path, "<%s> must be finite", rd_show(n, shown));
    size_t k = rd_decimal_prefix(s, len, &octal_like);
    if (k == 0 || k != len)
        return rd_fail(r, n, path, "expected a number, got <%s>", rd_show(n, shown));
    if (octal_like)
        return rd_fail(r, n, path, "<%s>: a number must not start with 0 "
                       "(YAML 1.1 reads it as octal)", rd_show(n, shown));
    return rd_decimal(r, n, path, s, len, out);
}

static rp_status rd_int(rd_ctx *r, const yaml_node_t *n, const char *path, int *out)
{
    char shown[RD_SHOW_MAX + 8];
    double v;
    rp_status st = rd_number(r, n, path, &v);
    if (st != RP_OK)
        return st;
    if (v != floor(v))
        return rd_fail(r, n, path, "expected an integer, got <%s>", rd_show(n, shown));
    if (v < INT_MIN || v > INT_MAX)
        return rd_fail(r, n, path, "<%s> is out of the range of an integer", rd_show(n, shown));
    *out = (int)v;
    return RP_OK;
}

/* A duration: a plain number of seconds, or a number and a unit with an
 * optional space between ("90s", "10min", "1.5h", "30 s", "2d"). */
static rp_status rd_duration(rd_ctx *r, const yaml_node_t *n, const char *path, double *out)
{
    static const struct { const char *name; double s; } units[] = {
        {"s", 1.0}, {"min", 60.0}, {"h", 3600.0}, {"d", 86400.0}
    };
    char shown[RD_SHOW_MAX + 8];
    const char *s;
    size_t len;
    int octal_like;
    rp_status st = rd_scalar(r, n, path, "a duration", &s, &len);
    if (st != RP_OK)
        return st;
    int plain = n->data.scalar.style == YAML_PLAIN_SCALAR_STYLE;
    if (plain && rd_is_nonfinite_word(s))
        return rd_fail(r, n, path, "<%s> must be finite", rd_show(n, shown));
    size_t k = rd_decimal_prefix(s, len, &octal_like);
    if (k > 0 && octal_like)
        return rd_fail(r, n, path, "<%s>: a number must not start with 0 "
                       "(YAML 1.1 reads it as octal)", rd_show(n, shown));
    if (k > 0 && k == len && plain)
        return rd_decimal(r, n, path, s, k, out);

    size_t u = k;
    while (u < len && s[u] == ' ')
        u++;
    double factor = 0.0;
    for (size_t j = 0; k > 0 && j < sizeof units / sizeof *units; j++)
        if (len - u == strlen(units[j].name) && memcmp(s + u, units[j].name, len - u) == 0)
            factor = units[j].s;
    if (factor == 0.0)
        return rd_fail(r, n, path, "bad duration <%s>: expected a number of seconds, or a "
                       "number with a unit: s, min, h, d (e.g. 90s, 10min, 1.5h, 2d)",
                       rd_show(n, shown));

    /* strtod reads up to the unit; copy the number so it cannot read on */
    char num[RD_MAX_STRING + 1];
    memcpy(num, s, k);
    num[k] = '\0';
    char *end;
    double v = strtod(num, &end);
    if (end != num + k)
        return rd_fail(r, n, path, "bad duration <%s>: unreadable number", rd_show(n, shown));
    v *= factor;
    if (!isfinite(v))
        return rd_fail(r, n, path, "<%s> must be finite", rd_show(n, shown));
    *out = v;
    return RP_OK;
}

/* A non-empty string without NUL bytes (they would cut it short in C). */
static rp_status rd_string(rd_ctx *r, const yaml_node_t *n, const char *path, const char **out)
{
    const char *s;
    size_t len;
    rp_status st = rd_scalar(r, n, path, "a string", &s, &len);
    if (st != RP_OK)
        return st;
    if (len == 0)
        return rd_fail(r, n, path, "must not be empty");
    if (memchr(s, '\0', len))
        return rd_fail(r, n, path, "must not contain a NUL byte");
    *out = s;
    return RP_OK;
}

/* One of the names of a table; *out is its index. */
static rp_status rd_enum(rd_ctx *r, const yaml_node_t *n, const char *path,
                         const char *const *names, int n_names, int *out)
{
    char list[256], what[300], shown[RD_SHOW_MAX + 8];
    const char *s;
    size_t len;
    rd_list(names, n_names, list, sizeof list);
    snprintf(what, sizeof what, "one of %s", list);
    rp_status st = rd_scalar(r, n, path, what, &s, &len);
    if (st != RP_OK)
        return st;
    for (int k = 0; k < n_names; k++) {
        if (strlen(names[k]) == len && memcmp(names[k], s, len) == 0) {
            *out = k;
            return RP_OK;
        }
    }
    const char *near = rd_suggest(s, len, names, n_names);
    if (near)
        return rd_fail(r, n, path, "must be one of %s, got <%s> (did you mean <%s>?)",
                       list, rd_show(n, shown), near);
    return rd_fail(r, n, path, "must be one of %s, got <%s>", list, rd_show(n, shown));
}

/* "path: rule, got <text>" when ok is false. */
static rp_status rd_require(rd_ctx *r, const yaml_node_t *n, const char *path, int ok,
                            const char *rule)
{
    char shown[RD_SHOW_MAX + 8];
    if (ok)
        return RP_OK;
    return rd_fail(r, n, path, "%s, got <%s>", rule, rd_show(n, shown));
}

static rp_status rd_number_min(rd_ctx *r, const yaml_node_t *n, const char *path,
                               double min, int strict, double *out)
{
    char rule[64];
    rp_status st = rd_number(r, n, path, out);
    if (st != RP_OK)
        return st;
    snprintf(rule, sizeof rule, "must be %s %g", strict ? ">" : ">=", min);
    return rd_require(r, n, path, strict ? *out > min : *out >= min, rule);
}

static rp_status rd_duration_min(rd_ctx *r, const yaml_node_t *n, const char *path,
                                 int strict, double *out)
{
    rp_status st = rd_duration(r, n, path, out);
    if (st != RP_OK)
        return st;
    return rd_require(r, n, path, strict ? *out > 0.0 : *out >= 0.0,
                      strict ? "must be a duration > 0" : "must be a duration >= 0");
}

/* Allowed but outside what the paper tested: a located warning. */
static rp_status rd_paper_range(rd_ctx *r, const yaml_node_t *n, const char *path,
                                double v, double lo, double hi)
{
    char shown[RD_SHOW_MAX + 8], where[512];
    if (v >= lo && v <= hi)
        return RP_OK;
    return rp_job_warn(r->job, r->err, "%s: %s = %s is outside the paper's range [%g, %g]",
                       rd_where(r, n, where, sizeof where), path, rd_show(n, shown), lo, hi);
}

static rp_status rd_oom(rd_ctx *r)
{
    return rp_fail(r->err, RP_ERR_INTERNAL, "%s: out of memory while reading the job", r->file);
}

/* ---- mappings and lists ---- */

/* Walk a mapping whose keys must come from keys[] (at most 32), each at
 * most once, calling fn for each.  A null node is an empty mapping.
 * *seen_out (may be NULL) gets the bit set of the keys given. */
static rp_status rd_map(rd_ctx *r, const yaml_node_t *map, const char *path,
                        const char *const *keys, int n_keys, rd_key_fn fn, void *obj,
                        unsigned *seen_out)
{
    char kind[RD_SHOW_MAX + 16], shown[RD_SHOW_MAX + 8], list[512];
    size_t first_line[32];
    unsigned seen = 0;
    rp_status st = RP_OK;

    if (seen_out)
        *seen_out = 0;
    if (rd_is_null(map))
        return RP_OK;
    if (map->type != YAML_MAPPING_NODE)
        return rd_fail(r, map, path, "expected a mapping (keys such as <%s>), got %s",
                       keys[0], rd_kind(map, kind));
    for (yaml_node_pair_t *p = map->data.mapping.pairs.start;
         p < map->data.mapping.pairs.top; p++) {
        yaml_node_t *kn, *vn;
        const char *name;
        size_t len;
        if ((st = rd_node(r, p->key, map, path, &kn)) != RP_OK)
            return st;
        if (kn->type != YAML_SCALAR_NODE)
            return rd_fail(r, kn, path, "a key must be a name, got %s", rd_kind(kn, kind));
        if ((st = rd_scalar(r, kn, path, "a key", &name, &len)) != RP_OK)
            return st;
        int k = 0;
        while (k < n_keys && !(strlen(keys[k]) == len && memcmp(keys[k], name, len) == 0))
            k++;
        if (k == n_keys) {
            const char *near = rd_suggest(name, len, keys, n_keys);
            if (near)
                return rd_fail(r, kn, path, "unknown key <%s> (did you mean <%s>?)",
                               rd_show(kn, shown), near);
            return rd_fail(r, kn, path, "unknown key <%s> (valid keys here: %s)",
                           rd_show(kn, shown), rd_list(keys, n_keys, list, sizeof list));
        }
        if (seen & (1u << k))
            return rd_fail(r, kn, path, "duplicate key <%s> (first given at line %zu)",
                           keys[k], first_line[k]);
        seen |= 1u << k;
        first_line[k] = kn->start_mark.line + 1;

        char child[RD_PATH_MAX];
        snprintf(child, sizeof child, "%s%s%s", path, path[0] ? "." : "", keys[k]);
        if ((st = rd_node(r, p->value, kn, child, &vn)) != RP_OK)
            return st;
        if ((st = fn(r, k, kn, vn, child, obj)) != RP_OK)
            return st;
    }
    if (seen_out)
        *seen_out = seen;
    return RP_OK;
}

static rp_status rd_rasters(rd_ctx *r, const yaml_node_t *n, const char *path, unsigned *out)
{
    char kind[RD_SHOW_MAX + 16];
    unsigned bits = 0;
    rp_status st;
    if (n->type != YAML_SEQUENCE_NODE)
        return rd_fail(r, n, path, "expected a list of depth, surface, flux, lakes "
                       "(write [] for none), got %s", rd_kind(n, kind));
    size_t k = 0;
    for (yaml_node_item_t *it = n->data.sequence.items.start;
         it < n->data.sequence.items.top; it++, k++) {
        char child[RD_PATH_MAX];
        yaml_node_t *item;
        int e;
        snprintf(child, sizeof child, "%s[%zu]", path, k);
        if ((st = rd_node(r, *it, n, child, &item)) != RP_OK)
            return st;
        if ((st = rd_enum(r, item, child, rp_job_raster_names, RP_JOB_N_RASTERS, &e)) != RP_OK)
            return st;
        bits |= 1u << e;
    }
    *out = bits;
    return RP_OK;
}

/* ---- sources ---- */

enum {
    S_SHAPE, S_RATE_MM_PER_H, S_RATE_M_PER_S, S_DISCHARGE, S_CENTER, S_RADIUS,
    S_INNER, S_OUTER, S_PATH, S_START, S_END, S_INTERPOLATE, N_SOURCE_KEYS
};
static const char *const source_keys[N_SOURCE_KEYS] = {
    "shape", "rate_mm_per_h", "rate_m_per_s", "discharge_m3_per_s", "center", "radius_m",
    "inner_m", "outer_m", "path", "start", "end", "interpolate"
};
static const char *const interp_names[2] = {"step", "linear"};
#define SBIT(k) (1u << (k))
#define S_INTENSITY (SBIT(S_RATE_MM_PER_H) | SBIT(S_RATE_M_PER_S) | SBIT(S_DISCHARGE))
#define S_COMMON (SBIT(S_SHAPE) | SBIT(S_START) | SBIT(S_END) | SBIT(S_INTERPOLATE))
/* Which keys each shape takes, and which of them it needs (the intensity
 * is checked apart: one of three keys).  A raster source's cells carry
 * their rate in m/s, so only a discharge may be given with it. */
static const unsigned shape_takes[4] = {
    [RP_SHAPE_UNIFORM] = S_COMMON | S_INTENSITY,
    [RP_SHAPE_DISK] = S_COMMON | S_INTENSITY | SBIT(S_CENTER) | SBIT(S_RADIUS),
    [RP_SHAPE_RING] = S_COMMON | S_INTENSITY | SBIT(S_CENTER) | SBIT(S_INNER) | SBIT(S_OUTER),
    [RP_SHAPE_RASTER] = S_COMMON | SBIT(S_DISCHARGE) | SBIT(S_PATH),
};
static const unsigned shape_needs[4] = {
    [RP_SHAPE_UNIFORM] = 0,
    [RP_SHAPE_DISK] = SBIT(S_CENTER) | SBIT(S_RADIUS),
    [RP_SHAPE_RING] = SBIT(S_CENTER) | SBIT(S_INNER) | SBIT(S_OUTER),
    [RP_SHAPE_RASTER] = SBIT(S_PATH),
};

typedef struct {
    rp_source *src;
    const yaml_node_t *intensity_key; /* the one given so far, or NULL */
    int loss;                         /* a losses[] entry: rates only */
} rd_source_state;

/* One point [t, v] of an inline hyetograph: a duration and a number >= 0
 * in the key's unit, divided by div to make it SI. */
static rp_status rd_series_point(rd_ctx *r, const yaml_node_t *n, const char *path,
                                 double div, double *t, double *v)
{
    char kind[RD_SHOW_MAX + 16], child[RD_PATH_MAX + 8];
    yaml_node_t *item;
    rp_status st;
    if (n->type != YAML_SEQUENCE_NODE ||
        n->data.sequence.items.top - n->data.sequence.items.start != 2)
        return rd_fail(r, n, path, "expected a point [time, intensity] (e.g. [1h, 20]), got %s",
                       rd_kind(n, kind));
    snprintf(child, sizeof child, "%s[0]", path);
    if ((st = rd_node(r, n->data.sequence.items.start[0], n, child, &item)) != RP_OK ||
        (st = rd_duration_min(r, item, child, 0, t)) != RP_OK)
        return st;
    snprintf(child, sizeof child, "%s[1]", path);
    if ((st = rd_node(r, n->data.sequence.items.start[1], n, child, &item)) != RP_OK ||
        (st = rd_number_min(r, item, child, 0.0, 0, v)) != RP_OK)
        return st;
    *v /= div;
    return RP_OK;
}

static rp_status rd_series_csv(rd_ctx *r, const yaml_node_t *n, const char *path, double div,
                               rp_source *s)
{
    char kind[RD_SHOW_MAX + 16], child[RD_PATH_MAX + 8];
    const yaml_node_t *kn = NULL, *vn = NULL;
    rp_status st;
    const char *name;
    if (n->data.mapping.pairs.top - n->data.mapping.pairs.start == 1) {
        yaml_node_t *a, *b;
        if ((st = rd_node(r, n->data.mapping.pairs.start->key, n, path, &a)) != RP_OK ||
            (st = rd_node(r, n->data.mapping.pairs.start->value, n, path, &b)) != RP_OK)
            return st;
        kn = a;
        vn = b;
    }
    if (!kn || kn->type != YAML_SCALAR_NODE || strcmp((const char *)kn->data.scalar.value, "csv"))
        return rd_fail(r, n, path, "expected {csv: FILE} (a hyetograph file with columns time, "
                       "rate), a number or a list of [time, intensity], got %s", rd_kind(n, kind));
    snprintf(child, sizeof child, "%s.csv", path);
    if ((st = rd_string(r, vn, child, &name)) != RP_OK)
        return st;
    free(s->series_csv);
    s->series_csv = rp_job_path_in_dir(r->job->job_dir, name);
    s->series_csv_divisor = div;
    return s->series_csv ? RP_OK : rd_oom(r);
}

/* An intensity: a number >= 0, a list of [time, intensity] points, or
 * {csv: FILE}; the key's unit divided by div is SI; *constant gets a
 * number's value (SI). */
static rp_status rd_intensity(rd_ctx *r, const yaml_node_t *v, const char *path, double div,
                              rp_source *s, double *constant)
{
    rp_status st;
    if (v->type == YAML_MAPPING_NODE)
        return rd_series_csv(r, v, path, div, s);
    if (v->type != YAML_SEQUENCE_NODE) {
        if ((st = rd_number_min(r, v, path, 0.0, 0, constant)) == RP_OK)
            *constant /= div;
        return st;
    }
    size_t n = (size_t)(v->data.sequence.items.top - v->data.sequence.items.start);
    if (n == 0)
        return rd_fail(r, v, path, "a hyetograph needs at least one point [time, intensity]");
    free(s->series_t_s);
    free(s->series_v);
    s->n_series = 0;
    s->series_t_s = malloc(n * sizeof *s->series_t_s);
    s->series_v = malloc(n * sizeof *s->series_v);
    if (!s->series_t_s || !s->series_v)
        return rd_oom(r);
    for (size_t k = 0; k < n; k++) {
        char child[RD_PATH_MAX];
        yaml_node_t *item;
        snprintf(child, sizeof child, "%s[%zu]", path, k);
        if ((st = rd_node(r, v->data.sequence.items.start[k], v, child, &item)) != RP_OK ||
            (st = rd_series_point(r, item, child, div, &s->series_t_s[k], &s->series_v[k])))
            return st;
        s->n_series = k + 1;
    }
    return RP_OK;
}

static rp_status rd_center(rd_ctx *r, const yaml_node_t *n, const char *path, rp_source *s)
{
    char kind[RD_SHOW_MAX + 16];
    double xy[2];
    rp_status st;
    if (n->type != YAML_SEQUENCE_NODE)
        return rd_fail(r, n, path, "expected [x, y] (map coordinates), got %s", rd_kind(n, kind));
    size_t count = (size_t)(n->data.sequence.items.top - n->data.sequence.items.start);
    if (count != 2)
        return rd_fail(r, n, path, "expected [x, y] (map coordinates), got a list of %zu items",
                       count);
    for (size_t k = 0; k < 2; k++) {
        char child[RD_PATH_MAX];
        yaml_node_t *item;
        snprintf(child, sizeof child, "%s[%zu]", path, k);
        if ((st = rd_node(r, n->data.sequence.items.start[k], n, child, &item)) != RP_OK)
            return st;
        if ((st = rd_number(r, item, child, &xy[k])) != RP_OK)
            return st;
    }
    s->center_x = xy[0];
    s->center_y = xy[1];
    return RP_OK;
}

static rp_status rd_source_key(rd_ctx *r, int key, const yaml_node_t *kn,
                               const yaml_node_t *v, const char *path, void *obj)
{
    rd_source_state *state = obj;
    rp_source *s = state->src;
    char list[256];
    rp_status st;

    if (!(shape_takes[s->shape] & SBIT(key))) {
        const char *names[N_SOURCE_KEYS];
        int n = 0;
        for (int k = 0; k < N_SOURCE_KEYS; k++)
            if (shape_takes[s->shape] & SBIT(k))
                names[n++] = source_keys[k];
        if (s->shape == RP_SHAPE_RASTER && (key == S_RATE_MM_PER_H || key == S_RATE_M_PER_S))
            return rd_fail(r, kn, path, "does not apply to shape <raster>: its cells give the "
                           "rate in m/s (a raster source takes only discharge_m3_per_s)");
        return rd_fail(r, kn, path, "does not apply to shape <%s> (its keys: %s)",
                       rp_shape_name(s->shape), rd_list(names, n, list, sizeof list));
    }
    if (state->loss && key == S_DISCHARGE)
        return rd_fail(r, kn, path, "a loss takes a rate (rate_mm_per_h or rate_m_per_s) "
                       "taken from standing water, not a discharge");
    if (SBIT(key) & S_INTENSITY) {
        const yaml_node_t *first = state->intensity_key;
        char where[512];
        if (first && first->start_mark.index == RP_JOB_SET_MARK)
            return rd_fail(r, kn, path, "a source has one intensity, and <%s> is already given "
                           "by %s", (const char *)first->data.scalar.value,
                           rd_where(r, first, where, sizeof where));
        if (first)
            return rd_fail(r, kn, path, "a source has one intensity, and <%s> is already given "
                           "at line %zu", (const char *)first->data.scalar.value,
                           first->start_mark.line + 1);
        state->intensity_key = kn;
    }
    switch (key) {
    case S_SHAPE:
        return RP_OK; /* read first, by rd_source */
    case S_RATE_MM_PER_H:
        s->intensity = RP_INTENSITY_RATE;
        return rd_intensity(r, v, path, 3.6e6, s, &s->rate_m_per_s); /* 1 mm/h = 1e-3 m / 3600 s */
    case S_RATE_M_PER_S:
        s->intensity = RP_INTENSITY_RATE;
        return rd_intensity(r, v, path, 1.0, s, &s->rate_m_per_s);
    case S_DISCHARGE:
        s->intensity = RP_INTENSITY_DISCHARGE;
        return rd_intensity(r, v, path, 1.0, s, &s->discharge_m3_per_s);
    case S_INTERPOLATE: {
        int e;
        if ((st = rd_enum(r, v, path, interp_names, 2, &e)) == RP_OK)
            s->interpolate = (rp_interp)e;
        return st;
    }
    case S_CENTER:
        return rd_center(r, v, path, s);
    case S_RADIUS:
        return rd_number_min(r, v, path, 0.0, 0, &s->radius_m);
    case S_INNER:
        return rd_number_min(r, v, path, 0.0, 0, &s->inner_m);
    case S_OUTER:
        return rd_number_min(r, v, path, 0.0, 0, &s->outer_m);
    case S_PATH: {
        const char *name;
        if ((st = rd_string(r, v, path, &name)) != RP_OK)
            return st;
        s->path = rp_job_dataset_in_dir(r->job->job_dir, name);
        return s->path ? RP_OK : rd_oom(r);
    }
    case S_START:
        return rd_duration_min(r, v, path, 0, &s->start_s);
    case S_END:
        return rd_duration_min(r, v, path, 1, &s->end_s);
    }
    return RP_OK;
}

static rp_status rd_source(rd_ctx *r, const yaml_node_t *m, const char *list_name, size_t index,
                           rp_source *s)
{
    char path[48], kind[RD_SHOW_MAX + 16], list[128]; /* "sources[N]" */
    const yaml_node_t *shape_node = NULL;
    unsigned seen;
    rp_status st;
    int shape;

    snprintf(path, sizeof path, "%s[%zu]", list_name, index);
    s->shape = RP_SHAPE_UNIFORM;
    s->intensity = RP_INTENSITY_RATE;
    s->start_s = 0.0;
    s->end_s = INFINITY;
    /* an override's source has no line (0) */
    s->line = m->start_mark.index == RP_JOB_SET_MARK ? 0 : (int)m->start_mark.line + 1;
    s->column = m->start_mark.index == RP_JOB_SET_MARK ? 0 : (int)m->start_mark.column + 1;
    if (m->type != YAML_MAPPING_NODE)
        return rd_fail(r, m, path, "expected a mapping with <shape> and its keys, got %s",
                       rd_kind(m, kind));

    /* The shape decides which other keys belong, so it is read first. */
    for (yaml_node_pair_t *p = m->data.mapping.pairs.start;
         !shape_node && p < m->data.mapping.pairs.top; p++) {
        yaml_node_t *kn, *vn;
        if ((st = rd_node(r, p->key, m, path, &kn)) != RP_OK)
            return st;
        if (kn->type == YAML_SCALAR_NODE && strcmp((const char *)kn->data.scalar.value, "shape") == 0) {
            char child[RD_PATH_MAX];
            snprintf(child, sizeof child, "%s.shape", path);
            if ((st = rd_node(r, p->value, kn, child, &vn)) != RP_OK)
                return st;
            if ((st = rd_enum(r, vn, child, rp_job_shape_names, 4, &shape)) != RP_OK)
                return st;
            s->shape = (rp_shape)shape;
            shape_node = vn;
        }
    }
    if (!shape_node)
        return rd_fail(r, m, path, "missing required key <shape> (one of %s)",
                       rd_list(rp_job_shape_names, 4, list, sizeof list));

    rd_source_state state = {s, NULL, list_name[0] == 'l'};
    if ((st = rd_map(r, m, path, source_keys, N_SOURCE_KEYS, rd_source_key, &state, &seen)) != RP_OK)
        return st;
    unsigned missing = shape_needs[s->shape] & ~seen;
    for (int k = 0; k < N_SOURCE_KEYS; k++)
        if (missing & SBIT(k))
            return rd_fail(r, m, path, "missing required key <%s> for shape <%s>",
                           source_keys[k], rp_shape_name(s->shape));
    if (s->shape != RP_SHAPE_RASTER && !(seen & S_INTENSITY))
        return rd_fail(r, m, path, state.loss ? "missing the intensity: one of <rate_mm_per_h>, "
                       "<rate_m_per_s>" : "missing the intensity: one of <rate_mm_per_h>, "
                       "<rate_m_per_s>, <discharge_m3_per_s>");
    if ((seen & SBIT(S_INTERPOLATE)) && !s->n_series && !s->series_csv)
        return rd_fail(r, m, path, "<interpolate> applies to a hyetograph (an intensity "
                       "given as a list of [time, intensity] or {csv: FILE}), not a constant");
    return RP_OK;
}

/* sources: or losses: (path names which), a list of mappings. */
static rp_status rd_sources(rd_ctx *r, const yaml_node_t *n, const char *path)
{
    char kind[RD_SHOW_MAX + 16];
    rp_job *job = r->job;
    rp_status st;
    int loss = path[0] == 'l';
    rp_source **list = loss ? &job->losses : &job->sources;
    size_t *n_list = loss ? &job->n_losses : &job->n_sources;
    if (rd_is_null(n))
        return RP_OK;
    if (n->type != YAML_SEQUENCE_NODE)
        return rd_fail(r, n, path, "expected a list of %s, got %s", loss ? "losses" : "sources",
                       rd_kind(n, kind));
    size_t count = (size_t)(n->data.sequence.items.top - n->data.sequence.items.start);
    if (count == 0)
        return RP_OK;
    *list = calloc(count, sizeof **list);
    if (!*list)
        return rd_oom(r);
    *n_list = count; /* calloc'ed: rp_job_free may free every path */
    for (size_t k = 0; k < count; k++) {
        char child[RD_PATH_MAX];
        yaml_node_t *item;
        snprintf(child, sizeof child, "%s[%zu]", path, k);
        if ((st = rd_node(r, n->data.sequence.items.start[k], n, child, &item)) != RP_OK)
            return st;
        if ((st = rd_source(r, item, path, k, &(*list)[k])) != RP_OK)
            return st;
    }
    return RP_OK;
}

/* ---- sections ---- */

enum { T_END, T_STEP, T_OUTPUT_EVERY, T_START, N_TIME_KEYS };
static const char *const time_keys[N_TIME_KEYS] = {"end", "step", "output_every", "start"};

/* time.start: an ISO 8601 date and time (job_time.c reads it). */
static rp_status rd_start(rd_ctx *r, const yaml_node_t *v, const char *path, rp_job *job)
{
    char shown[RD_SHOW_MAX + 8];
    const char *s;
    rp_status st = rd_string(r, v, path, &s);
    if (st != RP_OK)
        return st;
    if (rp_job_parse_time(s, &job->time_start_unix) != 0)
        return rd_fail(r, v, path, "<%s> is not an ISO 8601 date and time (e.g. "
                       "2024-06-01T12:00:00Z, 2024-06-01 14:00:00+02:00, 2024-06-01)",
                       rd_show(v, shown));
    free(job->time_start);
    job->time_start = strdup(s);
    return job->time_start ? RP_OK : rd_oom(r);
}

static rp_status rd_time_key(rd_ctx *r, int key, const yaml_node_t *kn,
                             const yaml_node_t *v, const char *path, void *obj)
{
    (void)kn;
    rp_job *job = obj;
    if (key == T_START)
        return rd_start(r, v, path, job);
    double *field[N_TIME_KEYS - 1] = {&job->end_s, &job->step_s, &job->output_every_s};
    return rd_duration_min(r, v, path, 1, field[key]);
}

enum {
    V_METHOD, V_R1, V_R2, V_R3, V_R4, V_THETA, V_OMEGA, V_TOLERANCE, V_MAX_ITERATIONS,
    V_ON_NO_CONVERGENCE, V_FORMULATION, V_FLAT_THRESHOLD, V_CONNECTIVITY, V_ROUTING,
    N_SOLVER_KEYS
};
static const char *const solver_keys[N_SOLVER_KEYS] = {
    "method", "r1", "r2", "r3", "r4", "theta", "omega", "tolerance", "max_iterations",
    "on_no_convergence", "formulation", "flat_threshold_m", "connectivity", "routing"
};

/* Penalties must be positive, theta in (0, 2] and omega in (0, 2), where
 * the multiplier step and over-relaxation can converge at all; the ranges
 * the paper (section V) ran with only warn.  These are the only checks of
 * the solver parameters: the numerics take them as given. */
static rp_status rd_solver_key(rd_ctx *r, int key, const yaml_node_t *kn,
                               const yaml_node_t *v, const char *path, void *obj)
{
    (void)kn;
    rp_solver_opts *o = obj;
    rp_status st;
    int e;
    double *penalty[4] = {&o->r1, &o->r2, &o->r3, &o->r4};
    switch (key) {
    case V_METHOD:
        if ((st = rd_enum(r, v, path, rp_job_method_names, 3, &e)) == RP_OK)
            o->method = (rp_method)e;
        return st;
    case V_R1: case V_R2: case V_R3: case V_R4: {
        double *x = penalty[key - V_R1];
        if ((st = rd_number_min(r, v, path, 0.0, 1, x)) != RP_OK)
            return st;
        return key == V_R4 ? rd_paper_range(r, v, path, *x, 0.05, 0.1)
                           : rd_paper_range(r, v, path, *x, 1.0, 10.0);
    }
    case V_THETA: case V_OMEGA: {
        double *x = key == V_THETA ? &o->theta : &o->omega;
        if ((st = rd_number(r, v, path, x)) != RP_OK)
            return st;
        /* the multiplier step converges for 0 < theta <= 2 (the paper's
         * range, section IV), over-relaxation for 0 < omega < 2 */
        if ((st = rd_require(r, v, path, *x > 0.0 && (key == V_THETA ? *x <= 2.0 : *x < 2.0),
                             key == V_THETA ? "must be in (0, 2]" : "must be in (0, 2)")) != RP_OK)
            return st;
        return key == V_THETA ? rd_paper_range(r, v, path, *x, 0.8, 1.2)
                              : rd_paper_range(r, v, path, *x, 1.2, 1.6);
    }
    case V_TOLERANCE:
        return rd_number_min(r, v, path, 0.0, 1, &o->tolerance);
    case V_FLAT_THRESHOLD:
        return rd_number_min(r, v, path, 0.0, 1, &o->flat_threshold_m);
    case V_MAX_ITERATIONS:
        if ((st = rd_int(r, v, path, &o->max_iterations)) != RP_OK)
            return st;
        return rd_require(r, v, path, o->max_iterations >= 1, "must be >= 1");
    case V_FORMULATION:
        if ((st = rd_enum(r, v, path, rp_job_formulation_names, 4, &e)) == RP_OK)
            o->formulation = e;
        return st;
    case V_ON_NO_CONVERGENCE:
        if ((st = rd_enum(r, v, path, rp_job_on_no_convergence_names, 2, &e)) == RP_OK)
            o->fail_on_no_convergence = e;
        return st;
    case V_CONNECTIVITY:
        if ((st = rd_int(r, v, path, &o->connectivity)) != RP_OK)
            return st;
        return rd_require(r, v, path, o->connectivity == 4 || o->connectivity == 8,
                          "must be 4 or 8");
    case V_ROUTING:
        if ((st = rd_enum(r, v, path, rp_job_routing_names, 2, &e)) == RP_OK)
            o->routing = e;
        return st;
    }
    return RP_OK;
}

enum {
    O_DIR, O_LAKE_THRESHOLD, O_RASTERS, O_FORMAT, O_COMPARE_WITH, O_QUICKLOOKS, O_OVERVIEWS,
    O_FLUX, N_OUTPUT_KEYS
};
static const char *const output_keys[N_OUTPUT_KEYS] = {
    "dir", "lake_threshold_m", "rasters", "format", "compare_with", "quicklooks", "overviews",
    "flux"
};
static const char *const bool_names[2] = {"false", "true"};

static rp_status rd_output_key(rd_ctx *r, int key, const yaml_node_t *kn,
                               const yaml_node_t *v, const char *path, void *obj)
{
    (void)kn;
    rp_job *job = obj;
    const char *s;
    rp_status st;
    switch (key) {
    case O_DIR:
        if ((st = rd_string(r, v, path, &s)) != RP_OK)
            return st;
        job->output_dir = rp_job_path_in_dir(job->job_dir, s);
        return job->output_dir ? RP_OK : rd_oom(r);
    case O_LAKE_THRESHOLD:
        return rd_number_min(r, v, path, 0.0, 0, &job->lake_threshold_m);
    case O_RASTERS:
        return rd_rasters(r, v, path, &job->rasters);
    case O_FORMAT:
        if ((st = rd_string(r, v, path, &s)) != RP_OK)
            return st;
        job->format = strdup(s);
        return job->format ? RP_OK : rd_oom(r);
    case O_FLUX:
        return rd_enum(r, v, path, bool_names, 2, &job->flux);
    case O_QUICKLOOKS:
        return rd_enum(r, v, path, bool_names, 2, &job->quicklooks);
    case O_OVERVIEWS:
        return rd_enum(r, v, path, bool_names, 2, &job->overviews);
    case O_COMPARE_WITH:
        if ((st = rd_string(r, v, path, &s)) != RP_OK)
            return st;
        free(job->compare_with);
        job->compare_with = rp_job_path_in_dir(job->job_dir, s);
        return job->compare_with ? RP_OK : rd_oom(r);
    }
    return RP_OK;
}

/* dem: one name or pattern, or a list of them (job_dem.c expands each). */
static rp_status rd_dems(rd_ctx *r, const yaml_node_t *n, const char *path)
{
    char where[512], kind[RD_SHOW_MAX + 16];
    const char *s;
    rp_status st;
    if (n->type == YAML_SCALAR_NODE) {
        if ((st = rd_string(r, n, path, &s)) != RP_OK)
            return st;
        return rp_job_expand_dem(r->job, s, rd_where(r, n, where, sizeof where), path, r->err);
    }
    if (n->type != YAML_SEQUENCE_NODE)
        return rd_fail(r, n, path, "expected a DEM name, a glob pattern or a list of them, got %s",
                       rd_kind(n, kind));
    if (n->data.sequence.items.top == n->data.sequence.items.start)
        return rd_fail(r, n, path, "the list is empty: name at least one DEM");
    r->job->dem_batch = 1;
    size_t k = 0;
    for (yaml_node_item_t *it = n->data.sequence.items.start;
         it < n->data.sequence.items.top; it++, k++) {
        char child[RD_PATH_MAX];
        yaml_node_t *item;
        snprintf(child, sizeof child, "%s[%zu]", path, k);
        if ((st = rd_node(r, *it, n, child, &item)) != RP_OK)
            return st;
        if ((st = rd_string(r, item, child, &s)) != RP_OK)
            return st;
        if ((st = rp_job_expand_dem(r->job, s, rd_where(r, item, where, sizeof where), child,
                                    r->err)) != RP_OK)
            return st;
    }
    return RP_OK;
}

enum {
    K_DEM, K_BAND, K_MATERIAL, K_REPOSE_ANGLE, K_BOUNDARY, K_NODATA, K_SOURCES, K_TIME,
    K_SOLVER, K_OUTPUT, K_LOSSES, N_ROOT_KEYS
};
static const char *const root_keys[N_ROOT_KEYS] = {
    "dem", "band", "material", "repose_angle_deg", "boundary", "nodata", "sources", "time",
    "solver", "output", "losses"
};

static rp_status rd_root_key(rd_ctx *r, int key, const yaml_node_t *kn,
                             const yaml_node_t *v, const char *path, void *obj)
{
    (void)kn;
    rp_job *job = obj;
    rp_status st;
    int e;
    switch (key) {
    case K_DEM:
        return rd_dems(r, v, path);
    case K_BAND:
        if ((st = rd_int(r, v, path, &job->band)) != RP_OK)
            return st;
        return rd_require(r, v, path, job->band >= 1, "must be >= 1 (bands count from 1)");
    case K_MATERIAL:
        if ((st = rd_enum(r, v, path, rp_job_material_names, 2, &e)) == RP_OK)
            job->material = (rp_material)e;
        return st;
    case K_REPOSE_ANGLE:
        return rd_number(r, v, path, &job->repose_angle_deg); /* ranges: job.c */
    case K_BOUNDARY:
        if ((st = rd_enum(r, v, path, rp_job_boundary_names, 2, &e)) == RP_OK)
            job->boundary = (rp_boundary)e;
        return st;
    case K_NODATA:
        if ((st = rd_enum(r, v, path, rp_job_nodata_names, 2, &e)) == RP_OK)
            job->nodata = (rp_nodata_rule)e;
        return st;
    case K_SOURCES:
    case K_LOSSES:
        return rd_sources(r, v, path);
    case K_TIME:
        return rd_map(r, v, path, time_keys, N_TIME_KEYS, rd_time_key, job, NULL);
    case K_SOLVER:
        return rd_map(r, v, path, solver_keys, N_SOLVER_KEYS, rd_solver_key, &job->solver, NULL);
    case K_OUTPUT:
        return rd_map(r, v, path, output_keys, N_OUTPUT_KEYS, rd_output_key, job, NULL);
    }
    return RP_OK;
}

/* ---- locating keys for rp_job_finish ---- */

/* Follow key_path ("a.b[3].c") from the root; see rp_job_locate_fn. */
static int rd_locate(void *ctx, const char *key_path, char *where, size_t size)
{
    rd_ctx *r = ctx;
    yaml_node_t *n = yaml_document_get_root_node(r->doc);
    const char *p = key_path;
    if (!n) {
        snprintf(where, size, "%s:1:1", r->file);
        return 0;
    }
    for (;;) {
        rd_where(r, n, where, size);
        if (!*p)
            return 1;
        yaml_node_t *next = NULL;
        if (*p == '[') {
            char *end;
            unsigned long k = strtoul(p + 1, &end, 10);
            p = *end == ']' ? end + 1 : end;
            if (n->type == YAML_SEQUENCE_NODE
                && k < (unsigned long)(n->data.sequence.items.top - n->data.sequence.items.start))
                next = yaml_document_get_node(r->doc, n->data.sequence.items.start[k]);
        } else {
            size_t len = strcspn(p, ".[");
            for (yaml_node_pair_t *q = n->type == YAML_MAPPING_NODE ? n->data.mapping.pairs.start : NULL;
                 q && q < n->data.mapping.pairs.top && !next; q++) {
                yaml_node_t *kn = yaml_document_get_node(r->doc, q->key);
                if (kn && kn->type == YAML_SCALAR_NODE && kn->data.scalar.length == len
                    && memcmp(kn->data.scalar.value, p, len) == 0)
                    next = yaml_document_get_node(r->doc, q->value);
            }
            p += len;
        }
        if (*p == '.')
            p++;
        if (!next)
            return 0;
        n = next;
    }
}

/* ---- the file ---- */

static rp_status rd_read_file(const char *path, unsigned char **out, size_t *n_out,
                              rp_error *err)
{
    rp_status st = RP_OK;
    unsigned char *buf = NULL;
    FILE *f = fopen(path, "rb");
    if (!f)
        return rp_fail(err, RP_ERR_INPUT, "cannot open job file <%s>: %s", path, strerror(errno));
    buf = malloc((size_t)RD_MAX_FILE_BYTES + 1);
    if (!buf) {
        st = rp_fail(err, RP_ERR_INTERNAL, "out of memory reading job file <%s>", path);
        goto done;
    }
    /* read one byte past the limit, so a longer file is noticed without
     * trusting stat (a pipe or /dev/zero has no size) */
    size_t n = fread(buf, 1, (size_t)RD_MAX_FILE_BYTES + 1, f);
    if (ferror(f)) {
        st = rp_fail(err, RP_ERR_INPUT, "cannot read job file <%s>: %s", path, strerror(errno));
        goto done;
    }
    if (n > (size_t)RD_MAX_FILE_BYTES) {
        st = rp_fail(err, RP_ERR_JOB, "%s: the job file is larger than 16 MiB; refusing it", path);
        goto done;
    }
    *out = buf;
    *n_out = n;
    buf = NULL;
done:
    free(buf);
    if (fclose(f) != 0 && st == RP_OK) {
        free(*out);
        *out = NULL;
        st = rp_fail(err, RP_ERR_INPUT, "cannot close job file <%s>: %s", path, strerror(errno));
    }
    return st;
}

/* "FILE:LINE:COL", or for an override's value "--set k=v (value, line
 * L, column C)" with the line only when the value has several. */
static const char *rd_at(const char *name, int is_set, yaml_mark_t m, size_t n, char *buf,
                         size_t size)
{
    size_t line0 = m.line, col0 = m.column;
    if (!is_set)
        snprintf(buf, size, "%s:%zu:%zu", name, line0 + 1, col0 + 1);
    else if (m.index >= n)
        snprintf(buf, size, "%s (at the end of the value)", name);
    else if (line0 > 0)
        snprintf(buf, size, "%s (value, line %zu, column %zu)", name, line0 + 1, col0 + 1);
    else
        snprintf(buf, size, "%s (value, column %zu)", name, col0 + 1);
    return buf;
}

/* libyaml's complaint, located.  Reader errors (bad encoding, control
 * bytes) carry a byte offset instead of a mark. */
rp_status rp_job_yaml_syntax_error(const char *file, int is_set, const yaml_parser_t *p,
                                   const unsigned char *text, size_t n, rp_error *err)
{
    char at[512];
    const char *problem = p->problem ? p->problem : "unreadable text";
    if (p->error == YAML_MEMORY_ERROR)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory while parsing <%s>", file);
    if (p->error == YAML_READER_ERROR) {
        yaml_mark_t m = {p->problem_offset, 0, 0};
        for (size_t k = 0; k < p->problem_offset && k < n; k++) {
            if (text[k] == '\n')
                m.line++, m.column = 0;
            else
                m.column++;
        }
        rd_at(file, is_set, m, n, at, sizeof at);
        if (p->problem_value >= 0)
            return rp_fail(err, RP_ERR_JOB, "%s: YAML syntax error: %s (#%X)", at, problem,
                           (unsigned)p->problem_value);
        return rp_fail(err, RP_ERR_JOB, "%s: YAML syntax error: %s", at, problem);
    }
    rd_at(file, is_set, p->problem_mark, n, at, sizeof at);
    if (p->context)
        return rp_fail(err, RP_ERR_JOB, "%s: YAML syntax error: %s (%s at line %zu)", at,
                       problem, p->context, p->context_mark.line + 1);
    return rp_fail(err, RP_ERR_JOB, "%s: YAML syntax error: %s", at, problem);
}

/* One pass over the event stream, before anything is built: syntax,
 * one document, and the limits on nesting, nodes and anchors. */
rp_status rp_job_yaml_prescan(const char *file, int is_set, const unsigned char *text,
                              size_t n, rp_error *err)
{
    char at[512];
    yaml_parser_t p;
    long nodes = 0, anchors = 0;
    int depth = 0, docs = 0, done = 0;
    rp_status st = RP_OK;

    if (!yaml_parser_initialize(&p))
        return rp_fail(err, RP_ERR_INTERNAL, "cannot start the YAML parser for <%s>", file);
    yaml_parser_set_input_string(&p, text, n);
    while (st == RP_OK && !done) {
        yaml_event_t ev;
        const yaml_char_t *anchor = NULL;
        if (!yaml_parser_parse(&p, &ev)) {
            st = rp_job_yaml_syntax_error(file, is_set, &p, text, n, err);
            break;
        }
        switch (ev.type) {
        case YAML_STREAM_END_EVENT:
            done = 1;
            break;
        case YAML_DOCUMENT_START_EVENT:
            docs++;
            break;
        case YAML_MAPPING_START_EVENT:
            anchor = ev.data.mapping_start.anchor;
            depth++, nodes++;
            break;
        case YAML_SEQUENCE_START_EVENT:
            anchor = ev.data.sequence_start.anchor;
            depth++, nodes++;
            break;
        case YAML_MAPPING_END_EVENT:
        case YAML_SEQUENCE_END_EVENT:
            depth--;
            break;
        case YAML_SCALAR_EVENT:
            anchor = ev.data.scalar.anchor;
            nodes++;
            break;
        case YAML_ALIAS_EVENT:
            nodes++;
            break;
        default:
            break;
        }
        if (anchor)
            anchors++;
        rd_at(file, is_set, ev.start_mark, n, at, sizeof at);
        if (docs > 1)
            st = rp_fail(err, RP_ERR_JOB, "%s: a job file holds one YAML document, and a second "
                         "one starts here", at);
        else if (depth > RD_MAX_DEPTH)
            st = rp_fail(err, RP_ERR_JOB, "%s: nested deeper than %d levels; refusing the file",
                         at, RD_MAX_DEPTH);
        else if (nodes > RD_MAX_NODES)
            st = rp_fail(err, RP_ERR_JOB, "%s: more than %d YAML nodes; refusing the file", at,
                         RD_MAX_NODES);
        else if (anchors > RD_MAX_ANCHORS)
            st = rp_fail(err, RP_ERR_JOB, "%s: more than %d anchors; refusing the file", at,
                         RD_MAX_ANCHORS);
        yaml_event_delete(&ev);
    }
    yaml_parser_delete(&p);
    return st;
}

/* job_path as given; job_dir its folder, made absolute so that resolved
 * paths stay right from any working directory (and rp_job_to_yaml's text
 * reads back the same wherever it is saved). */
static rp_status rd_job_paths(rp_job *job, const char *path, rp_error *err)
{
    const char *slash = strrchr(path, '/');
    char *dir = !slash ? strdup(".")
              : strndup(path, slash == path ? 1 : (size_t)(slash - path));
    job->job_path = strdup(path);
    if (!dir || !job->job_path) {
        free(dir);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory reading <%s>", path);
    }
    char *abs = realpath(dir, NULL);
    if (abs) { /* else keep the relative folder: still right from here */
        free(dir);
        dir = abs;
    }
    job->job_dir = dir;
    return RP_OK;
}

static rp_status rd_document(rd_ctx *r)
{
    char shown[RD_SHOW_MAX + 8];
    yaml_node_t *root = yaml_document_get_root_node(r->doc);
    if (!root || rd_is_null(root))
        return rp_fail(r->err, RP_ERR_JOB, "%s:1:1: the job file is empty: expected a mapping "
                       "with at least <dem> and <time>", r->file);
    if (root->type == YAML_SEQUENCE_NODE)
        return rd_fail(r, root, "", "the job file is a list; expected a mapping of keys "
                       "(dem: ..., time: ...)");
    if (root->type == YAML_SCALAR_NODE)
        return rd_fail(r, root, "", "the job file is the single value <%s>; expected a mapping "
                       "of keys (dem: ..., time: ...)", rd_show(root, shown));
    return rd_map(r, root, "", root_keys, N_ROOT_KEYS, rd_root_key, r->job, NULL);
}

rp_status rp_job_load_buffer(const char *text, size_t n, const char *path,
                             const char *const *sets, size_t n_sets, rp_job *job,
                             rp_error *err)
{
    yaml_parser_t parser;
    yaml_document_t doc;
    int parser_live = 0, doc_live = 0;
    rd_ctx r = {path, &doc, job, err, 0, sets, n_sets};
    const unsigned char *bytes = (const unsigned char *)text;
    rp_status st;

    rp_job_defaults(job);
    if (n > (size_t)RD_MAX_FILE_BYTES) {
        st = rp_fail(err, RP_ERR_JOB, "%s: the job file is larger than 16 MiB; refusing it", path);
        goto done;
    }
    if ((st = rd_job_paths(job, path, err)) != RP_OK)
        goto done;
    if ((st = rp_job_yaml_prescan(path, 0, bytes, n, err)) != RP_OK)
        goto done;
    if (!yaml_parser_initialize(&parser)) {
        st = rp_fail(err, RP_ERR_INTERNAL, "cannot start the YAML parser for <%s>", path);
        goto done;
    }
    parser_live = 1;
    yaml_parser_set_input_string(&parser, bytes, n);
    if (!yaml_parser_load(&parser, &doc)) { /* libyaml frees a partial document */
        st = rp_job_yaml_syntax_error(path, 0, &parser, bytes, n, err);
        goto done;
    }
    doc_live = 1;
    if ((st = rp_job_set_apply(&doc, sets, n_sets, err)) != RP_OK)
        goto done;
    if ((st = rd_document(&r)) != RP_OK)
        goto done;
    st = rp_job_finish_located(job, rd_locate, &r, err);
done:
    if (doc_live)
        yaml_document_delete(&doc);
    if (parser_live)
        yaml_parser_delete(&parser);
    if (st != RP_OK)
        rp_job_free(job);
    return st;
}

rp_status rp_job_load_ex(const char *path, const char *const *sets, size_t n_sets,
                         rp_job *job, rp_error *err)
{
    unsigned char *text = NULL;
    size_t n = 0;
    rp_job_defaults(job);
    rp_status st = rd_read_file(path, &text, &n, err);
    if (st == RP_OK)
        st = rp_job_load_buffer((const char *)text, n, path, sets, n_sets, job, err);
    free(text);
    return st;
}

rp_status rp_job_load(const char *path, rp_job *job, rp_error *err)
{
    return rp_job_load_ex(path, NULL, 0, job, err);
}
