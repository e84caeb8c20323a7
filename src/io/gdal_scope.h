/* gdal_scope.h - GDAL's messages caught for our error texts (private to
 * src/io/).  GDAL never prints: each entry point of an adapter opens a
 * scope, which registers the drivers (once) and pushes an error handler
 * that keeps GDAL's last failure message, and closes it before it
 * returns.  The handler stack is per thread in GDAL, so scopes on
 * different threads do not see each other. */
#ifndef REPOSE_IO_GDAL_SCOPE_H
#define REPOSE_IO_GDAL_SCOPE_H

typedef struct {
    char msg[1024];  /* last failure (or, if none, last warning) */
    int failed;      /* a CE_Failure or CE_Fatal was reported */
} gdal_scope;

void gdal_scope_begin(gdal_scope *sc);
void gdal_scope_end(void);
/* GDAL's message, or fallback when it said nothing. */
const char *gdal_scope_why(const gdal_scope *sc, const char *fallback);

#endif
