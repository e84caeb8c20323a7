/* series_h5.c - the time series file (series.h): snapshots of depth and
 * flux and one record per step, in HDF5 laid out so that netCDF-4 readers
 * (ncdump, xarray, GDAL's netCDF driver) see dimensions and variables.
 *
 * This is the only file that includes hdf5.h.  What makes an HDF5 file a
 * netCDF-4 file to netCDF-C (its "HDF5 interoperability" rules, see the
 * netCDF-C documentation, "NetCDF-4 Format Specification"):
 *   - every dimension is a dimension scale (H5DSset_scale, named after the
 *     dimension) attached to each variable that uses it; a scale that holds
 *     values (x, y, time, step) is at once the dimension and its
 *     coordinate variable;
 *   - links and attributes are created with their order tracked and
 *     indexed, so that netCDF lists them in the order written;
 *   - text attributes are fixed-length, NUL-terminated strings (NC_CHAR);
 *   - the file format is the 1.8 one (libver bounds earliest..v18), which
 *     every netCDF-4 library can read.
 * Fields arrive in grid order (south row first, grid.h) and are stored
 * north row first, matching y, which is stored north first: the maps then
 * look right in every viewer.  HDF5's own error printing is switched off:
 * library code never prints; the innermost message of HDF5's error stack
 * goes into the rp_error text instead.
 */
#include "repose/io/series.h"
#include "repose/io/crs.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <math.h>

#include <hdf5.h>
#include <H5DSpublic.h> /* after hdf5.h, which it needs */

#include "partial.h"

/* Per-step variables, in the order of rp_step_record. */
enum {
    SV_VOLUME_IN, SV_VOLUME_STORED, SV_VOLUME_OUT, SV_VOLUME_LOST, SV_MASS_ERROR, SV_LAKE_AREA,
    SV_LAKE_COUNT, SV_ITERATIONS, SV_RESIDUAL, SV_WALL_SECONDS, SV_N
};

static const struct {
    const char *name, *units, *long_name;
    int is_int;
} step_vars[SV_N] = {
    {"volume_in", "m3", "cumulative volume of material that entered the domain", 0},
    {"volume_stored", "m3", "volume of material on the domain at the end of the step", 0},
    {"volume_out", "m3", "cumulative volume that left through open edges and outlets", 0},
    {"volume_lost", "m3", "cumulative volume taken from standing water by the losses "
     "(infiltration, evaporation)", 0},
    {"mass_error", "1", "relative mass balance error (in - stored - out - lost) / in", 0},
    {"lake_area", "m2", "area of lakes (depth above the lake threshold)", 0},
    {"lake_count", "1", "number of lakes", 1},
    {"iterations", "1", "outer iterations of the step (0 for the direct method)", 1},
    {"residual", "1", "final convergence criterion of the step (0 for the direct method)", 0},
    {"wall_seconds", "s", "wall-clock time spent on the step", 0},
};

enum { F_DEPTH, F_FLUX_X, F_FLUX_Y, F_N };

/* CF's standard name table has a name for water over land that is
 * normally dry (flood_water_thickness, m) but none for a pile of sand and
 * none for a volume flux per unit width (m2 s-1): those carry long_name
 * and units only, which CF allows. */
static const struct {
    const char *name, *units, *long_name, *standard_name_water;
} field_vars[F_N] = {
    {"depth", "m", "depth of material above the ground", "flood_water_thickness"},
    {"flux_x", "m2 s-1", "eastward volume flux per unit width, at cell centres", NULL},
    {"flux_y", "m2 s-1", "northward volume flux per unit width, at cell centres", NULL},
};

/* netCDF-C's name for a dimension scale that is a dimension and not a
 * variable (its nc4hdf.c): this text, then the length as "%10d". */
#define DIM_WITHOUT_VARIABLE "This is a netCDF dimension but not a netCDF variable."

/* Chunks of a field are bands of whole rows of one time slice (1, rows,
 * nx), of at most this many bytes (one row when a row is larger): the
 * compression buffers of a write then stay at a band, not a slice (whole
 * 1024^2 slices as one chunk cost 5 MB more peak memory, bench/water_scale.sh,
 * for a file 0.1 % smaller), and a reader of part of a slice decompresses
 * only the bands it needs.  HDF5 refuses chunks of 4 GB or more. */
#define MAX_CHUNK_BYTES ((size_t)1 << 20)
/* Rows of a field's chunk: a band of at most MAX_CHUNK_BYTES, at least one
 * row, at most the grid. */
static size_t band_rows(int nx, int ny)
{
    size_t rows = MAX_CHUNK_BYTES / ((size_t)nx * sizeof(float));
    return rows < 1 ? 1 : rows > (size_t)ny ? (size_t)ny : rows;
}

/* Chunk length of the 1-D unlimited variables (time, step, ...). */
#define CHUNK_1D 512

