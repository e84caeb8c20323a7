/* json_out.c - the one JSON writer (json_out.h), over json-c.
 *
 * The only file that includes json-c.  An rp_json is a json_object seen
 * through an opaque type, so that no other file needs json-c's headers.
 * Allocation failures are counted in the document (json_out.h): json-c
 * writes a NULL member as null, which would otherwise hide them.
 */
#include "repose/io/json_out.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <json-c/json.h>

#include "partial.h"

static json_object *J(rp_json *n)
{
    return (json_object *)(void *)n;
}

static rp_json *R(json_object *o)
{
    return (rp_json *)(void *)o;
}

/* A JSON number with the shortest "%.*g" (15..17 digits) that reads back
 * exactly, with ".0" after a whole number so that readers type it as a
 * double (24.0, as json-c's own writer does), or NULL (written as null)
 * when v is not finite. */
static json_object *number(double v)
{
    if (!isfinite(v))
        return NULL;
    char buf[48];
    for (int prec = 15; prec <= 17; prec++) {
        snprintf(buf, sizeof buf, "%.*g", prec, v);
        if (strtod(buf, NULL) == v)
            break;
    }
    if (!strpbrk(buf, ".e"))
        strcat(buf, ".0");
    return json_object_new_double_s(v, buf);
}

/* Add v under parent (member key, or appended when key is NULL); v is
 * consumed.  made: v was meant to be an object (not a deliberate null). */
static void add(rp_json_doc *d, rp_json *parent, const char *key, json_object *v, int made)
{
    if (made && !v)
        d->oom = 1;
    if (!parent) {
        json_object_put(v);
        d->oom = 1;
        return;
    }
    json_object *p = J(parent);
    int rc = key ? json_object_object_add(p, key, v) : json_object_array_add(p, v);
    if (rc != 0) {
        json_object_put(v);
        d->oom = 1;
    }
}

rp_json *rp_json_root(rp_json_doc *d, int array)
{
    json_object *o = array ? json_object_new_array() : json_object_new_object();
    if (!o)
        d->oom = 1;
    return R(o);
}

rp_json *rp_json_object(rp_json_doc *d, rp_json *parent, const char *key)
{
    json_object *o = json_object_new_object();
    add(d, parent, key, o, 1);
    return parent && o ? R(o) : NULL;
}

rp_json *rp_json_array(rp_json_doc *d, rp_json *parent, const char *key)
{
    json_object *o = json_object_new_array();
    add(d, parent, key, o, 1);
    return parent && o ? R(o) : NULL;
}

void rp_json_num(rp_json_doc *d, rp_json *parent, const char *key, double v)
{
    add(d, parent, key, number(v), isfinite(v));
}

void rp_json_int(rp_json_doc *d, rp_json *parent, const char *key, int64_t v)
{
    add(d, parent, key, json_object_new_int64(v), 1);
}

void rp_json_str(rp_json_doc *d, rp_json *parent, const char *key, const char *s)
{
    add(d, parent, key, s ? json_object_new_string(s) : NULL, s != NULL);
}

void rp_json_bool(rp_json_doc *d, rp_json *parent, const char *key, int b)
{
    add(d, parent, key, json_object_new_boolean(b != 0), 1);
}

void rp_json_null(rp_json_doc *d, rp_json *parent, const char *key)
{
    add(d, parent, key, NULL, 0);
}

void rp_json_text_member(rp_json_doc *d, rp_json *parent, const char *key, const char *text)
{
    add(d, parent, key, text ? json_tokener_parse(text) : NULL, text != NULL);
}

static const char *to_text(rp_json *root, size_t *len)
{
    return json_object_to_json_string_length(
        J(root), JSON_C_TO_STRING_PRETTY | JSON_C_TO_STRING_SPACED | JSON_C_TO_STRING_NOSLASHESCAPE,
        len);
}

char *rp_json_text(const rp_json_doc *d, rp_json *root)
{
    if (d->oom || !root)
        return NULL;
    size_t len = 0;
    const char *t = to_text(root, &len);
    return t ? strdup(t) : NULL;
}

rp_status rp_json_write(const char *path, const rp_json_doc *d, rp_json *root, rp_error *err)
{
    if (d->oom || !root)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory writing <%s>", path);
    size_t len = 0;
    const char *text = to_text(root, &len);
    if (!text)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory writing <%s>", path);
    FILE *f = fopen(path, "w");
    if (!f)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: %s", path, strerror(errno));
    int ok = fwrite(text, 1, len, f) == len && fputc('\n', f) != EOF;
    return io_finish_file(f, path, ok, err);
}

void rp_json_free(rp_json *root)
{
    json_object_put(J(root));
}
