/* outdir.h - an output folder that never shows a half-written run, and
 * that a hostile co-user of the folder cannot turn against files outside.
 *
 * Every output is written into a staging folder inside the output folder
 * (".repose-partial", or another name for a batch shard's tables), and
 * moved into place only when all of it is complete, fsync'ed and listed
 * (with size and SHA-256) in the staged summary.json: the old summary.json
 * is removed first, the staged files are renamed into place, the files
 * that the previous summary.json lists and this run did not write are
 * removed (only when their size and SHA-256 still match that list: proof
 * that an earlier repose run wrote them), and summary.json goes last; the
 * folder is fsync'ed between the phases.  A run killed during a commit
 * leaves its summary.json in the staging folder, and the next open
 * finishes that commit (roll forward).  A failed run discards its staging
 * folder and leaves the previous outputs as they were; an interrupted one
 * keeps it (with its checkpoint) for `run --resume`.
 *
 * One run at a time per folder: an exclusive flock(2) on ".repose.lock"
 * (the owner's pid and start time inside, for the message a second run
 * gets: RP_ERR_LOCKED).  The kernel drops the lock when its process dies,
 * so a killed run's lock file is simply taken over.
 *
 * Links: the output folder is opened once and everything after is
 * relative to its descriptor (openat, mkdirat, renameat, unlinkat), and
 * nothing a run makes or removes is ever reached through a symbolic link:
 * the lock is opened O_NOFOLLOW and must be a regular file with one link;
 * the staging folder must be a real folder owned by this user that no one
 * else may write into (made 0700), or the run refuses it (RP_ERR_OUTPUT)
 * instead of cleaning it; libraries (GDAL, HDF5) write into it through
 * /proc/self/fd/N, so a folder renamed or replaced under the run does not
 * redirect them; a rename into place replaces a link planted at an output
 * name instead of writing through it.  The output folder's own path is the
 * user's; its last component is followed only when it is a link owned by
 * this user or root, and never for a folder name that repose chose (a
 * batch's tile folders: RP_OUTDIR_OURS).
 */
#ifndef REPOSE_OUTDIR_H
#define REPOSE_OUTDIR_H

#include <stddef.h>

#include "repose/core/status.h"
#include "repose/io/digest.h"

/* One file of a finished run, as summary.json lists it. */
typedef struct {
    char name[256];
    long long bytes;
    char sha256[RP_SHA256_HEX];
} rp_output_file;

typedef struct {
    char dir[4096];   /* as given */
    char stage[4200]; /* dir/<staging name>, as messages show it */
    char lib[64];     /* the staging folder as libraries open it */
    char lock_name[96], stage_name[96];
    int dir_fd, stage_fd, lock_fd; /* -1 when not open */
    int active;       /* the staging folder exists and is ours */
    int rolled_forward; /* open finished a commit that a killed run began */
} rp_outdir;

enum {
    RP_OUTDIR_KEEP = 1, /* keep the staging folder as an interrupted run left it (--resume) */
    RP_OUTDIR_OURS = 2  /* the folder's last name is one repose chose: never follow a link */
};

/* Every descriptor -1: safe to close or discard before an open. */
void rp_outdir_init(rp_outdir *o);

/* Create dir (and its parents), take its lock, make or check the staging
 * folder.  RP_ERR_LOCKED when another run holds it, RP_ERR_OUTPUT when
 * the folder cannot be used (the message names the file and why). */
rp_status rp_outdir_open(rp_outdir *o, const char *dir, int flags, rp_error *err);
/* The same with other lock and staging names (a batch shard's tables). */
rp_status rp_outdir_open_named(rp_outdir *o, const char *dir, const char *lock_name,
                               const char *stage_name, int flags, rp_error *err);
/* Release the lock and the descriptors (the staging folder stays if not
 * committed or discarded). */
void rp_outdir_close(rp_outdir *o);

/* The staged path of output `name` as a library should open it. */
const char *rp_outdir_path(const rp_outdir *o, const char *name, char *buf, size_t n);
/* The same as a message should show it (dir/.repose-partial/name). */
const char *rp_outdir_shown(const rp_outdir *o, const char *name, char *buf, size_t n);
/* Replace the library form of the staging path by the shown one in msg. */
void rp_outdir_unmask(const rp_outdir *o, char *msg, size_t size);

/* Is `name` a regular file in the staging folder (staged = 1) or in the
 * output folder (0)?  Links are not followed. */
int rp_outdir_has(const rp_outdir *o, const char *name, int staged);
/* Remove staged file `name` (a missing one is fine). */
rp_status rp_outdir_unstage(rp_outdir *o, const char *name, rp_error *err);
/* Read file `name` of the output folder (staged = 0) or of the staging
 * folder (1), at most max bytes, without following a link: *text gets a
 * malloc'ed NUL-terminated copy, or NULL when there is no such regular
 * file.  RP_ERR_OUTPUT only for a read error. */
rp_status rp_outdir_read(const rp_outdir *o, const char *name, int staged, size_t max,
                         char **text, rp_error *err);

/* Copy staged file `from` to staged file `to` (written beside, fsync'ed,
 * renamed): the series as it stood at a checkpoint. */
rp_status rp_outdir_copy(rp_outdir *o, const char *from, const char *to, rp_error *err);
/* Empty the staging folder (a --resume that found no checkpoint). */
void rp_outdir_clear(rp_outdir *o);

/* The regular files staged now, but summary.json and the names in
 * skip[0..n_skip), each fsync'ed, with size and SHA-256: what
 * summary.json lists.  Free *files with free(). */
rp_status rp_outdir_list(rp_outdir *o, const char *const *skip, size_t n_skip,
                         rp_output_file **files, size_t *n, rp_error *err);

/* Move everything staged into place as a set (see above), summary.json
 * last when there is one; the staging folder is removed. */
rp_status rp_outdir_commit(rp_outdir *o, rp_error *err);
/* Remove the staging folder and the regular files in it (after a failure). */
void rp_outdir_discard(rp_outdir *o);

#endif