struct rp_series {
    char *path;
    hid_t file;
    hid_t d_time, d_step;
    hid_t d_field[F_N];     /* H5I_INVALID_HID for flux when without it */
    hid_t d_sv[SV_N];
    int nx, ny;
    int n_fields;           /* 1 (depth) or F_N (depth and flux) */
    hsize_t n_time, n_step;
    float *slice;   /* one band of a field's rows (band_rows), in file (north-up)
                       order: a field is written band by band, chunk by chunk,
                       so the run keeps no copy of a whole slice */
    int broken;     /* a write failed: the HDF5 handles are never closed */
};

/* ---- errors --------------------------------------------------------- */

/* Keep the innermost description of HDF5's error stack.  The low-level
 * ones read "unable to open file: name = '...', errno = 2, error message =
 * 'No such file or directory', flags = ..."; of those keep the head and
 * the system's message, which is what a user can act on. */
static herr_t innermost(unsigned n, const H5E_error2_t *e, void *data)
{
    (void)n;
    char *buf = data;
    if (buf[0] || !e || !e->desc)
        return 0;
    const char *d = e->desc;
    const char *sys = strstr(d, "error message = '");
    const char *colon = strchr(d, ':');
    if (sys && colon && colon < sys) {
        sys += strlen("error message = '");
        const char *end = strchr(sys, '\'');
        int head = (int)(colon - d), len = end ? (int)(end - sys) : (int)strlen(sys);
        snprintf(buf, 512, "%.*s: %.*s", head, d, len, sys);
    } else {
        snprintf(buf, 512, "%s", d);
    }
    for (char *p = buf; *p; p++)
        if (*p == '\n')
            *p = ' ';
    return 0;
}

/* Fail with HDF5's own reason (the innermost entry of its error stack,
 * which must be read before the next HDF5 call clears it). */
static rp_status h5_fail(rp_error *err, const char *path, const char *what)
{
    char why[512] = "";
    H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, innermost, why);
    return rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: %s: %s", path, what,
                   why[0] ? why : "HDF5 gave no reason");
}

/* ---- attributes ----------------------------------------------------- */

static int attr_str(hid_t obj, const char *name, const char *value)
{
    int rc = -1;
    hid_t t = H5I_INVALID_HID, sp = H5I_INVALID_HID, a = H5I_INVALID_HID;
    size_t len = strlen(value) + 1; /* with its NUL, so readers see the end */
    t = H5Tcopy(H5T_C_S1);
    if (t < 0 || H5Tset_size(t, len) < 0 || H5Tset_strpad(t, H5T_STR_NULLTERM) < 0 ||
        H5Tset_cset(t, H5T_CSET_UTF8) < 0) /* paths and YAML may be UTF-8 */
        goto done;
    sp = H5Screate(H5S_SCALAR);
    if (sp < 0)
        goto done;
    a = H5Acreate2(obj, name, t, sp, H5P_DEFAULT, H5P_DEFAULT);
    if (a < 0 || H5Awrite(a, t, value) < 0)
        goto done;
    rc = 0;
done:
    if (a >= 0 && H5Aclose(a) < 0)
        rc = -1;
    if (sp >= 0 && H5Sclose(sp) < 0)
        rc = -1;
    if (t >= 0 && H5Tclose(t) < 0)
        rc = -1;
    return rc;
}

static int attr_num(hid_t obj, const char *name, hid_t file_type, hid_t mem_type,
                    const void *v, hsize_t n)
{
    int rc = -1;
    hid_t a = H5I_INVALID_HID;
    hid_t sp = H5Screate_simple(1, &n, NULL);
    if (sp < 0)
        return -1;
    a = H5Acreate2(obj, name, file_type, sp, H5P_DEFAULT, H5P_DEFAULT);
    if (a >= 0 && H5Awrite(a, mem_type, v) >= 0)
        rc = 0;
    if (a >= 0 && H5Aclose(a) < 0)
        rc = -1;
    if (H5Sclose(sp) < 0)
        rc = -1;
    return rc;
}

static int attr_units(hid_t obj, const char *units, const char *long_name)
{
    if (attr_str(obj, "units", units) < 0)
        return -1;
    return attr_str(obj, "long_name", long_name);
}

/* ---- datasets ------------------------------------------------------- */

/* Deflate level of the fields: 1, not 4, since the fields are written at
 * every snapshot (N57E011, 24 h of hourly snapshots: 72 slices of 1201^2
 * floats), and level 4 took much of a run's CPU for a file 1.1 % smaller
 * (bench/water_scale.sh, lake 1200: 11,614,416 bytes at 4, 11,745,399 at 1). */
#define DEFLATE_LEVEL 1

/* A dataset creation list with netCDF's attribute ordering and, when the
 * deflate filter can encode, shuffle + deflate (DEFLATE_LEVEL). */
