/* gdal_scope.c - GDAL's messages caught for our error texts
 * (gdal_scope.h). */
#include "gdal_scope.h"

#include <stdio.h>
#include <string.h>

#include <cpl_error.h>
#include <gdal.h>

static void CPL_STDCALL capture_error(CPLErr cls, CPLErrorNum no, const char *msg)
{
    (void)no;
    gdal_scope *sc = CPLGetErrorHandlerUserData();
    if (!sc || cls == CE_None || cls == CE_Debug)
        return;
    if (cls == CE_Warning && sc->failed)
        return; /* keep the failure, which explains more */
    if (cls == CE_Failure || cls == CE_Fatal)
        sc->failed = 1;
    snprintf(sc->msg, sizeof sc->msg, "%s", msg ? msg : "");
}

void gdal_scope_begin(gdal_scope *sc)
{
    memset(sc, 0, sizeof *sc);
    if (GDALGetDriverCount() == 0)
        GDALAllRegister();
    CPLErrorReset();
    CPLPushErrorHandlerEx(capture_error, sc);
    CPLSetCurrentErrorHandlerCatchDebug(FALSE);
}

void gdal_scope_end(void)
{
    CPLPopErrorHandler();
}

const char *gdal_scope_why(const gdal_scope *sc, const char *fallback)
{
    return sc->msg[0] ? sc->msg : fallback;
}
