/* partial.c - finishing a written output, or removing it half-written;
 * see partial.h. */
#include "partial.h"

#include <errno.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

void io_remove_partial(const char *path)
{
    struct stat sb;
    if (lstat(path, &sb) == 0 && S_ISREG(sb.st_mode))
        unlink(path);
}

rp_status io_finish_file(FILE *f, const char *path, int ok, rp_error *err)
{
    int why = ok ? 0 : errno;
    if (ok && (ferror(f) || fflush(f) != 0 || (fsync(fileno(f)) != 0 && errno != EINVAL))) {
        ok = 0;
        why = errno;
    }
    if (fclose(f) != 0 && ok) {
        ok = 0;
        why = errno;
    }
    if (ok)
        return RP_OK;
    io_remove_partial(path);
    return rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: %s", path,
                   strerror(why ? why : EIO));
}