static hid_t make_dcpl(int rank, const hsize_t *chunk, int compress, const float *fill)
{
    hid_t p = H5Pcreate(H5P_DATASET_CREATE);
    if (p < 0)
        return p;
    if (H5Pset_attr_creation_order(p, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED) < 0)
        goto fail;
    /* the fill value of unwritten cells is the variable's _FillValue */
    if (fill && H5Pset_fill_value(p, H5T_NATIVE_FLOAT, fill) < 0)
        goto fail;
    if (chunk && H5Pset_chunk(p, rank, chunk) < 0)
        goto fail;
    if (chunk && compress && H5Zfilter_avail(H5Z_FILTER_DEFLATE) > 0) {
        unsigned cfg = 0;
        if (H5Zget_filter_info(H5Z_FILTER_DEFLATE, &cfg) >= 0 &&
            (cfg & H5Z_FILTER_CONFIG_ENCODE_ENABLED)) {
            if (H5Pset_shuffle(p) < 0 || H5Pset_deflate(p, DEFLATE_LEVEL) < 0)
                goto fail;
        }
    }
    return p;
fail:
    H5Pclose(p);
    return H5I_INVALID_HID;
}

/* Create dataset `name` of `rank` dimensions, current size dims, maximum
 * maxdims (NULL: fixed), chunked as `chunk` (NULL: contiguous), float
 * fill value *fill (NULL: HDF5's default). */
static hid_t make_dataset_fill(hid_t file, const char *name, hid_t type, int rank,
                               const hsize_t *dims, const hsize_t *maxdims,
                               const hsize_t *chunk, int compress, const float *fill)
{
    hid_t d = H5I_INVALID_HID;
    hid_t sp = rank > 0 ? H5Screate_simple(rank, dims, maxdims) : H5Screate(H5S_SCALAR);
    if (sp < 0)
        return sp;
    hid_t dcpl = make_dcpl(rank, chunk, compress, fill);
    if (dcpl >= 0) {
        d = H5Dcreate2(file, name, type, sp, H5P_DEFAULT, dcpl, H5P_DEFAULT);
        if (H5Pclose(dcpl) < 0 && d >= 0) {
            H5Dclose(d);
            d = H5I_INVALID_HID;
        }
    }
    if (H5Sclose(sp) < 0 && d >= 0) {
        H5Dclose(d);
        d = H5I_INVALID_HID;
    }
    return d;
}

static hid_t make_dataset(hid_t file, const char *name, hid_t type, int rank,
                          const hsize_t *dims, const hsize_t *maxdims,
                          const hsize_t *chunk, int compress)
{
    return make_dataset_fill(file, name, type, rank, dims, maxdims, chunk, compress, NULL);
}

/* Write the block count at start of d (rank 1 or 3) from v. */
static int write_block(hid_t d, int rank, const hsize_t *start, const hsize_t *count,
                       hid_t mem_type, const void *v)
{
    int rc = -1;
    hid_t fs = H5Dget_space(d);
    hid_t ms = H5Screate_simple(rank, count, NULL);
    if (fs >= 0 && ms >= 0 &&
        H5Sselect_hyperslab(fs, H5S_SELECT_SET, start, NULL, count, NULL) >= 0 &&
        H5Dwrite(d, mem_type, ms, fs, H5P_DEFAULT, v) >= 0)
        rc = 0;
    if (ms >= 0 && H5Sclose(ms) < 0)
        rc = -1;
    if (fs >= 0 && H5Sclose(fs) < 0)
        rc = -1;
    return rc;
}

/* Grow dimension 0 of d to n + 1 and write one element (rank 1) or one
 * slice (rank 3: count given in slab) at index n. */
static int append_at(hid_t d, int rank, hsize_t n, const hsize_t *slab, hid_t mem_type,
                     const void *v)
{
    hsize_t size[3], start[3] = {n, 0, 0}, count[3] = {1, 1, 1};
    size[0] = n + 1;
    for (int k = 1; k < rank; k++) {
        size[k] = slab[k];
        count[k] = slab[k];
    }
    if (H5Dset_extent(d, size) < 0)
        return -1;
    return write_block(d, rank, start, count, mem_type, v);
}

/* Free s, closing its HDF5 handles unless a write has failed; returns -1
 * if a close failed.
 *
 * Why a broken file is left open: in HDF5 1.10.8 (Debian 12's; fixed
 * upstream in 2023, HDFGroup/hdf5 issue 2257, pull requests 2291 and 2496)
 * a close that fails, because its final flush hits the same full disk,
 * frees the file's state while keeping its ID and leaking its metadata
 * buffer, and anything that later walks the open IDs (H5close, the exit
 * handler) crashes.  After a write error the file is lost anyway: leaving its
 * handles open costs a descriptor and some memory until the process
 * exits, which it does soon with an output error. */
