/* job_set.c - `--set key.path=value`: command-line overrides applied to
 * the job's YAML document after it is parsed and before it is read, so
 * that an override goes through exactly the checks, defaults and messages
 * of a value written in the file (rp_job_load_ex in job.h).
 *
 * The value is parsed as a YAML document of its own, with the same limits
 * as a job file, and its nodes are copied into the job's document with a
 * mark (RP_JOB_SET_MARK) that tells the reader to name the override, not a
 * line of the file, in any message about them.  The key path is followed
 * from the root; each mapping or list on the way is copied before it is
 * changed, because libyaml's loader shares one node among an anchor and
 * its aliases: changing `sources[0]` in place would change `*s` too.
 * Missing keys and sections are added, and a list may grow by one item
 * (sources[N] with N items).  The nodes replaced stay in the document,
 * unreachable: the reader walks from the root, and yaml_document_delete
 * frees them with the rest.
 */
#include "job_yaml_internal.h"

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* An override's value is a scalar or a short flow list; 64 KiB is room
 * for a list of a thousand tile names. */
#define SET_MAX_VALUE_BYTES (64L * 1024L)
#define SET_MAX_SEGMENTS 16

typedef struct {
    int is_index;
    const char *name; /* a key: name[0..len) */
    size_t len;
    size_t index;     /* a list item */
} set_seg;

void rp_job_set_show(const char *set, char *buf, size_t size)
{
    const size_t max = 120;
    size_t n = strlen(set), k = 0;
    int cut = n > max;
    if (cut)
        n = max;
    int w = snprintf(buf, size, "--set ");
    size_t used = w > 0 ? (size_t)w : 0;
    for (; k < n && used + 1 < size; k++, used++) {
        unsigned char c = (unsigned char)set[k];
        buf[used] = c < 0x20 || c == 0x7f ? '?' : (char)c;
    }
    if (used < size)
        buf[used] = '\0';
    if (cut && used + 4 < size)
        strcpy(buf + used, "...");
}

static rp_status set_fail(const char *set, rp_status code, rp_error *err, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));
static rp_status set_fail(const char *set, rp_status code, rp_error *err, const char *fmt, ...)
{
    char shown[160], body[RP_ERROR_MSG_MAX];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(body, sizeof body, fmt, ap);
    va_end(ap);
    rp_job_set_show(set, shown, sizeof shown);
    return rp_fail(err, code, "%s: %s", shown, body);
}

/* key.path: name ( [N] )* ( . name ( [N] )* )*, names of letters, digits,
 * '_' and '-'. */
static rp_status parse_path(const char *set, const char *p, size_t len, set_seg *segs,
                            size_t *n_segs, rp_error *err)
{
    const char *end = p + len;
    size_t n = 0;
    if (len == 0)
        return set_fail(set, RP_ERR_USAGE, err, "expected KEY=VALUE, with a key before the '='");
    while (p < end) {
        const char *name = p;
        while (p < end && (*p == '_' || *p == '-' || (*p >= 'a' && *p <= 'z')
                           || (*p >= 'A' && *p <= 'Z') || (*p >= '0' && *p <= '9')))
            p++;
        if (p == name)
            return set_fail(set, RP_ERR_USAGE, err, "bad key path <%.*s>: expected a key name at "
                            "character %zu (keys are joined by '.', list items written [N])",
                            (int)len, end - len, (size_t)(name - (end - len)) + 1);
        if (n == SET_MAX_SEGMENTS)
            return set_fail(set, RP_ERR_USAGE, err, "key path longer than %d parts",
                            SET_MAX_SEGMENTS);
        segs[n++] = (set_seg){0, name, (size_t)(p - name), 0};
        while (p < end && *p == '[') {
            const char *digits = ++p;
            size_t v = 0;
            while (p < end && *p >= '0' && *p <= '9' && v < 1000000000)
                v = 10 * v + (size_t)(*p++ - '0');
            if (p == digits || p >= end || *p != ']')
                return set_fail(set, RP_ERR_USAGE, err, "bad key path <%.*s>: a list item is "
                                "written [N] with N counting from 0", (int)len, end - len);
            p++;
            if (n == SET_MAX_SEGMENTS)
                return set_fail(set, RP_ERR_USAGE, err, "key path longer than %d parts",
                                SET_MAX_SEGMENTS);
            segs[n++] = (set_seg){1, NULL, 0, v};
        }
        if (p < end) {
            if (*p != '.' || p + 1 == end)
                return set_fail(set, RP_ERR_USAGE, err, "bad key path <%.*s>: expected '.' or "
                                "'[' after <%.*s>", (int)len, end - len,
                                (int)(p - (end - len)), end - len);
            p++;
        }
    }
    *n_segs = n;
    return RP_OK;
}

