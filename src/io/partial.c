/* partial.c - removing a half-written output; see partial.h. */
#include "partial.h"

#include <sys/stat.h>
#include <unistd.h>

void io_remove_partial(const char *path)
{
    struct stat sb;
    if (lstat(path, &sb) == 0 && S_ISREG(sb.st_mode))
        unlink(path);
}
