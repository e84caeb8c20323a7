/* job_internal.h - what the three files of the job module share and nobody
 * else needs: the spelling of every enum value in a job file (one table for
 * the reader, the printer and the messages, so they cannot drift apart),
 * path resolution against the job's folder, warnings, and the located form
 * of rp_job_finish.  job_yaml.c knows where each key sits in the file but
 * the cross-key rules live in job.c; the locate callback lets job.c put
 * "FILE:LINE:COL:" in front of its messages without seeing YAML.
 * Private to src/job*.c: not under include/.
 */
#ifndef REPOSE_JOB_INTERNAL_H
#define REPOSE_JOB_INTERNAL_H

#include <stddef.h>

#include "repose/job.h"

/* Spellings, indexed by the enum value (rasters: by bit position, so
 * rp_job_raster_names[k] is the name of bit 1u << k). */
extern const char *const rp_job_material_names[2];
extern const char *const rp_job_boundary_names[2];
extern const char *const rp_job_nodata_names[2];
extern const char *const rp_job_method_names[3];
extern const char *const rp_job_shape_names[4];
extern const char *const rp_job_on_no_convergence_names[2]; /* [0] warn, [1] fail */
#define RP_JOB_N_RASTERS 4
extern const char *const rp_job_raster_names[RP_JOB_N_RASTERS];

/* Where the node at key_path ("time.step", "sources[2].start", "" for the
 * document's root) sits in the job file.  Sets *line and *column (1-based)
 * to the node, or to its nearest enclosing node when the key is absent, and
 * returns 1 when the key itself was found, 0 when it fell back. */
typedef int (*rp_job_locate_fn)(void *ctx, const char *key_path,
                                int *line, int *column);

/* rp_job_finish with located messages; locate may be NULL (no locations). */
rp_status rp_job_finish_located(rp_job *job, rp_job_locate_fn locate, void *ctx,
                                rp_error *err);

/* Append a printf-formatted warning to job->warnings.  RP_ERR_INTERNAL
 * (and err filled) when out of memory. */
rp_status rp_job_warn(rp_job *job, rp_error *err, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* name resolved against dir (the job's folder): absolute names are kept,
 * relative ones joined to dir (a leading "./" dropped).  NULL when out of
 * memory; dir may be NULL (name kept). */
char *rp_job_path_in_dir(const char *dir, const char *name);

/* The same for a GDAL dataset name: names that look like GDAL's own
 * syntax ("/vsicurl/...", "NETCDF:\"f.nc\":z", anything with a ':') are
 * kept untouched unless dir/name is an existing file. */
char *rp_job_dataset_in_dir(const char *dir, const char *name);

#endif