/* The key path up to and including segment last, for messages. */
static const char *path_text(const set_seg *segs, size_t last, char *buf, size_t size)
{
    if (last >= SET_MAX_SEGMENTS)
        last = 0;
    size_t used = 0;
    buf[0] = '\0';
    for (size_t k = 0; k <= last && used < size; k++) {
        int w = segs[k].is_index ? snprintf(buf + used, size - used, "[%zu]", segs[k].index)
                                 : snprintf(buf + used, size - used, "%s%.*s", k ? "." : "",
                                            (int)segs[k].len, segs[k].name);
        if (w < 0)
            break;
        used += (size_t)w;
    }
    return buf;
}

/* ---- nodes ---- */

static void mark_node(yaml_document_t *doc, int id, size_t k)
{
    yaml_node_t *n = yaml_document_get_node(doc, id);
    n->start_mark.index = RP_JOB_SET_MARK;
    n->start_mark.line = k;
    n->start_mark.column = 0;
    n->end_mark = n->start_mark;
}

/* Copy node sid of src into dst, each node once (memo[sid - 1] holds its
 * copy), so that aliases stay shared and a value that holds itself stays
 * finite.  Returns the new id, 0 when out of memory.  Depth is bounded by
 * the pre-pass. */
static int copy_node(yaml_document_t *dst, yaml_document_t *src, int sid, int *memo, size_t k)
{
    if (memo[sid - 1])
        return memo[sid - 1];
    const yaml_node_t *s = yaml_document_get_node(src, sid);
    int id = 0;
    if (!s)
        return 0;
    switch (s->type) {
    case YAML_SCALAR_NODE:
        id = yaml_document_add_scalar(dst, s->tag, s->data.scalar.value,
                                      (int)s->data.scalar.length, s->data.scalar.style);
        if (id)
            mark_node(dst, id, k);
        memo[sid - 1] = id;
        return id;
    case YAML_SEQUENCE_NODE:
        id = yaml_document_add_sequence(dst, s->tag, s->data.sequence.style);
        if (!id)
            return 0;
        mark_node(dst, id, k);
        memo[sid - 1] = id;
        for (yaml_node_item_t *it = s->data.sequence.items.start;
             it < s->data.sequence.items.top; it++) {
            int c = copy_node(dst, src, *it, memo, k);
            if (!c || !yaml_document_append_sequence_item(dst, id, c))
                return 0;
        }
        return id;
    case YAML_MAPPING_NODE:
        id = yaml_document_add_mapping(dst, s->tag, s->data.mapping.style);
        if (!id)
            return 0;
        mark_node(dst, id, k);
        memo[sid - 1] = id;
        for (yaml_node_pair_t *p = s->data.mapping.pairs.start; p < s->data.mapping.pairs.top;
             p++) {
            int ck = copy_node(dst, src, p->key, memo, k);
            int cv = ck ? copy_node(dst, src, p->value, memo, k) : 0;
            if (!cv || !yaml_document_append_mapping_pair(dst, id, ck, cv))
                return 0;
        }
        return id;
    default:
        return 0;
    }
}

/* A shallow copy of mapping or list id (same children, same marks), so
 * that changing it leaves the original, which aliases may share, alone.
 * 0 when out of memory. */
static int clone_container(yaml_document_t *doc, int id)
{
    yaml_node_t *n = yaml_document_get_node(doc, id);
    yaml_mark_t start = n->start_mark, end = n->end_mark;
    yaml_node_type_t type = n->type;
    int copy = type == YAML_MAPPING_NODE
                   ? yaml_document_add_mapping(doc, n->tag, n->data.mapping.style)
                   : yaml_document_add_sequence(doc, n->tag, n->data.sequence.style);
    if (!copy)
        return 0;
    /* adding may have moved the node array: fetch again each time */
    for (size_t k = 0;; k++) {
        n = yaml_document_get_node(doc, id);
        if (type == YAML_MAPPING_NODE) {
            if (k >= (size_t)(n->data.mapping.pairs.top - n->data.mapping.pairs.start))
                break;
            yaml_node_pair_t p = n->data.mapping.pairs.start[k];
            if (!yaml_document_append_mapping_pair(doc, copy, p.key, p.value))
                return 0;
        } else {
            if (k >= (size_t)(n->data.sequence.items.top - n->data.sequence.items.start))
                break;
            if (!yaml_document_append_sequence_item(doc, copy, n->data.sequence.items.start[k]))
                return 0;
        }
    }
    n = yaml_document_get_node(doc, copy);
    n->start_mark = start;
    n->end_mark = end;
    return copy;
}

static int is_null_scalar(const yaml_node_t *n)
{
    if (n->type != YAML_SCALAR_NODE || n->data.scalar.style != YAML_PLAIN_SCALAR_STYLE)
        return 0;
    const char *s = (const char *)n->data.scalar.value;
    return n->data.scalar.length == 0 || strcmp(s, "~") == 0 || strcmp(s, "null") == 0
        || strcmp(s, "Null") == 0 || strcmp(s, "NULL") == 0;
}