static int series_free(rp_series *s)
{
    int rc = 0;
    if (!s->broken) {
        for (int k = 0; k < SV_N; k++)
            if (s->d_sv[k] >= 0 && H5Dclose(s->d_sv[k]) < 0)
                rc = -1;
        for (int k = 0; k < F_N; k++)
            if (s->d_field[k] >= 0 && H5Dclose(s->d_field[k]) < 0)
                rc = -1;
        if (s->d_step >= 0 && H5Dclose(s->d_step) < 0)
            rc = -1;
        if (s->d_time >= 0 && H5Dclose(s->d_time) < 0)
            rc = -1;
        if (s->file >= 0 && H5Fclose(s->file) < 0)
            rc = -1;
    }
    free(s->slice);
    free(s->path);
    free(s);
    return rc;
}

/* A failed write on an open series: give HDF5's reason, and mark the
 * series broken so that its handles are not closed (see series_free). */
static rp_status series_fail(rp_series *s, rp_error *err, const char *what)
{
    s->broken = 1;
    return h5_fail(err, s->path, what);
}

/* ---- create --------------------------------------------------------- */

/* The parts of a new series, each a function that returns NULL or what
 * failed (the HDF5 stack says why).  Handles only needed while creating
 * (x, y, their bounds, crs) are closed by rp_series_create. */
typedef struct {
    hid_t x, y, nv, x_bnds, y_bnds, crs;
} create_tmp;

/* A fresh rp_series for nx x ny cells, nothing open. */
static rp_series *series_new(const char *path, const rp_georef *ref, int with_flux)
{
    rp_series *s = calloc(1, sizeof *s);
    if (!s)
        return NULL;
    s->file = s->d_time = s->d_step = H5I_INVALID_HID;
    for (int k = 0; k < F_N; k++)
        s->d_field[k] = H5I_INVALID_HID;
    for (int k = 0; k < SV_N; k++)
        s->d_sv[k] = H5I_INVALID_HID;
    s->nx = ref->g.nx;
    s->ny = ref->g.ny;
    s->n_fields = with_flux ? F_N : 1;
    s->path = strdup(path);
    s->slice = malloc(band_rows(s->nx, s->ny) * (size_t)s->nx * sizeof *s->slice);
    if (!s->path || !s->slice) {
        series_free(s);
        return NULL;
    }
    return s;
}

/* netCDF-4's file: links and attributes in creation order, format 1.8. */
static const char *open_file(rp_series *s)
{
    const char *what = NULL;
    hid_t fcpl = H5Pcreate(H5P_FILE_CREATE), fapl = H5Pcreate(H5P_FILE_ACCESS);
    if (fcpl < 0 || fapl < 0)
        what = "file properties";
    else if (H5Pset_link_creation_order(fcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED) < 0 ||
             H5Pset_attr_creation_order(fcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED) < 0)
        what = "creation order";
    else if (H5Pset_libver_bounds(fapl, H5F_LIBVER_EARLIEST, H5F_LIBVER_V18) < 0)
        what = "file format version";
    else if ((s->file = H5Fcreate(s->path, H5F_ACC_TRUNC, fcpl, fapl)) < 0)
        what = "creating the file";
    if (fapl >= 0)
        H5Pclose(fapl);
    if (fcpl >= 0)
        H5Pclose(fcpl);
    return what;
}

/* One coordinate (x or y) with its CF attributes, and its cell bounds
 * (n, nv) = [centre - d/2, centre + d/2] in the same order. */
static const char *write_axis(rp_series *s, const rp_georef *ref, int is_y, const double *c,
                              hsize_t n, create_tmp *t)
{
    static const char *const names[2][5] = {
        {"x", "x_bnds", "X", "projection_x_coordinate", "longitude"},
        {"y", "y_bnds", "Y", "projection_y_coordinate", "latitude"}};
    const char *const *nm = names[is_y];
    hid_t *d = is_y ? &t->y : &t->x, *b = is_y ? &t->y_bnds : &t->x_bnds;
    double half = 0.5 * fabs(ref->geotransform[is_y ? 5 : 1]);
    double *bnds = malloc(2 * n * sizeof *bnds);
    if (!bnds)
        return "memory for the bounds";
    for (hsize_t k = 0; k < n; k++) {
        bnds[2 * k] = c[k] - half;
        bnds[2 * k + 1] = c[k] + half;
    }
    hsize_t dims2[2] = {n, 2};
    const char *what = NULL;
    char ln[64];
    snprintf(ln, sizeof ln, "%s of cell centres",
             ref->geographic ? (is_y ? "latitude" : "longitude") : (is_y ? "y coordinate" : "x coordinate"));
    if ((*d = make_dataset(s->file, nm[0], H5T_IEEE_F64LE, 1, &n, NULL, NULL, 0)) < 0 ||
        H5Dwrite(*d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, c) < 0 ||
        H5DSset_scale(*d, nm[0]) < 0)
        what = "writing a coordinate";
    else if (attr_units(*d, ref->geographic ? (is_y ? "degrees_north" : "degrees_east") : "m", ln) < 0 ||
             attr_str(*d, "standard_name", ref->geographic ? nm[4] : nm[3]) < 0 ||
             attr_str(*d, "axis", nm[2]) < 0 || attr_str(*d, "bounds", nm[1]) < 0)
        what = "attributes of a coordinate";
    else if ((*b = make_dataset(s->file, nm[1], H5T_IEEE_F64LE, 2, dims2, NULL, NULL, 0)) < 0 ||
             H5Dwrite(*b, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, bnds) < 0 ||
             H5DSattach_scale(*b, *d, 0) < 0 || H5DSattach_scale(*b, t->nv, 1) < 0)
        what = "writing the cell bounds";
    free(bnds);
    return what;
}

