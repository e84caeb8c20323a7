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

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <hdf5.h>
#include <H5DSpublic.h> /* after hdf5.h, which it needs */

/* Per-step variables, in the order of rp_step_record. */
enum {
    SV_VOLUME_IN, SV_VOLUME_STORED, SV_VOLUME_OUT, SV_MASS_ERROR, SV_LAKE_AREA,
    SV_LAKE_COUNT, SV_ITERATIONS, SV_RESIDUAL, SV_WALL_SECONDS, SV_N
};

static const struct {
    const char *name, *units, *long_name;
    int is_int;
} step_vars[SV_N] = {
    {"volume_in", "m3", "cumulative volume of material that entered the domain", 0},
    {"volume_stored", "m3", "volume of material on the domain at the end of the step", 0},
    {"volume_out", "m3", "cumulative volume that left through open edges and outlets", 0},
    {"mass_error", "1", "relative mass balance error (in - stored - out) / in", 0},
    {"lake_area", "m2", "area of lakes (depth above the lake threshold)", 0},
    {"lake_count", "1", "number of lakes", 1},
    {"iterations", "1", "outer iterations of the step (0 for the direct method)", 1},
    {"residual", "1", "final convergence criterion of the step (0 for the direct method)", 0},
    {"wall_seconds", "s", "wall-clock time spent on the step", 0},
};

enum { F_DEPTH, F_FLUX_X, F_FLUX_Y, F_N };

static const struct {
    const char *name, *units, *long_name;
} field_vars[F_N] = {
    {"depth", "m", "depth of material above the ground"},
    {"flux_x", "m2 s-1", "eastward volume flux per unit width, at cell centres"},
    {"flux_y", "m2 s-1", "northward volume flux per unit width, at cell centres"},
};

/* Chunks of a field are whole time slices (1, ny, nx), so that one
 * snapshot is one compressed write, unless a slice exceeds this; then a
 * chunk is a band of whole rows.  HDF5 refuses chunks of 4 GB or more. */
#define MAX_CHUNK_BYTES ((size_t)64 << 20)
/* Chunk length of the 1-D unlimited variables (time, step, ...). */
#define CHUNK_1D 512

