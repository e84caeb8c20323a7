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

#include "repose/job/job.h"

/* Spellings, indexed by the enum value (rasters: by bit position, so
 * rp_job_raster_names[k] is the name of bit 1u << k). */
extern const char *const rp_job_material_names[2];
extern const char *const rp_job_boundary_names[2];
extern const char *const rp_job_nodata_names[2];
extern const char *const rp_job_method_names[3];
extern const char *const rp_job_formulation_names[5]; /* auto, reduced, full, obstacle, qvi */
extern const char *const rp_job_shape_names[4];
extern const char *const rp_job_on_no_convergence_names[2]; /* [0] warn, [1] fail */
extern const char *const rp_job_routing_names[2];  /* proportional, steepest */
extern const char *const rp_job_window_names[2];   /* auto, off */
#define RP_JOB_N_RASTERS 4
extern const char *const rp_job_raster_names[RP_JOB_N_RASTERS];

/* Where the node at key_path ("time.step", "sources[2].start", "" for the
 * document's root) came from, written into where[0..size) without a
 * trailing ": ": "FILE:LINE:COL" (1-based) for a node of the job file, or
 * "--set KEY=VALUE" for one an override put there; the nearest enclosing
 * node when the key is absent.  Returns 1 when the key itself was found,
 * 0 when it fell back. */
typedef int (*rp_job_locate_fn)(void *ctx, const char *key_path, char *where, size_t size);

/* rp_job_finish with located messages; locate may be NULL (no locations). */
rp_status rp_job_finish_located(rp_job *job, rp_job_locate_fn locate, void *ctx,
                                rp_error *err);

/* Append a printf-formatted warning to job->warnings.  RP_ERR_INTERNAL
 * (and err filled) when out of memory. */
rp_status rp_job_warn(rp_job *job, rp_error *err, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* Free n sources (or losses) and their strings and hyetographs, then the
 * array (NULL is harmless). */
void rp_job_free_sources(rp_source *s, size_t n);

/* name resolved against dir (the job's folder): absolute names are kept,
 * relative ones joined to dir (a leading "./" dropped).  NULL when out of
 * memory; dir may be NULL (name kept). */
char *rp_job_path_in_dir(const char *dir, const char *name);

/* The same for a GDAL dataset name: names that look like GDAL's own
 * syntax ("/vsicurl/...", "NETCDF:\"f.nc\":z", anything with a ':') are
 * kept untouched unless dir/name is an existing file. */
char *rp_job_dataset_in_dir(const char *dir, const char *name);

/* ---- job_dem.c ---- */

/* Append to job->dems what one `dem:` entry names (see job_dem.c): the
 * entry resolved against job_dir, or, for a glob pattern, its matches.
 * where ("job.yaml:1:6") and path ("dem[2]") locate messages.  A pattern
 * that matches nothing is RP_ERR_INPUT, one whose walk reads too many
 * directory entries RP_ERR_JOB.  Sets job->dem_batch when a pattern was
 * expanded; job->dem = dems[0] throughout. */
rp_status rp_job_expand_dem(rp_job *job, const char *entry, const char *where,
                            const char *path, rp_error *err);

/* Sort job->dems by strcmp and drop (free) duplicates; dem = dems[0].
 * RP_ERR_JOB when the names are too long together to print and reload. */
rp_status rp_job_dems_sort_unique(rp_job *job, rp_error *err);

/* The first two DEMs (indices *a < *b after sorting by stem) whose stems
 * are equal, or *a = *b = k for a DEM whose stem is no folder name ("",
 * ".", ".."); *a = *b = (size_t)-1 when all is well.  RP_ERR_INTERNAL only
 * when out of memory. */
rp_status rp_job_dems_stem_clash(const rp_job *job, size_t *a, size_t *b, rp_error *err);

#endif