/* x, y (north first) and their bounds; nv, the bounds' dimension of 2. */
static const char *write_coords(rp_series *s, const rp_georef *ref, create_tmp *t)
{
    int nx = ref->g.nx, ny = ref->g.ny;
    hsize_t two = 2;
    char nv_name[96];
    snprintf(nv_name, sizeof nv_name, "%s%10d", DIM_WITHOUT_VARIABLE, 2);
    if ((t->nv = make_dataset(s->file, "nv", H5T_IEEE_F32LE, 1, &two, NULL, NULL, 0)) < 0 ||
        H5DSset_scale(t->nv, nv_name) < 0)
        return "creating the bounds dimension";
    double *c = malloc((size_t)(nx > ny ? nx : ny) * sizeof *c);
    if (!c)
        return "memory for the coordinates";
    for (int i = 0; i < nx; i++)
        c[i] = rp_georef_x(ref, i);
    const char *what = write_axis(s, ref, 0, c, (hsize_t)nx, t);
    for (int r = 0; !what && r < ny; r++)
        c[r] = rp_georef_y(ref, ny - 1 - r); /* north first */
    if (!what)
        what = write_axis(s, ref, 1, c, (hsize_t)ny, t);
    free(c);
    return what;
}

/* A CF time coordinate: seconds since the job's time.start, standard
 * calendar. */
static const char *time_coord(hid_t d, const char *name, const char *long_name,
                              const char *start_utc)
{
    char units[96];
    snprintf(units, sizeof units, "seconds since %s", start_utc ? start_utc : "1970-01-01T00:00:00Z");
    if (H5DSset_scale(d, name) < 0)
        return "making a time dimension";
    if (attr_units(d, units, long_name) < 0 || attr_str(d, "standard_name", "time") < 0 ||
        attr_str(d, "calendar", "standard") < 0 || attr_str(d, "axis", "T") < 0)
        return "attributes of a time coordinate";
    return NULL;
}

static const char *make_times(rp_series *s, const char *start_utc)
{
    hsize_t zero = 0, unlim = H5S_UNLIMITED, c1 = CHUNK_1D;
    const char *what;
    if ((s->d_time = make_dataset(s->file, "time", H5T_IEEE_F64LE, 1, &zero, &unlim, &c1, 0)) < 0)
        return "creating time";
    if ((what = time_coord(s->d_time, "time", "time of the snapshot", start_utc)))
        return what;
    if ((s->d_step = make_dataset(s->file, "step", H5T_IEEE_F64LE, 1, &zero, &unlim, &c1, 0)) < 0)
        return "creating step";
    return time_coord(s->d_step, "step", "end time of the step", start_utc);
}

/* The CF grid mapping: a scalar variable with grid_mapping_name and the
 * projection's parameters where CF names them (crs.h), and crs_wkt (with
 * GDAL's spatial_ref) always. */
static const char *write_crs(rp_series *s, const rp_georef *ref, create_tmp *t)
{
    rp_crs_info ci;
    rp_crs_describe(ref->crs_wkt, &ci);
    if ((t->crs = make_dataset(s->file, "crs", H5T_STD_I32LE, 0, NULL, NULL, NULL, 0)) < 0)
        return "creating crs";
    if (ci.grid_mapping_name && attr_str(t->crs, "grid_mapping_name", ci.grid_mapping_name) < 0)
        return "attributes of crs";
    for (int k = 0; k < ci.n; k++)
        if (attr_num(t->crs, ci.p[k].name, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, ci.p[k].value,
                     (hsize_t)ci.p[k].n) < 0)
            return "projection parameters of crs";
    if (attr_str(t->crs, "crs_wkt", ref->crs_wkt) < 0 ||
        attr_str(t->crs, "spatial_ref", ref->crs_wkt) < 0 ||
        attr_str(t->crs, "long_name", "coordinate reference system") < 0)
        return "attributes of crs";
    if (ci.epsg > 0) {
        int epsg = ci.epsg;
        if (attr_num(t->crs, "epsg_code", H5T_STD_I32LE, H5T_NATIVE_INT, &epsg, 1) < 0)
            return "attributes of crs";
    }
    return NULL;
}