/* ---- one override ---- */

/* The value of an override as a node of doc (0 when out of memory). */
static rp_status set_value(yaml_document_t *doc, const char *set, const char *value, size_t k,
                           int *out, rp_error *err)
{
    char shown[160];
    size_t n = strlen(value);
    yaml_parser_t parser;
    yaml_document_t vdoc;
    rp_status st;
    *out = 0;
    rp_job_set_show(set, shown, sizeof shown);
    if ((long)n > SET_MAX_VALUE_BYTES)
        return set_fail(set, RP_ERR_JOB, err, "a value of %zu bytes is longer than the limit of "
                        "%ld", n, SET_MAX_VALUE_BYTES);
    if ((st = rp_job_yaml_prescan(shown, 1, (const unsigned char *)value, n, err)) != RP_OK) {
        if (value[0] == '*' || value[0] == '&') {
            char msg[RP_ERROR_MSG_MAX];
            snprintf(msg, sizeof msg, "%s", err->msg);
            rp_fail(err, st, "%s (a value that starts with '%c' is YAML syntax: quote it, as in "
                    "--set 'dem=\"*.tif\"')", msg, value[0]);
        }
        return st;
    }
    if (!yaml_parser_initialize(&parser))
        return rp_fail(err, RP_ERR_INTERNAL, "%s: cannot start the YAML parser", shown);
    yaml_parser_set_input_string(&parser, (const unsigned char *)value, n);
    if (!yaml_parser_load(&parser, &vdoc)) {
        st = rp_job_yaml_syntax_error(shown, 1, &parser, (const unsigned char *)value, n, err);
        yaml_parser_delete(&parser);
        return st;
    }
    yaml_parser_delete(&parser);

    size_t count = (size_t)(vdoc.nodes.top - vdoc.nodes.start);
    if (count == 0) { /* "key=" : an empty value, YAML's null */
        *out = yaml_document_add_scalar(doc, NULL, (yaml_char_t *)"", 0, YAML_PLAIN_SCALAR_STYLE);
        if (*out)
            mark_node(doc, *out, k);
    } else {
        int *memo = calloc(count, sizeof *memo);
        if (memo)
            *out = copy_node(doc, &vdoc, 1, memo, k);
        free(memo);
    }
    yaml_document_delete(&vdoc);
    if (!*out)
        return rp_fail(err, RP_ERR_INTERNAL, "%s: out of memory", shown);
    return RP_OK;
}

/* Where a child hangs: the value of pair `pos` of a mapping, or item
 * `pos` of a list; pos past the end means "append". */
typedef struct {
    int parent;
    size_t pos;
} set_slot;

static int slot_get(yaml_document_t *doc, set_slot s)
{
    yaml_node_t *p = yaml_document_get_node(doc, s.parent);
    if (p->type == YAML_MAPPING_NODE)
        return s.pos < (size_t)(p->data.mapping.pairs.top - p->data.mapping.pairs.start)
                   ? p->data.mapping.pairs.start[s.pos].value : 0;
    return s.pos < (size_t)(p->data.sequence.items.top - p->data.sequence.items.start)
               ? p->data.sequence.items.start[s.pos] : 0;
}

/* Put child into the slot; a new key is created (marked) when the slot of
 * a mapping is past its end.  0 when out of memory. */
static int slot_put(yaml_document_t *doc, set_slot s, const set_seg *seg, int child, size_t k)
{
    yaml_node_t *p = yaml_document_get_node(doc, s.parent);
    if (p->type == YAML_MAPPING_NODE) {
        if (s.pos < (size_t)(p->data.mapping.pairs.top - p->data.mapping.pairs.start)) {
            p->data.mapping.pairs.start[s.pos].value = child;
            return 1;
        }
        int key = yaml_document_add_scalar(doc, NULL, (yaml_char_t *)seg->name, (int)seg->len,
                                           YAML_PLAIN_SCALAR_STYLE);
        if (!key)
            return 0;
        mark_node(doc, key, k);
        return yaml_document_append_mapping_pair(doc, s.parent, key, child);
    }
    if (s.pos < (size_t)(p->data.sequence.items.top - p->data.sequence.items.start)) {
        p->data.sequence.items.start[s.pos] = child;
        return 1;
    }
    return yaml_document_append_sequence_item(doc, s.parent, child);
}

