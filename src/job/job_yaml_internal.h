/* job_yaml_internal.h - what job_yaml.c (the reader) and job_set.c (the
 * --set overrides) share at the level of libyaml's document: the bounded
 * pre-pass over a text, libyaml's syntax errors located, and how a node
 * that an override put into the document is told apart from a node of the
 * file.  Private to src/job_yaml.c and src/job_set.c; job.c never sees it.
 */
#ifndef REPOSE_JOB_YAML_INTERNAL_H
#define REPOSE_JOB_YAML_INTERNAL_H

#include <stddef.h>
#include <yaml.h>

#include "job_internal.h"

/* start_mark.index of a node that override sets[start_mark.line] put into
 * the document.  A file is at most 16 MiB, so no node of it has this index. */
#define RP_JOB_SET_MARK ((size_t)-1)

/* One pass over the event stream of text[0..n), before anything is built:
 * syntax, at most one document, and the limits on nesting, nodes and
 * anchors (job_yaml.c).  name starts every message: a file's name, then
 * ":LINE:COL", or, with is_set, an override ("--set k=v"), then the column
 * in its value. */
rp_status rp_job_yaml_prescan(const char *name, int is_set, const unsigned char *text,
                              size_t n, rp_error *err);

/* libyaml's complaint about text, located the same way. */
rp_status rp_job_yaml_syntax_error(const char *name, int is_set, const yaml_parser_t *p,
                                   const unsigned char *text, size_t n, rp_error *err);

/* An override as messages show it: "--set " and the text, control bytes
 * as '?', cut with "..." to fit buf. */
void rp_job_set_show(const char *set, char *buf, size_t size);

/* Apply sets[0..n_sets) to doc (see rp_job_load_ex): each value parsed
 * and copied in, with RP_JOB_SET_MARK marks; the containers on the way
 * copied first, so that an alias elsewhere in the file keeps its value.
 * A document that is not a mapping is left alone (the reader refuses it);
 * an empty one becomes a mapping. */
rp_status rp_job_set_apply(yaml_document_t *doc, const char *const *sets, size_t n_sets,
                           rp_error *err);

#endif
