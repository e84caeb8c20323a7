/* yaml_read.c - typed reading of a libyaml document, for the job reader;
 * see yaml_read.h.  Hostile files: every node visited is counted, so
 * aliases used over and over run out of budget instead of out of memory;
 * numbers are read by one grammar that YAML's schemas and strtod agree on
 * (no hex, no words, no octal look-alikes, no denormals). */
#include "yaml_read.h"

#include <errno.h>
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- messages ---- */

/* Where node came from: "FILE:LINE:COL", or the override that put it
 * there ("--set solver.r2=8"). */
const char *rd_where(const rd_ctx *r, const yaml_node_t *node, char *buf, size_t size)
{
    if (node->start_mark.index == RP_JOB_SET_MARK && node->start_mark.line < r->n_sets)
        rp_job_set_show(r->sets[node->start_mark.line], buf, size);
    else
        snprintf(buf, size, "%s:%zu:%zu", r->file, node->start_mark.line + 1,
                 node->start_mark.column + 1);
    return buf;
}

rp_status rd_fail(rd_ctx *r, const yaml_node_t *node, const char *path,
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
const char *rd_show_text(const char *s, size_t len, char buf[RD_SHOW_MAX + 8])
{
    size_t n = len < RD_SHOW_MAX ? len : RD_SHOW_MAX;
    for (size_t k = 0; k < n; k++) {
        unsigned char c = (unsigned char)s[k];
        buf[k] = c < 0x20 || c == 0x7f ? '?' : (char)c;
    }
    strcpy(buf + n, len > n ? "..." : "");
    return buf;
}

const char *rd_show(const yaml_node_t *n, char buf[RD_SHOW_MAX + 8])
{
    return rd_show_text((const char *)n->data.scalar.value, n->data.scalar.length, buf);
}

/* YAML's null: an empty plain scalar, ~ or null.  A section given as null
 * ("solver:" with every key commented out) counts as empty. */
int rd_is_null(const yaml_node_t *n)
{
    if (n->type != YAML_SCALAR_NODE || n->data.scalar.style != YAML_PLAIN_SCALAR_STYLE)
        return 0;
    const char *s = (const char *)n->data.scalar.value;
    return n->data.scalar.length == 0 || strcmp(s, "~") == 0 || strcmp(s, "null") == 0
        || strcmp(s, "Null") == 0 || strcmp(s, "NULL") == 0;
}

/* What a node is, for "expected X, got Y". */
const char *rd_kind(const yaml_node_t *n, char buf[RD_SHOW_MAX + 16])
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
const char *rd_list(const char *const *names, int n, char *buf, size_t size)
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
size_t rd_levenshtein(const char *a, size_t na, const char *b)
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
const char *rd_suggest(const char *s, size_t len, const char *const *names, int n)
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

rp_status rd_node(rd_ctx *r, int id, const yaml_node_t *from, const char *path,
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
rp_status rd_scalar(rd_ctx *r, const yaml_node_t *n, const char *path,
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

/* A scalar that an explicit tag says is a string (!!str 5): not a number,
 * however it reads.  libyaml's document gives every untagged scalar the
 * str tag too, so the explicit ones are found in the event stream
 * (rd_str_tags) and looked up by their position in the file. */
int rd_tagged_string(const rd_ctx *r, const yaml_node_t *n)
{
    size_t lo = 0, hi = r->n_str_tags, at = n->start_mark.index;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (r->str_tags[mid] < at)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo < r->n_str_tags && r->str_tags[lo] == at;
}

/* YAML 1.1's spellings of infinity and not-a-number. */
int rd_is_nonfinite_word(const char *s)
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
size_t rd_decimal_prefix(const char *s, size_t len, int *octal_like)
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
rp_status rd_decimal(rd_ctx *r, const yaml_node_t *node, const char *path,
                            const char *s, size_t n, double *out)
{
    char shown[RD_SHOW_MAX + 8];
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    int range = errno == ERANGE;
    /* strtod must stop exactly where the grammar did: anything else means
     * a locale with another decimal point, or a form the grammar refused. */
    if (end != s + n)
        return rd_fail(r, node, path, "expected a number, got <%s>", rd_show(node, shown));
    if (!isfinite(v))
        return rd_fail(r, node, path, "<%s> must be finite", rd_show(node, shown));
    /* below DBL_MIN a double loses digits, and past its denormals it is 0:
     * 1e-320 would silently become another number, 1e-400 nothing */
    if ((v != 0.0 && fabs(v) < DBL_MIN) || (v == 0.0 && range))
        return rd_fail(r, node, path, "<%s> is too small for a double (below %g, it would "
                       "lose its digits or become 0): write 0 or a larger number",
                       rd_show(node, shown), DBL_MIN);
    *out = v;
    return RP_OK;
}

rp_status rd_number(rd_ctx *r, const yaml_node_t *n, const char *path, double *out)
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
    if (rd_tagged_string(r, n))
        return rd_fail(r, n, path, "expected a number, got <%s> tagged as a string (!!str); "
                       "write the number without the tag", rd_show(n, shown));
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

rp_status rd_int(rd_ctx *r, const yaml_node_t *n, const char *path, int *out)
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
rp_status rd_duration(rd_ctx *r, const yaml_node_t *n, const char *path, double *out)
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
    if (rd_tagged_string(r, n))
        return rd_fail(r, n, path, "expected a duration, got <%s> tagged as a string (!!str); "
                       "write it without the tag", rd_show(n, shown));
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
rp_status rd_string(rd_ctx *r, const yaml_node_t *n, const char *path, const char **out)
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
rp_status rd_enum(rd_ctx *r, const yaml_node_t *n, const char *path,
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
rp_status rd_require(rd_ctx *r, const yaml_node_t *n, const char *path, int ok,
                            const char *rule)
{
    char shown[RD_SHOW_MAX + 8];
    if (ok)
        return RP_OK;
    return rd_fail(r, n, path, "%s, got <%s>", rule, rd_show(n, shown));
}

rp_status rd_number_min(rd_ctx *r, const yaml_node_t *n, const char *path,
                               double min, int strict, double *out)
{
    char rule[64];
    rp_status st = rd_number(r, n, path, out);
    if (st != RP_OK)
        return st;
    snprintf(rule, sizeof rule, "must be %s %g", strict ? ">" : ">=", min);
    return rd_require(r, n, path, strict ? *out > min : *out >= min, rule);
}

rp_status rd_duration_min(rd_ctx *r, const yaml_node_t *n, const char *path,
                                 int strict, double *out)
{
    rp_status st = rd_duration(r, n, path, out);
    if (st != RP_OK)
        return st;
    return rd_require(r, n, path, strict ? *out > 0.0 : *out >= 0.0,
                      strict ? "must be a duration > 0" : "must be a duration >= 0");
}

/* Allowed but outside what the paper tested: a located warning. */
rp_status rd_paper_range(rd_ctx *r, const yaml_node_t *n, const char *path,
                                double v, double lo, double hi)
{
    char shown[RD_SHOW_MAX + 8], where[512];
    if (v >= lo && v <= hi)
        return RP_OK;
    return rp_job_warn(r->job, r->err, "%s: %s = %s is outside the paper's range [%g, %g]",
                       rd_where(r, n, where, sizeof where), path, rd_show(n, shown), lo, hi);
}

rp_status rd_oom(rd_ctx *r)
{
    return rp_fail(r->err, RP_ERR_INTERNAL, "%s: out of memory while reading the job", r->file);
}

/* ---- mappings and lists ---- */

/* Walk a mapping whose keys must come from keys[] (at most 32), each at
 * most once, calling fn for each.  A null node is an empty mapping.
 * *seen_out (may be NULL) gets the bit set of the keys given. */
rp_status rd_map(rd_ctx *r, const yaml_node_t *map, const char *path,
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
        if (k == n_keys && len == 2 && !memcmp(name, "<<", 2))
            return rd_fail(r, kn, path, "the YAML merge key (<<) is not supported: write the "
                           "keys out (an anchor and alias of a whole value, &a and *a, do work)");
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

/* ---- the file ---- */

rp_status rd_read_file(const char *path, unsigned char **out, size_t *n_out,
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
const char *rd_at(const char *name, int is_set, yaml_mark_t m, size_t n, char *buf,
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

/* The positions of the scalars with an explicit str tag (events come in
 * file order, so the list is sorted). */
rp_status rd_str_tags(rd_ctx *r, const unsigned char *text, size_t n)
{
    yaml_parser_t p;
    size_t cap = 0;
    if (!yaml_parser_initialize(&p))
        return rd_oom(r);
    yaml_parser_set_input_string(&p, text, n);
    rp_status st = RP_OK;
    for (int done = 0; !done && st == RP_OK;) {
        yaml_event_t ev;
        if (!yaml_parser_parse(&p, &ev))
            break; /* the prescan has said why */
        done = ev.type == YAML_STREAM_END_EVENT;
        if (ev.type == YAML_SCALAR_EVENT && ev.data.scalar.tag && !ev.data.scalar.plain_implicit &&
            !strcmp((const char *)ev.data.scalar.tag, YAML_STR_TAG)) {
            if (r->n_str_tags == cap) {
                size_t *grown = realloc(r->str_tags, (cap = cap ? 2 * cap : 8) * sizeof *grown);
                if (!grown)
                    st = rd_oom(r);
                else
                    r->str_tags = grown;
            }
            if (st == RP_OK)
                r->str_tags[r->n_str_tags++] = ev.start_mark.index;
        }
        yaml_event_delete(&ev);
    }
    yaml_parser_delete(&p);
    return st;
}

