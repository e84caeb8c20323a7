/* digest.c - SHA-256 through libcrypto's EVP interface (digest.h).  The
 * hash itself is OpenSSL's; this file only feeds it and prints hex. */
#include "repose/io/digest.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

#include <openssl/evp.h>

struct rp_sha256 {
    EVP_MD_CTX *ctx;
    int failed;
};

rp_sha256 *rp_sha256_begin(void)
{
    rp_sha256 *h = calloc(1, sizeof *h);
    if (!h)
        return NULL;
    h->ctx = EVP_MD_CTX_new();
    if (!h->ctx || EVP_DigestInit_ex(h->ctx, EVP_sha256(), NULL) != 1)
        h->failed = 1;
    return h;
}

void rp_sha256_add(rp_sha256 *h, const void *p, size_t n)
{
    if (h && !h->failed && n > 0 && EVP_DigestUpdate(h->ctx, p, n) != 1)
        h->failed = 1;
}

int rp_sha256_end(rp_sha256 *h, char hex[RP_SHA256_HEX])
{
    unsigned char md[EVP_MAX_MD_SIZE];
    unsigned int len = 0;
    int rc = -1;
    hex[0] = 0;
    if (h && !h->failed && EVP_DigestFinal_ex(h->ctx, md, &len) == 1 && len == 32) {
        for (unsigned k = 0; k < len; k++)
            snprintf(hex + 2 * k, 3, "%02x", md[k]);
        rc = 0;
    }
    if (h) {
        EVP_MD_CTX_free(h->ctx);
        free(h);
    }
    return rc;
}

int rp_sha256_buffer(const void *p, size_t n, char hex[RP_SHA256_HEX])
{
    rp_sha256 *h = rp_sha256_begin();
    rp_sha256_add(h, p, n);
    return rp_sha256_end(h, hex);
}

int rp_sha256_fd(int fd, char hex[RP_SHA256_HEX], long long *bytes)
{
    unsigned char buf[1 << 15];
    rp_sha256 *h = rp_sha256_begin();
    long long total = 0;
    if (!h || lseek(fd, 0, SEEK_SET) != 0) {
        int e = h ? errno : ENOMEM;
        rp_sha256_end(h, hex);
        errno = e;
        return -1;
    }
    for (;;) {
        ssize_t got = read(fd, buf, sizeof buf);
        if (got < 0 && errno == EINTR)
            continue;
        if (got < 0) {
            int e = errno;
            rp_sha256_end(h, hex);
            errno = e;
            return -1;
        }
        if (got == 0)
            break;
        rp_sha256_add(h, buf, (size_t)got);
        total += got;
    }
    if (bytes)
        *bytes = total;
    if (rp_sha256_end(h, hex) != 0) {
        errno = EIO;
        return -1;
    }
    return 0;
}