/* depth (and flux_x, flux_y) over (time, y, x), with _FillValue. */
static const char *make_fields(rp_series *s, const rp_series_opts *o, const create_tmp *t)
{
    hsize_t hny = (hsize_t)s->ny, hnx = (hsize_t)s->nx;
    hsize_t fdims[3] = {0, hny, hnx}, fmax[3] = {H5S_UNLIMITED, hny, hnx};
    size_t rows = band_rows(s->nx, s->ny);
    hsize_t fchunk[3] = {1, (hsize_t)rows, hnx};
    float fill = o->fill;
    int has_crs = o->ref->crs_wkt && o->ref->crs_wkt[0];
    for (int k = 0; k < s->n_fields; k++) {
        hid_t d = s->d_field[k] = make_dataset_fill(s->file, field_vars[k].name, H5T_IEEE_F32LE,
                                                    3, fdims, fmax, fchunk, 1, &fill);
        if (d < 0)
            return "creating a field";
        if (attr_num(d, "_FillValue", H5T_IEEE_F32LE, H5T_NATIVE_FLOAT, &fill, 1) < 0 ||
            attr_units(d, field_vars[k].units, field_vars[k].long_name) < 0 ||
            (o->water && field_vars[k].standard_name_water &&
             attr_str(d, "standard_name", field_vars[k].standard_name_water) < 0) ||
            attr_str(d, "cell_methods", "time: point") < 0 ||
            (has_crs && attr_str(d, "grid_mapping", "crs") < 0))
            return "attributes of a field";
        if (H5DSattach_scale(d, s->d_time, 0) < 0 || H5DSattach_scale(d, t->y, 1) < 0 ||
            H5DSattach_scale(d, t->x, 2) < 0)
            return "attaching a field's dimensions";
    }
    return NULL;
}

static const char *make_step_vars(rp_series *s)
{
    hsize_t zero = 0, unlim = H5S_UNLIMITED, c1 = CHUNK_1D;
    for (int k = 0; k < SV_N; k++) {
        hid_t ty = step_vars[k].is_int ? H5T_STD_I32LE : H5T_IEEE_F64LE;
        hid_t d = s->d_sv[k] = make_dataset(s->file, step_vars[k].name, ty, 1, &zero, &unlim,
                                            &c1, 0);
        if (d < 0)
            return "creating a step variable";
        if (attr_units(d, step_vars[k].units, step_vars[k].long_name) < 0)
            return "attributes of a step variable";
        if (H5DSattach_scale(d, s->d_step, 0) < 0)
            return "attaching step";
    }
    return NULL;
}

/* Global attributes: CF-1.8, provenance, georeferencing. */
static const char *write_globals(rp_series *s, const rp_series_opts *o)
{
    const rp_georef *ref = o->ref;
    char source[160];
    snprintf(source, sizeof source, "repose %s (%s)", o->version ? o->version : "",
             o->commit ? o->commit : "unknown commit");
    if (attr_str(s->file, "Conventions", "CF-1.8") < 0 ||
        attr_str(s->file, "title", "repose time series") < 0 ||
        attr_str(s->file, "source", source) < 0 ||
        attr_str(s->file, "repose_version", o->version ? o->version : "") < 0 ||
        attr_str(s->file, "method", o->method ? o->method : "") < 0 ||
        attr_str(s->file, "crs_wkt", ref->crs_wkt ? ref->crs_wkt : "") < 0 ||
        attr_num(s->file, "geotransform", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, ref->geotransform,
                 6) < 0 ||
        attr_str(s->file, "job", o->job_yaml ? o->job_yaml : "") < 0)
        return "global attributes";
    if (H5Fflush(s->file, H5F_SCOPE_LOCAL) < 0)
        return "flushing";
    return NULL;
}

static int close_tmp(create_tmp *t)
{
    hid_t h[6] = {t->crs, t->y_bnds, t->x_bnds, t->y, t->x, t->nv};
    int rc = 0;
    for (int k = 0; k < 6; k++)
        if (h[k] >= 0 && H5Dclose(h[k]) < 0)
            rc = -1;
    return rc;
}

