/* version.c - the commit this binary was built from.  Only this file gets
 * -DREPOSE_COMMIT (the Makefile rebuilds it when the commit changes), so
 * that a new commit does not rebuild everything. */
#include "repose/cli/cmd.h"

#ifndef REPOSE_COMMIT
#define REPOSE_COMMIT "unknown"
#endif

const char *rp_build_commit(void)
{
    return REPOSE_COMMIT;
}
