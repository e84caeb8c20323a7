/* digest.h - SHA-256 of files and buffers, through OpenSSL's libcrypto
 * (EVP; Debian's libssl-dev).  summary.json lists every file a run wrote
 * with its SHA-256, so that a reader can check that the outputs in a
 * folder are the set one run made, and so that a later run removes only
 * files it can prove an earlier repose run wrote. */
#ifndef REPOSE_IO_DIGEST_H
#define REPOSE_IO_DIGEST_H

#include <stddef.h>

#define RP_SHA256_HEX 65 /* 64 hex digits and the NUL */

/* SHA-256 of the file open on fd, read from its start to its end, as
 * lower-case hex into hex; *bytes gets its length.  0, or -1 with errno
 * set (a read error, or libcrypto failing). */
int rp_sha256_fd(int fd, char hex[RP_SHA256_HEX], long long *bytes);

/* SHA-256 of the n bytes at p, as hex. 0, or -1 when libcrypto fails. */
int rp_sha256_buffer(const void *p, size_t n, char hex[RP_SHA256_HEX]);

/* An incremental SHA-256 (for data that comes in pieces: a DEM's grid
 * and heights).  NULL when out of memory. */
typedef struct rp_sha256 rp_sha256;
rp_sha256 *rp_sha256_begin(void);
void rp_sha256_add(rp_sha256 *h, const void *p, size_t n);
/* Finish, write the hex digest and free h; -1 when any step failed. */
int rp_sha256_end(rp_sha256 *h, char hex[RP_SHA256_HEX]);

#endif