rp_status rp_series_create(rp_series **out, const char *path, const rp_series_opts *o,
                           rp_error *err)
{
    *out = NULL;
    /* HDF5 1.10.8's exit handler closes every file still open, and a
     * broken one (see series_free) would crash it: a failed write must end
     * in an output error, not a segfault.  So the handler is switched off
     * before the library starts; good files are all closed by
     * rp_series_close.  (Without effect when HDF5 has already started.) */
    H5dont_atexit();
    H5Eset_auto2(H5E_DEFAULT, NULL, NULL); /* library code never prints */

    /* HDF5 seeks and rewrites its header: only a regular file will do.
     * Refusing devices here also keeps a write to /dev/full away from
     * H5Fcreate's own failure path, which leaks in HDF5 1.10. */
    struct stat sb;
    if (stat(path, &sb) == 0 && !S_ISREG(sb.st_mode))
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: not a regular file", path);
    rp_series *s = series_new(path, o->ref, o->with_flux);
    if (!s)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory creating <%s>", path);
    create_tmp t = {H5I_INVALID_HID, H5I_INVALID_HID, H5I_INVALID_HID, H5I_INVALID_HID,
                    H5I_INVALID_HID, H5I_INVALID_HID};
    const char *what = open_file(s);
    if (!what)
        what = write_coords(s, o->ref, &t);
    if (!what)
        what = make_times(s, o->start_utc);
    if (!what && o->ref->crs_wkt && o->ref->crs_wkt[0]) /* no CRS, no grid mapping */
        what = write_crs(s, o->ref, &t);
    if (!what)
        what = make_fields(s, o, &t);
    if (!what)
        what = make_step_vars(s);
    if (!what)
        what = write_globals(s, o);
    rp_status st = what ? h5_fail(err, path, what) : RP_OK;
    /* On failure the file is broken and its handles stay open (see
     * series_free); x, y, their bounds and crs are only needed here. */
    if (st == RP_OK && close_tmp(&t) < 0)
        st = h5_fail(err, path, "closing the coordinates");
    if (st != RP_OK) {
        int created = s->file >= 0;
        s->broken = created;
        series_free(s);
        if (created)
            io_remove_partial(path);
        return st;
    }
    *out = s;
    return RP_OK;
}

/* ---- reopen (resume) ------------------------------------------------ */

rp_status rp_series_reopen(rp_series **out, const char *path, const rp_georef *ref,
                           int with_flux, long n_step, long n_time, rp_error *err)
{
    *out = NULL;
    H5dont_atexit();
    H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
    rp_series *s = series_new(path, ref, with_flux);
    rp_status st = RP_OK;
    if (!s)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory reopening <%s>", path);
    s->file = H5Fopen(path, H5F_ACC_RDWR, H5P_DEFAULT);
    if (s->file < 0) {
        series_free(s);
        return h5_fail(err, path, "reopening");
    }
    s->d_time = H5Dopen2(s->file, "time", H5P_DEFAULT);
    s->d_step = H5Dopen2(s->file, "step", H5P_DEFAULT);
    int ok = s->d_time >= 0 && s->d_step >= 0;
    for (int k = 0; k < s->n_fields; k++)
        ok = ok && (s->d_field[k] = H5Dopen2(s->file, field_vars[k].name, H5P_DEFAULT)) >= 0;
    for (int k = 0; k < SV_N; k++)
        ok = ok && (s->d_sv[k] = H5Dopen2(s->file, step_vars[k].name, H5P_DEFAULT)) >= 0;
    if (!ok) {
        series_free(s);
        return h5_fail(err, path, "reopening its variables");
    }
    /* Continue after the records the checkpoint accounts for; anything a
     * killed run appended after it is overwritten. */
    s->n_step = (hsize_t)n_step;
    s->n_time = (hsize_t)n_time;
    *out = s;
    return st;
}

/* ---- append --------------------------------------------------------- */

rp_status rp_series_append_step(rp_series *s, const rp_step_record *rec, rp_error *err)
{
    static const hsize_t one[1] = {1};
    hsize_t n = s->n_step;
    double dv[SV_N] = {
        rec->volume_in, rec->volume_stored, rec->volume_out, rec->volume_lost, rec->mass_error,
        rec->lake_area, 0.0, 0.0, rec->residual, rec->wall_seconds,
    };
    int iv[SV_N] = {0};
    iv[SV_LAKE_COUNT] = rec->lake_count;
    iv[SV_ITERATIONS] = rec->iterations;

    if (s->broken)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: an earlier write failed",
                       s->path);
    if (append_at(s->d_step, 1, n, one, H5T_NATIVE_DOUBLE, &rec->t_s) < 0)
        return series_fail(s, err, "appending a step");
    for (int k = 0; k < SV_N; k++) {
        const void *v = step_vars[k].is_int ? (const void *)&iv[k] : (const void *)&dv[k];
        hid_t mt = step_vars[k].is_int ? H5T_NATIVE_INT : H5T_NATIVE_DOUBLE;
        if (append_at(s->d_sv[k], 1, n, one, mt, v) < 0)
            return series_fail(s, err, step_vars[k].name);
    }
    s->n_step = n + 1;
    return RP_OK;
}

/* Grow field d to n + 1 slices and write slice n from v (grid order, south
 * row first) band by band: file row r is grid row ny-1-r. */
