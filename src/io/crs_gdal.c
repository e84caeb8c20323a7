/* crs_gdal.c - a CRS's EPSG code and CF grid mapping, from GDAL's OSR
 * (crs.h).
 *
 * Each supported WKT projection maps to a CF-1.8 grid mapping (Appendix
 * F) and each CF attribute to the WKT parameter that holds it, in the
 * table below; the ellipsoid (semi_major_axis, inverse_flattening) and
 * longitude_of_prime_meridian are added to every mapping.  GDAL 3.6 has
 * no CF export of its own (OSRExportToCF1 came in 3.9); the table follows
 * the correspondence GDAL's netCDF driver uses when it writes CF files.
 */
#include "repose/io/crs.h"

#include <stdlib.h>
#include <string.h>

#include <cpl_conv.h>
#include <ogr_srs_api.h>

#include "gdal_scope.h"

typedef struct {
    const char *cf, *wkt, *wkt2; /* wkt2: a second standard parallel */
} param_map;

static const struct {
    const char *wkt, *cf;
    param_map p[6];
} mappings[] = {
    {SRS_PT_TRANSVERSE_MERCATOR, "transverse_mercator",
     {{"scale_factor_at_central_meridian", SRS_PP_SCALE_FACTOR, NULL},
      {"longitude_of_central_meridian", SRS_PP_CENTRAL_MERIDIAN, NULL},
      {"latitude_of_projection_origin", SRS_PP_LATITUDE_OF_ORIGIN, NULL},
      {"false_easting", SRS_PP_FALSE_EASTING, NULL},
      {"false_northing", SRS_PP_FALSE_NORTHING, NULL}}},
    {SRS_PT_LAMBERT_CONFORMAL_CONIC_2SP, "lambert_conformal_conic",
     {{"standard_parallel", SRS_PP_STANDARD_PARALLEL_1, SRS_PP_STANDARD_PARALLEL_2},
      {"longitude_of_central_meridian", SRS_PP_CENTRAL_MERIDIAN, NULL},
      {"latitude_of_projection_origin", SRS_PP_LATITUDE_OF_ORIGIN, NULL},
      {"false_easting", SRS_PP_FALSE_EASTING, NULL},
      {"false_northing", SRS_PP_FALSE_NORTHING, NULL}}},
    {SRS_PT_LAMBERT_CONFORMAL_CONIC_1SP, "lambert_conformal_conic",
     {{"standard_parallel", SRS_PP_LATITUDE_OF_ORIGIN, NULL},
      {"scale_factor_at_projection_origin", SRS_PP_SCALE_FACTOR, NULL},
      {"longitude_of_central_meridian", SRS_PP_CENTRAL_MERIDIAN, NULL},
      {"latitude_of_projection_origin", SRS_PP_LATITUDE_OF_ORIGIN, NULL},
      {"false_easting", SRS_PP_FALSE_EASTING, NULL},
      {"false_northing", SRS_PP_FALSE_NORTHING, NULL}}},
    {SRS_PT_ALBERS_CONIC_EQUAL_AREA, "albers_conical_equal_area",
     {{"standard_parallel", SRS_PP_STANDARD_PARALLEL_1, SRS_PP_STANDARD_PARALLEL_2},
      {"longitude_of_central_meridian", SRS_PP_LONGITUDE_OF_CENTER, NULL},
      {"latitude_of_projection_origin", SRS_PP_LATITUDE_OF_CENTER, NULL},
      {"false_easting", SRS_PP_FALSE_EASTING, NULL},
      {"false_northing", SRS_PP_FALSE_NORTHING, NULL}}},
    {SRS_PT_LAMBERT_AZIMUTHAL_EQUAL_AREA, "lambert_azimuthal_equal_area",
     {{"longitude_of_projection_origin", SRS_PP_LONGITUDE_OF_CENTER, NULL},
      {"latitude_of_projection_origin", SRS_PP_LATITUDE_OF_CENTER, NULL},
      {"false_easting", SRS_PP_FALSE_EASTING, NULL},
      {"false_northing", SRS_PP_FALSE_NORTHING, NULL}}},
    {SRS_PT_MERCATOR_1SP, "mercator",
     {{"longitude_of_projection_origin", SRS_PP_CENTRAL_MERIDIAN, NULL},
      {"scale_factor_at_projection_origin", SRS_PP_SCALE_FACTOR, NULL},
      {"false_easting", SRS_PP_FALSE_EASTING, NULL},
      {"false_northing", SRS_PP_FALSE_NORTHING, NULL}}},
    {SRS_PT_MERCATOR_2SP, "mercator",
     {{"longitude_of_projection_origin", SRS_PP_CENTRAL_MERIDIAN, NULL},
      {"standard_parallel", SRS_PP_STANDARD_PARALLEL_1, NULL},
      {"false_easting", SRS_PP_FALSE_EASTING, NULL},
      {"false_northing", SRS_PP_FALSE_NORTHING, NULL}}},
    {SRS_PT_POLAR_STEREOGRAPHIC, "polar_stereographic",
     {{"straight_vertical_longitude_from_pole", SRS_PP_CENTRAL_MERIDIAN, NULL},
      {"standard_parallel", SRS_PP_LATITUDE_OF_ORIGIN, NULL},
      {"scale_factor_at_projection_origin", SRS_PP_SCALE_FACTOR, NULL},
      {"false_easting", SRS_PP_FALSE_EASTING, NULL},
      {"false_northing", SRS_PP_FALSE_NORTHING, NULL}}},
    {SRS_PT_OBLIQUE_STEREOGRAPHIC, "stereographic",
     {{"longitude_of_projection_origin", SRS_PP_CENTRAL_MERIDIAN, NULL},
      {"latitude_of_projection_origin", SRS_PP_LATITUDE_OF_ORIGIN, NULL},
      {"scale_factor_at_projection_origin", SRS_PP_SCALE_FACTOR, NULL},
      {"false_easting", SRS_PP_FALSE_EASTING, NULL},
      {"false_northing", SRS_PP_FALSE_NORTHING, NULL}}},
};

