/* run_log.c - the log of a run: timestamped lines on stderr and in the
 * --log file, and the progress bar on a terminal (run_tile.h). */
#include "run_tile.h"

#include <stdarg.h>
#include <stdio.h>
#include <time.h>

void run_log(const run_opts *o, int always, const char *fmt, ...)
{
    char ts[32], line[4096];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    time_t t = time(NULL);
    struct tm tm;
    gmtime_r(&t, &tm);
    strftime(ts, sizeof ts, "%Y-%m-%dT%H:%M:%SZ", &tm);
    const char *sep = o->tile ? ": " : "";
    const char *tile = o->tile ? o->tile : "";
    if (always > 0 || (always == 0 && !o->quiet)) {
        if (o->progress)
            fputs("\r\033[K", stderr); /* clear the progress bar's line */
        fprintf(stderr, "%s repose: %s%s%s\n", ts, tile, sep, line);
    }
    if (o->log) {
        fprintf(o->log, "%s repose: %s%s%s\n", ts, tile, sep, line);
        fflush(o->log);
    }
}

void run_progress(const run_opts *o, long k, long n, double elapsed)
{
    if (!o->progress || o->quiet)
        return;
    int width = 30, fill = (int)(width * k / (n ? n : 1));
    double eta = k > 0 ? elapsed * (double)(n - k) / (double)k : 0.0;
    char bar[64];
    for (int a = 0; a < width; a++)
        bar[a] = a < fill ? '=' : ' ';
    bar[width] = 0;
    fprintf(stderr, "\r[%s] step %ld/%ld %3.0f%% ETA %.0fs ", bar, k, n, 100.0 * k / (n ? n : 1),
            eta);
    if (k == n)
        fputs("\n", stderr);
    fflush(stderr);
}