static int append_bands(rp_series *s, hid_t d, hsize_t n, const float *v)
{
    const size_t nx = (size_t)s->nx, ny = (size_t)s->ny, rows = band_rows(s->nx, s->ny);
    hsize_t size[3] = {n + 1, ny, nx};
    if (H5Dset_extent(d, size) < 0)
        return -1;
    for (size_t r0 = 0; r0 < ny; r0 += rows) {
        size_t b = ny - r0 < rows ? ny - r0 : rows;
        for (size_t r = 0; r < b; r++)
            memcpy(s->slice + r * nx, v + (ny - 1 - (r0 + r)) * nx, nx * sizeof *s->slice);
        hsize_t start[3] = {n, r0, 0}, count[3] = {1, b, nx};
        if (write_block(d, 3, start, count, H5T_NATIVE_FLOAT, s->slice) < 0)
            return -1;
    }
    return 0;
}

rp_status rp_series_append_fields(rp_series *s, double t_s, const float *depth,
                                  const float *flux_x, const float *flux_y,
                                  rp_error *err)
{
    static const hsize_t one[1] = {1};
    const float *src[F_N] = {depth, flux_x, flux_y};
    hsize_t n = s->n_time;

    if (s->broken)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: an earlier write failed",
                       s->path);
    for (int k = 0; k < s->n_fields; k++) {
        if (!src[k])
            return rp_fail(err, RP_ERR_INTERNAL, "<%s>: no %s to write", s->path,
                           field_vars[k].name);
        if (append_bands(s, s->d_field[k], n, src[k]) < 0)
            return series_fail(s, err, field_vars[k].name);
    }
    if (append_at(s->d_time, 1, n, one, H5T_NATIVE_DOUBLE, &t_s) < 0)
        return series_fail(s, err, "time");
    s->n_time = n + 1;
    /* A snapshot is a natural point to make the file readable should the
     * run be killed later. */
    if (H5Fflush(s->file, H5F_SCOPE_LOCAL) < 0)
        return series_fail(s, err, "flushing");
    return RP_OK;
}

/* ---- reading the steps back ----------------------------------------- */

const char *rp_series_step_var(int k, const char **units)
{
    if (k < 0 || k >= SV_N)
        return NULL;
    if (units)
        *units = step_vars[k].units;
    return step_vars[k].name;
}

void rp_step_table_free(rp_step_table *t)
{
    free(t->t_s);
    for (int k = 0; k < SV_N; k++)
        free(t->v[k]);
    memset(t, 0, sizeof *t);
}

/* Read 1-D dataset `name` (n values expected) as doubles into *out. */
static int read_1d(hid_t f, const char *name, size_t n, double **out)
{
    hid_t d = H5Dopen2(f, name, H5P_DEFAULT);
    if (d < 0)
        return -1;
    hid_t sp = H5Dget_space(d);
    hsize_t len = 0;
    int rc = -1;
    if (sp >= 0 && H5Sget_simple_extent_ndims(sp) == 1 &&
        H5Sget_simple_extent_dims(sp, &len, NULL) == 1 && (n == (size_t)-1 || len == n)) {
        *out = malloc((len ? len : 1) * sizeof **out);
        if (*out && (len == 0 || H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT,
                                         *out) >= 0))
            rc = (int)(len > (hsize_t)0x7fffffff ? -1 : (int)len);
    }
    if (sp >= 0)
        H5Sclose(sp);
    H5Dclose(d);
    return rc;
}

rp_status rp_series_read_steps(const char *path, rp_step_table *t, rp_error *err)
{
    memset(t, 0, sizeof *t);
    H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
    hid_t f = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    if (f < 0)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot read back <%s>", path);
    int n = read_1d(f, "step", (size_t)-1, &t->t_s);
    rp_status st = n < 0 ? rp_fail(err, RP_ERR_OUTPUT, "cannot read back <%s>: step", path) : RP_OK;
    for (int k = 0; k < SV_N && st == RP_OK; k++)
        if (read_1d(f, step_vars[k].name, (size_t)n, &t->v[k]) < 0)
            st = rp_fail(err, RP_ERR_OUTPUT, "cannot read back <%s>: %s", path, step_vars[k].name);
    H5Fclose(f);
    if (st != RP_OK) {
        rp_step_table_free(t);
        return st;
    }
    t->n = (size_t)n;
    return RP_OK;
}

/* ---- close ---------------------------------------------------------- */

rp_status rp_series_close(rp_series *s, rp_error *err)
{
    if (!s)
        return RP_OK;
    char *path = s->path; /* kept for the message */
    s->path = NULL;
    rp_status st = RP_OK;
    const char *who = path ? path : "series";
    if (s->broken)
        st = rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: an earlier write failed", who);
    else if (H5Fflush(s->file, H5F_SCOPE_LOCAL) < 0) {
        st = h5_fail(err, who, "flushing");
        s->broken = 1;
    }
    /* After a good flush the closes have nothing left to write. */
    if (series_free(s) < 0 && st == RP_OK)
        st = h5_fail(err, who, "closing");
    free(path);
    return st;
}