static void add(rp_crs_info *o, const char *name, double v0, double v1, int n)
{
    if (o->n >= RP_CF_MAX_PARAMS)
        return;
    o->p[o->n] = (rp_cf_param){name, {v0, v1}, n};
    o->n++;
}

/* The projection's parameters by the table; the pole of a polar
 * stereographic from the sign of its latitude of true scale. */
static void projected(OGRSpatialReferenceH srs, const char *proj, rp_crs_info *o)
{
    for (size_t m = 0; m < sizeof mappings / sizeof *mappings; m++) {
        if (strcmp(proj, mappings[m].wkt))
            continue;
        o->grid_mapping_name = mappings[m].cf;
        for (int k = 0; k < 6 && mappings[m].p[k].cf; k++) {
            const param_map *p = &mappings[m].p[k];
            double v = OSRGetProjParm(srs, p->wkt, 0.0, NULL);
            if (p->wkt2)
                add(o, p->cf, v, OSRGetProjParm(srs, p->wkt2, v, NULL), 2);
            else
                add(o, p->cf, v, 0.0, 1);
        }
        if (!strcmp(proj, SRS_PT_POLAR_STEREOGRAPHIC))
            add(o, "latitude_of_projection_origin",
                OSRGetProjParm(srs, SRS_PP_LATITUDE_OF_ORIGIN, 90.0, NULL) < 0 ? -90.0 : 90.0,
                0.0, 1);
        return;
    }
}

static int epsg_of(OGRSpatialReferenceH srs)
{
    OSRAutoIdentifyEPSG(srs); /* fills the authority where GDAL can tell */
    const char *who = OSRGetAuthorityName(srs, NULL);
    const char *code = OSRGetAuthorityCode(srs, NULL);
    return who && code && !strcmp(who, "EPSG") ? atoi(code) : 0;
}

int rp_crs_describe(const char *wkt, rp_crs_info *out)
{
    memset(out, 0, sizeof *out);
    if (!wkt || !wkt[0])
        return 0;
    gdal_scope sc;
    gdal_scope_begin(&sc);
    OGRSpatialReferenceH srs = OSRNewSpatialReference(NULL);
    int rc = -1;
    if (srs && OSRImportFromWkt(srs, (char **)&wkt) == OGRERR_NONE) {
        rc = 0;
        out->epsg = epsg_of(srs);
        if (OSRIsGeographic(srs)) {
            out->grid_mapping_name = "latitude_longitude";
        } else if (OSRIsProjected(srs)) {
            const char *proj = OSRGetAttrValue(srs, "PROJECTION", 0);
            if (proj)
                projected(srs, proj, out);
        }
        OGRErr e1 = OGRERR_NONE, e2 = OGRERR_NONE;
        double a = OSRGetSemiMajor(srs, &e1), inv_f = OSRGetInvFlattening(srs, &e2);
        if (out->grid_mapping_name && e1 == OGRERR_NONE && e2 == OGRERR_NONE) {
            add(out, "semi_major_axis", a, 0.0, 1);
            add(out, "inverse_flattening", inv_f, 0.0, 1);
            add(out, "longitude_of_prime_meridian", OSRGetPrimeMeridian(srs, NULL), 0.0, 1);
        }
    }
    if (srs)
        OSRDestroySpatialReference(srs);
    gdal_scope_end();
    if (rc != 0)
        memset(out, 0, sizeof *out);
    return rc;
}