struct rp_series {
    char *path;
    hid_t file;
    hid_t d_time, d_step;
    hid_t d_field[F_N];
    hid_t d_sv[SV_N];
    int nx, ny;
    hsize_t n_time, n_step;
    float *slice;   /* nx*ny, one field in file (north-up) order */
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

/* A dataset creation list with netCDF's attribute ordering and, when the
 * deflate filter can encode, shuffle + deflate level 4. */
static hid_t make_dcpl(int rank, const hsize_t *chunk, int compress)
{
    hid_t p = H5Pcreate(H5P_DATASET_CREATE);
    if (p < 0)
        return p;
    if (H5Pset_attr_creation_order(p, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED) < 0)
        goto fail;
    if (chunk && H5Pset_chunk(p, rank, chunk) < 0)
        goto fail;
    if (chunk && compress && H5Zfilter_avail(H5Z_FILTER_DEFLATE) > 0) {
        unsigned cfg = 0;
        if (H5Zget_filter_info(H5Z_FILTER_DEFLATE, &cfg) >= 0 &&
            (cfg & H5Z_FILTER_CONFIG_ENCODE_ENABLED)) {
            if (H5Pset_shuffle(p) < 0 || H5Pset_deflate(p, 4) < 0)
                goto fail;
        }
    }
    return p;
fail:
    H5Pclose(p);
    return H5I_INVALID_HID;
}

/* Create dataset `name` of `rank` dimensions, current size dims, maximum
 * maxdims (NULL: fixed), chunked as `chunk` (NULL: contiguous). */
static hid_t make_dataset(hid_t file, const char *name, hid_t type, int rank,
                          const hsize_t *dims, const hsize_t *maxdims,
                          const hsize_t *chunk, int compress)
{
    hid_t d = H5I_INVALID_HID;
    hid_t sp = rank > 0 ? H5Screate_simple(rank, dims, maxdims) : H5Screate(H5S_SCALAR);
    if (sp < 0)
        return sp;
    hid_t dcpl = make_dcpl(rank, chunk, compress);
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

static void remove_if_regular(const char *path)
{
    struct stat sb;
    if (stat(path, &sb) == 0 && S_ISREG(sb.st_mode))
        unlink(path);
}

/* ---- create --------------------------------------------------------- */

rp_status rp_series_create(rp_series **out, const char *path, const rp_georef *ref,
                           const char *job_yaml, const char *method,
                           const char *version, rp_error *err)
{
    return rp_series_create_ex(out, path, ref, job_yaml, method, version, 1, err);
}

rp_status rp_series_create_ex(rp_series **out, const char *path, const rp_georef *ref,
                              const char *job_yaml, const char *method,
                              const char *version, int with_flux, rp_error *err)
{
    rp_status st = RP_OK;
    const char *what = NULL;
    hid_t fcpl = H5I_INVALID_HID, fapl = H5I_INVALID_HID;
    hid_t d_x = H5I_INVALID_HID, d_y = H5I_INVALID_HID, d_crs = H5I_INVALID_HID;
    double *coord = NULL;
    rp_series *s = NULL;
    int nx = ref->g.nx, ny = ref->g.ny;
    int has_crs = ref->crs_wkt && ref->crs_wkt[0];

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

    s = calloc(1, sizeof *s);
    if (!s)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory creating <%s>", path);
    s->file = s->d_time = s->d_step = H5I_INVALID_HID;
    for (int k = 0; k < F_N; k++)
        s->d_field[k] = H5I_INVALID_HID;
    for (int k = 0; k < SV_N; k++)
        s->d_sv[k] = H5I_INVALID_HID;
    s->nx = nx;
    s->ny = ny;
    s->path = strdup(path);
    s->slice = malloc(rp_ncells(&ref->g) * sizeof *s->slice);
    coord = malloc((size_t)(nx > ny ? nx : ny) * sizeof *coord);
    if (!s->path || !s->slice || !coord) {
        st = rp_fail(err, RP_ERR_INTERNAL, "out of memory creating <%s>", path);
        goto done;
    }

#define CHECK_H5(call, desc)                                 \
    do {                                                    \
        if ((call) < 0) {                                   \
            what = (desc);                                  \
            goto h5fail;                                    \
        }                                                   \
    } while (0)

    fcpl = H5Pcreate(H5P_FILE_CREATE);
    CHECK_H5(fcpl, "file creation properties");
    CHECK_H5(H5Pset_link_creation_order(fcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
            "link creation order");
    CHECK_H5(H5Pset_attr_creation_order(fcpl, H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED),
            "attribute creation order");
    fapl = H5Pcreate(H5P_FILE_ACCESS);
    CHECK_H5(fapl, "file access properties");
    CHECK_H5(H5Pset_libver_bounds(fapl, H5F_LIBVER_EARLIEST, H5F_LIBVER_V18),
            "file format version");
    s->file = H5Fcreate(path, H5F_ACC_TRUNC, fcpl, fapl);
    CHECK_H5(s->file, "creating the file");

    /* Dimensions with their coordinates, in netCDF's order: x, y first
     * (fixed), then the unlimited time and step. */
    hsize_t hnx = (hsize_t)nx, hny = (hsize_t)ny;
    for (int i = 0; i < nx; i++)
        coord[i] = rp_georef_x(ref, i);
    d_x = make_dataset(s->file, "x", H5T_IEEE_F64LE, 1, &hnx, NULL, NULL, 0);
    CHECK_H5(d_x, "creating x");
    CHECK_H5(H5Dwrite(d_x, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, coord),
            "writing x");
    for (int r = 0; r < ny; r++)
        coord[r] = rp_georef_y(ref, ny - 1 - r); /* north first */
    d_y = make_dataset(s->file, "y", H5T_IEEE_F64LE, 1, &hny, NULL, NULL, 0);
    CHECK_H5(d_y, "creating y");
    CHECK_H5(H5Dwrite(d_y, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, coord),
            "writing y");
    CHECK_H5(H5DSset_scale(d_x, "x"), "making x a dimension");
    CHECK_H5(H5DSset_scale(d_y, "y"), "making y a dimension");
    if (ref->geographic) {
        CHECK_H5(attr_units(d_x, "degrees_east", "longitude of cell centres"), "attributes of x");
        CHECK_H5(attr_str(d_x, "standard_name", "longitude"), "attributes of x");
        CHECK_H5(attr_units(d_y, "degrees_north", "latitude of cell centres"), "attributes of y");
        CHECK_H5(attr_str(d_y, "standard_name", "latitude"), "attributes of y");
    } else {
        CHECK_H5(attr_units(d_x, "m", "x coordinate of cell centres"), "attributes of x");
        CHECK_H5(attr_str(d_x, "standard_name", "projection_x_coordinate"), "attributes of x");
        CHECK_H5(attr_units(d_y, "m", "y coordinate of cell centres"), "attributes of y");
        CHECK_H5(attr_str(d_y, "standard_name", "projection_y_coordinate"), "attributes of y");
    }
    CHECK_H5(attr_str(d_x, "axis", "X"), "attributes of x");
    CHECK_H5(attr_str(d_y, "axis", "Y"), "attributes of y");

    hsize_t zero = 0, unlim = H5S_UNLIMITED, c1 = CHUNK_1D;
    s->d_time = make_dataset(s->file, "time", H5T_IEEE_F64LE, 1, &zero, &unlim, &c1, 0);
    CHECK_H5(s->d_time, "creating time");
    CHECK_H5(H5DSset_scale(s->d_time, "time"), "making time a dimension");
    CHECK_H5(attr_units(s->d_time, "seconds", "time since the start of the run"),
            "attributes of time");
    CHECK_H5(attr_str(s->d_time, "axis", "T"), "attributes of time");
    s->d_step = make_dataset(s->file, "step", H5T_IEEE_F64LE, 1, &zero, &unlim, &c1, 0);
    CHECK_H5(s->d_step, "creating step");
    CHECK_H5(H5DSset_scale(s->d_step, "step"), "making step a dimension");
    CHECK_H5(attr_units(s->d_step, "seconds", "end time of the step since the start of the run"),
            "attributes of step");

    /* CF grid mapping: a scalar variable carrying the CRS, which GDAL
     * and rioxarray read back. */
    if (has_crs) {
        d_crs = make_dataset(s->file, "crs", H5T_STD_I32LE, 0, NULL, NULL, NULL, 0);
        CHECK_H5(d_crs, "creating crs");
        CHECK_H5(attr_str(d_crs, "crs_wkt", ref->crs_wkt), "attributes of crs");
        CHECK_H5(attr_str(d_crs, "spatial_ref", ref->crs_wkt), "attributes of crs");
        CHECK_H5(attr_str(d_crs, "long_name", "coordinate reference system"),
                "attributes of crs");
    }

    /* Fields (time, y, x). */
    hsize_t fdims[3] = {0, hny, hnx}, fmax[3] = {H5S_UNLIMITED, hny, hnx};
    size_t row_bytes = (size_t)nx * sizeof(float);
    size_t rows = MAX_CHUNK_BYTES / row_bytes;
    if (rows < 1)
        rows = 1;
    if (rows > (size_t)ny)
        rows = (size_t)ny;
    hsize_t fchunk[3] = {1, (hsize_t)rows, hnx};
    for (int k = 0; k < (with_flux ? F_N : F_FLUX_X); k++) {
        s->d_field[k] = make_dataset(s->file, field_vars[k].name, H5T_IEEE_F32LE, 3, fdims,
                                     fmax, fchunk, 1);
        CHECK_H5(s->d_field[k], "creating a field");
        CHECK_H5(attr_units(s->d_field[k], field_vars[k].units, field_vars[k].long_name),
                "attributes of a field");
        if (has_crs)
            CHECK_H5(attr_str(s->d_field[k], "grid_mapping", "crs"), "attributes of a field");
        CHECK_H5(H5DSattach_scale(s->d_field[k], s->d_time, 0), "attaching time");
        CHECK_H5(H5DSattach_scale(s->d_field[k], d_y, 1), "attaching y");
        CHECK_H5(H5DSattach_scale(s->d_field[k], d_x, 2), "attaching x");
    }

    /* Per-step records (step). */
    for (int k = 0; k < SV_N; k++) {
        hid_t t = step_vars[k].is_int ? H5T_STD_I32LE : H5T_IEEE_F64LE;
        s->d_sv[k] = make_dataset(s->file, step_vars[k].name, t, 1, &zero, &unlim, &c1, 0);
        CHECK_H5(s->d_sv[k], "creating a step variable");
        CHECK_H5(attr_units(s->d_sv[k], step_vars[k].units, step_vars[k].long_name),
                "attributes of a step variable");
        CHECK_H5(H5DSattach_scale(s->d_sv[k], s->d_step, 0), "attaching step");
    }

    /* Global attributes: provenance and georeferencing. */
    CHECK_H5(attr_str(s->file, "Conventions", "CF-1.8"), "global attributes");
    CHECK_H5(attr_str(s->file, "title", "repose time series"), "global attributes");
    CHECK_H5(attr_str(s->file, "repose_version", version ? version : ""), "global attributes");
    CHECK_H5(attr_str(s->file, "method", method ? method : ""), "global attributes");
    CHECK_H5(attr_str(s->file, "crs_wkt", has_crs ? ref->crs_wkt : ""), "global attributes");
    CHECK_H5(attr_num(s->file, "geotransform", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
                     ref->geotransform, 6), "global attributes");
    CHECK_H5(attr_str(s->file, "job", job_yaml ? job_yaml : ""), "global attributes");
    CHECK_H5(H5Fflush(s->file, H5F_SCOPE_LOCAL), "flushing");
#undef CHECK_H5
    goto done;

h5fail:
    st = h5_fail(err, path, what);
done:
    /* On failure the file is broken and its handles stay open (see
     * series_free); x, y and crs are only needed while creating. */
    if (st == RP_OK && d_crs >= 0 && H5Dclose(d_crs) < 0)
        st = h5_fail(err, path, "closing crs");
    if (st == RP_OK && d_y >= 0 && H5Dclose(d_y) < 0)
        st = h5_fail(err, path, "closing y");
    if (st == RP_OK && d_x >= 0 && H5Dclose(d_x) < 0)
        st = h5_fail(err, path, "closing x");
    if (fapl >= 0)
        H5Pclose(fapl);
    if (fcpl >= 0)
        H5Pclose(fcpl);
    free(coord);
    if (st != RP_OK) {
        int created = s->file >= 0;
        s->broken = created;
        series_free(s);
        if (created)
            remove_if_regular(path);
        return st;
    }
    *out = s;
    return RP_OK;
}

/* ---- reopen (resume) ------------------------------------------------ */

rp_status rp_series_reopen(rp_series **out, const char *path, const rp_georef *ref,
                           long n_step, long n_time, rp_error *err)
{
    *out = NULL;
    H5dont_atexit();
    H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
    rp_series *s = calloc(1, sizeof *s);
    if (!s)
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory reopening <%s>", path);
    s->file = s->d_time = s->d_step = H5I_INVALID_HID;
    for (int k = 0; k < F_N; k++)
        s->d_field[k] = H5I_INVALID_HID;
    for (int k = 0; k < SV_N; k++)
        s->d_sv[k] = H5I_INVALID_HID;
    s->nx = ref->g.nx;
    s->ny = ref->g.ny;
    s->path = strdup(path);
    s->slice = malloc((size_t)s->nx * (size_t)s->ny * sizeof *s->slice);
    rp_status st = RP_OK;
    if (!s->path || !s->slice) {
        series_free(s);
        return rp_fail(err, RP_ERR_INTERNAL, "out of memory reopening <%s>", path);
    }
    s->file = H5Fopen(path, H5F_ACC_RDWR, H5P_DEFAULT);
    if (s->file < 0) {
        series_free(s);
        return h5_fail(err, path, "reopening");
    }
    s->d_time = H5Dopen2(s->file, "time", H5P_DEFAULT);
    s->d_step = H5Dopen2(s->file, "step", H5P_DEFAULT);
    int ok = s->d_time >= 0 && s->d_step >= 0;
    for (int k = 0; k < F_N; k++) /* flux_x and flux_y are absent without the flux */
        if (k == F_DEPTH || H5Lexists(s->file, field_vars[k].name, H5P_DEFAULT) > 0)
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
        rec->volume_in, rec->volume_stored, rec->volume_out, rec->mass_error,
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

rp_status rp_series_append_fields(rp_series *s, double t_s, const float *depth,
                                  const float *flux_x, const float *flux_y,
                                  rp_error *err)
{
    static const hsize_t one[1] = {1};
    const float *src[F_N] = {depth, flux_x, flux_y};
    hsize_t slab[3] = {1, (hsize_t)s->ny, (hsize_t)s->nx};
    size_t nx = (size_t)s->nx;
    hsize_t n = s->n_time;

    if (s->broken)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write <%s>: an earlier write failed",
                       s->path);
    for (int k = 0; k < F_N; k++) {
        if (s->d_field[k] < 0)
            continue; /* a series without the flux */
        if (!src[k])
            return rp_fail(err, RP_ERR_INTERNAL, "<%s>: no %s given", s->path,
                           field_vars[k].name);
        for (int r = 0; r < s->ny; r++) /* file row r is grid row ny-1-r */
            memcpy(s->slice + (size_t)r * nx, src[k] + (size_t)(s->ny - 1 - r) * nx,
                   nx * sizeof *s->slice);
        if (append_at(s->d_field[k], 3, n, slab, H5T_NATIVE_FLOAT, s->slice) < 0)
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
