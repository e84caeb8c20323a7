/* json_out.h - the one JSON writer: every JSON file and text repose makes
 * (summary.json, batch.json, the fill summary, compare's report) is built
 * through these calls, and json_out.c is the only file that includes
 * json-c.
 *
 * A document is a tree of nodes under one root.  Every call takes the
 * document, which keeps a sticky out-of-memory flag: a constructor that
 * fails sets it, later calls on a NULL parent are harmless, and the final
 * rp_json_write or rp_json_text reports the failure instead of writing a
 * tree with holes.  Numbers: the fewest "%.*g" digits (15..17) that read
 * back to the same double; JSON has no NaN or Infinity, so a non-finite
 * number is written as null.  A NULL string is null too.  `key` names the
 * member of an object parent; with an array parent it must be NULL (the
 * value is appended).
 */
#ifndef REPOSE_IO_JSON_OUT_H
#define REPOSE_IO_JSON_OUT_H

#include <stdint.h>

#include "repose/core/status.h"

typedef struct rp_json rp_json; /* a node (object, array or value) */

typedef struct {
    int oom;                    /* an allocation failed somewhere in the tree */
} rp_json_doc;

/* A new, empty root object or array (NULL with d->oom set on failure). */
rp_json *rp_json_root(rp_json_doc *d, int array);
/* A new object or array added under parent; returned for filling. */
rp_json *rp_json_object(rp_json_doc *d, rp_json *parent, const char *key);
rp_json *rp_json_array(rp_json_doc *d, rp_json *parent, const char *key);
void rp_json_num(rp_json_doc *d, rp_json *parent, const char *key, double v);
void rp_json_int(rp_json_doc *d, rp_json *parent, const char *key, int64_t v);
void rp_json_str(rp_json_doc *d, rp_json *parent, const char *key, const char *s);
void rp_json_bool(rp_json_doc *d, rp_json *parent, const char *key, int b);
void rp_json_null(rp_json_doc *d, rp_json *parent, const char *key);
/* JSON text (another writer's output) parsed and added; text that does
 * not parse sets d->oom, as a bug would. */
void rp_json_text_member(rp_json_doc *d, rp_json *parent, const char *key, const char *text);

/* The tree as pretty-printed text (malloc'ed), or NULL on failure. */
char *rp_json_text(const rp_json_doc *d, rp_json *root);
/* Write the tree to exactly `path`, flushed and fsync'ed, with a final
 * newline; a failed write leaves no file (only a regular file is ever
 * removed).  RP_ERR_OUTPUT naming path, RP_ERR_INTERNAL when out of
 * memory. */
rp_status rp_json_write(const char *path, const rp_json_doc *d, rp_json *root, rp_error *err);
/* Free the tree under root (NULL is harmless). */
void rp_json_free(rp_json *root);

#endif