static rp_status apply_one(yaml_document_t *doc, const char *set, size_t k, rp_error *err)
{
    set_seg segs[SET_MAX_SEGMENTS];
    size_t n_segs = 0;
    char where[512];
    rp_status st;
    const char *eq = strchr(set, '=');
    if (!eq)
        return set_fail(set, RP_ERR_USAGE, err, "expected KEY=VALUE (e.g. --set solver.r2=8)");
    if ((st = parse_path(set, set, (size_t)(eq - set), segs, &n_segs, err)) != RP_OK)
        return st;

    yaml_node_t *root = yaml_document_get_root_node(doc);
    if (!root) {
        int id = yaml_document_add_mapping(doc, NULL, YAML_BLOCK_MAPPING_STYLE);
        if (!id)
            return rp_fail(err, RP_ERR_INTERNAL, "out of memory applying --set");
        mark_node(doc, id, k);
        root = yaml_document_get_root_node(doc);
    }
    if (root->type != YAML_MAPPING_NODE)
        return RP_OK; /* the reader refuses a document that is not a mapping */
    if (segs[0].is_index)
        return set_fail(set, RP_ERR_USAGE, err, "a key path starts with a key name");

    int cur = 1; /* the root mapping, changed in place */
    for (size_t t = 0; t < n_segs; t++) {
        const set_seg *sg = &segs[t];
        yaml_node_t *c = yaml_document_get_node(doc, cur);
        set_slot slot = {cur, 0};
        if (!sg->is_index) {
            if (c->type != YAML_MAPPING_NODE)
                return set_fail(set, RP_ERR_JOB, err, "<%s> is a list: name one of its items as "
                                "%s[N]", path_text(segs, t - 1, where, sizeof where), where);
            size_t np = (size_t)(c->data.mapping.pairs.top - c->data.mapping.pairs.start);
            slot.pos = np;
            for (size_t p = 0; p < np; p++) {
                yaml_node_t *key = yaml_document_get_node(doc, c->data.mapping.pairs.start[p].key);
                if (key && key->type == YAML_SCALAR_NODE && key->data.scalar.length == sg->len
                    && memcmp(key->data.scalar.value, sg->name, sg->len) == 0) {
                    slot.pos = p;
                    break;
                }
            }
        } else {
            if (c->type != YAML_SEQUENCE_NODE)
                return set_fail(set, RP_ERR_JOB, err, "<%s> is not a list, so it has no item [%zu]",
                                path_text(segs, t - 1, where, sizeof where), sg->index);
            size_t ni = (size_t)(c->data.sequence.items.top - c->data.sequence.items.start);
            if (sg->index > ni)
                return set_fail(set, RP_ERR_JOB, err, "<%s> has %zu item%s: [%zu] is neither one "
                                "of them nor the next", path_text(segs, t - 1, where, sizeof where),
                                ni, ni == 1 ? "" : "s", sg->index);
            slot.pos = sg->index;
        }

        int child = slot_get(doc, slot), next;
        if (t + 1 == n_segs) {
            if ((st = set_value(doc, set, eq + 1, k, &next, err)) != RP_OK)
                return st;
        } else {
            yaml_node_type_t want = segs[t + 1].is_index ? YAML_SEQUENCE_NODE : YAML_MAPPING_NODE;
            yaml_node_t *ch = child ? yaml_document_get_node(doc, child) : NULL;
            if (ch && ch->type == want) {
                next = clone_container(doc, child);
            } else if (ch && (ch->type != YAML_SCALAR_NODE
                              || (want == YAML_SEQUENCE_NODE && !is_null_scalar(ch)))) {
                path_text(segs, t, where, sizeof where);
                if (want == YAML_SEQUENCE_NODE)
                    return set_fail(set, RP_ERR_JOB, err, "<%s> is not a list, so it has no "
                                    "item [%zu]", where, segs[t + 1].index);
                return set_fail(set, RP_ERR_JOB, err, "<%s> is a list: name one of its items as "
                                "%s[N]", where, where);
            } else {
                /* absent, empty, or a scalar where a section is wanted (the
                 * reader then says what the key expects) */
                next = want == YAML_SEQUENCE_NODE
                           ? yaml_document_add_sequence(doc, NULL, YAML_FLOW_SEQUENCE_STYLE)
                           : yaml_document_add_mapping(doc, NULL, YAML_BLOCK_MAPPING_STYLE);
                if (next)
                    mark_node(doc, next, k);
            }
            if (!next)
                return rp_fail(err, RP_ERR_INTERNAL, "out of memory applying --set");
        }
        if (!slot_put(doc, slot, sg, next, k))
            return rp_fail(err, RP_ERR_INTERNAL, "out of memory applying --set");
        cur = next;
    }
    return RP_OK;
}

rp_status rp_job_set_apply(yaml_document_t *doc, const char *const *sets, size_t n_sets,
                           rp_error *err)
{
    for (size_t k = 0; k < n_sets; k++) {
        rp_status st = apply_one(doc, sets[k], k, err);
        if (st != RP_OK)
            return st;
    }
    return RP_OK;
}
