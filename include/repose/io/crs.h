/* crs.h - what a CRS is called outside GDAL: its EPSG code and its CF-1.8
 * grid mapping (the `crs` variable of series.h5).  crs_gdal.c asks GDAL's
 * OSR for both.
 *
 * The CF grid mappings written are those of CF-1.8 Appendix F that GDAL's
 * WKT names one to one: latitude_longitude, transverse_mercator (UTM and
 * national grids), lambert_conformal_conic (1SP, 2SP),
 * albers_conical_equal_area, lambert_azimuthal_equal_area, mercator (1SP,
 * 2SP), polar_stereographic and stereographic.  Any other projection gets
 * no grid_mapping_name: its crs_wkt still says everything, and CF-1.8
 * readers (GDAL, rioxarray, cf_xarray) take crs_wkt first. */
#ifndef REPOSE_IO_CRS_H
#define REPOSE_IO_CRS_H

#define RP_CF_MAX_PARAMS 16

typedef struct {
    const char *name;  /* CF attribute, e.g. "false_easting" */
    double value[2];   /* standard_parallel may hold two */
    int n;             /* 1 or 2 values */
} rp_cf_param;

typedef struct {
    int epsg;                    /* EPSG code, 0 when none is known */
    const char *grid_mapping_name; /* CF name, NULL when CF has none for it */
    rp_cf_param p[RP_CF_MAX_PARAMS]; /* the projection's and the ellipsoid's */
    int n;
} rp_crs_info;

/* Describe the CRS of WKT text (NULL or "": no CRS, *out zeroed).
 * Returns 0 when GDAL read the WKT, -1 when it did not (*out zeroed). */
int rp_crs_describe(const char *wkt, rp_crs_info *out);

#endif
