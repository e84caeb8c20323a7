/* test_series.c - the HDF5 time series (series_h5.c): layout, values,
 * north-up storage, coordinates, netCDF-4 readability and failures.
 *
 * A 3 x 2 grid (non-square, so a swapped x/y shows), 3 steps and 2
 * snapshots are written, then read back with the plain HDF5 API and, when
 * the netCDF tools are installed, with ncdump.
 */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <hdf5.h>

#include "repose/io/series.h"
#include "test_util.h"

enum { NX = 3, NY = 2 };

static const char *crs = "LOCAL_CS[\"repose test\",UNIT[\"metre\",1]]";

static void make_ref(rp_georef *ref)
{
    static const double gt[6] = {100.0, 10.0, 0.0, 500.0, 0.0, -20.0};
    memset(ref, 0, sizeof *ref);
    ref->g.nx = NX;
    ref->g.ny = NY;
    ref->g.dx = 10.0;
    ref->g.dy = 20.0;
    memcpy(ref->geotransform, gt, sizeof gt);
    ref->crs_wkt = (char *)crs;
}

/* rp_series_create with the options of a water run from 2024-06-01T12:00Z,
 * with flux, fill NaN. */
static rp_status create_series(rp_series **s, const char *path, const rp_georef *ref,
                               const char *job, const char *method, const char *version,
                               rp_error *err)
{
    rp_series_opts o = {.ref = ref, .job_yaml = job, .method = method, .version = version,
                        .commit = "abc1234", .start_utc = "2024-06-01T12:00:00Z",
                        .with_flux = 1, .water = 1, .fill = NAN};
    return rp_series_create(s, path, &o, err);
}

/* Grid-order field value: identifies field f, snapshot t, cell (i, j). */
static float fval(int f, int t, int i, int j)
{
    return (float)(1000 * f + 100 * t + 10 * j + i);
}

static void write_series(const char *path, const char *job)
{
    rp_georef ref;
    make_ref(&ref);
    rp_series *s = NULL;
    rp_error err = {0};
    if (create_series(&s, path, &ref, job, "alg", "0.1.0", &err) != RP_OK)
        fail_msg("create: %s", err.msg);
    float fields[3][NX * NY];
    int snap = 0;
    for (int n = 1; n <= 3; n++) {
        rp_step_record r = {
            .t_s = n, .volume_in = 10.0 * n, .volume_stored = 9.0 * n,
            .volume_out = 1.0 * n, .mass_error = 1e-9 * n, .lake_area = 100.0 * n,
            .lake_count = n + 1, .iterations = 7 * n, .residual = 1e-4 / n,
            .wall_seconds = 0.5 * n,
        };
        assert_int_equal(rp_series_append_step(s, &r, &err), RP_OK);
        if (n == 1 || n == 3) {
            for (int f = 0; f < 3; f++)
                for (int j = 0; j < NY; j++)
                    for (int i = 0; i < NX; i++)
                        fields[f][j * NX + i] = fval(f, snap, i, j);
            assert_int_equal(rp_series_append_fields(s, n, fields[0], fields[1], fields[2], &err),
                             RP_OK);
            snap++;
        }
    }
    assert_int_equal(rp_series_close(s, &err), RP_OK);
}

static int setup(void **state)
{
    (void)state;
    return tu_dir_make("series");
}

static int teardown(void **state)
{
    (void)state;
    return tu_dir_remove();
}

/* ---- reading back with HDF5 ------------------------------------------ */

static void read_doubles(hid_t f, const char *name, double *v, hsize_t expect_n)
{
    hid_t d = H5Dopen2(f, name, H5P_DEFAULT);
    assert_true(d >= 0);
    hid_t sp = H5Dget_space(d);
    assert_int_equal(H5Sget_simple_extent_ndims(sp), 1);
    hsize_t n = 0;
    H5Sget_simple_extent_dims(sp, &n, NULL);
    assert_int_equal(n, expect_n);
    assert_true(H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v) >= 0);
    /* every variable has units and long_name */
    assert_true(H5Aexists(d, "units") > 0);
    assert_true(H5Aexists(d, "long_name") > 0);
    H5Sclose(sp);
    H5Dclose(d);
}

static void read_str_attr(hid_t obj, const char *name, char *buf, size_t size)
{
    hid_t a = H5Aopen(obj, name, H5P_DEFAULT);
    assert_true(a >= 0);
    hid_t t = H5Aget_type(a);
    assert_int_equal(H5Tget_class(t), H5T_STRING);
    assert_false(H5Tis_variable_str(t));
    size_t len = H5Tget_size(t);
    assert_true(len <= size);
    assert_true(H5Aread(a, t, buf) >= 0);
    buf[len - 1] = '\0';
    H5Tclose(t);
    H5Aclose(a);
}

static void test_layout_and_values(void **state)
{
    (void)state;
    char path[512];
    snprintf(path, sizeof path, "%s/series.h5", tu_dir);
    write_series(path, "dem: dem.tif\ntime:\n  end: 3 s\n");

    H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
    hid_t f = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    assert_true(f >= 0);

    double x[NX], y[NY], t[2], step[3], v[3];
    read_doubles(f, "x", x, NX);
    read_doubles(f, "y", y, NY);
    for (int i = 0; i < NX; i++)
        assert_true(x[i] == 105.0 + 10.0 * i);
    assert_true(y[0] == 490.0); /* north first */
    assert_true(y[1] == 470.0);
    read_doubles(f, "time", t, 2);
    assert_true(t[0] == 1.0 && t[1] == 3.0);
    read_doubles(f, "step", step, 3);
    for (int n = 0; n < 3; n++)
        assert_true(step[n] == n + 1);
    read_doubles(f, "volume_in", v, 3);
    for (int n = 0; n < 3; n++)
        assert_true(v[n] == 10.0 * (n + 1));
    read_doubles(f, "residual", v, 3);
    assert_true(v[1] == 1e-4 / 2);
    read_doubles(f, "wall_seconds", v, 3);
    assert_true(v[2] == 1.5);
    read_doubles(f, "lake_count", v, 3);
    assert_true(v[0] == 2.0 && v[2] == 4.0);

    hid_t d = H5Dopen2(f, "iterations", H5P_DEFAULT);
    hid_t ty = H5Dget_type(d);
    assert_int_equal(H5Tget_class(ty), H5T_INTEGER);
    assert_int_equal(H5Tget_size(ty), 4);
    H5Tclose(ty);
    int it[3];
    assert_true(H5Dread(d, H5T_NATIVE_INT, H5S_ALL, H5S_ALL, H5P_DEFAULT, it) >= 0);
    assert_int_equal(it[2], 21);
    H5Dclose(d);

    const char *fields[3] = {"depth", "flux_x", "flux_y"};
    for (int k = 0; k < 3; k++) {
        d = H5Dopen2(f, fields[k], H5P_DEFAULT);
        assert_true(d >= 0);
        hid_t sp = H5Dget_space(d);
        hsize_t dims[3], maxd[3];
        assert_int_equal(H5Sget_simple_extent_dims(sp, dims, maxd), 3);
        assert_int_equal(dims[0], 2);
        assert_int_equal(dims[1], NY);
        assert_int_equal(dims[2], NX);
        assert_true(maxd[0] == H5S_UNLIMITED);
        ty = H5Dget_type(d);
        assert_int_equal(H5Tget_class(ty), H5T_FLOAT);
        assert_int_equal(H5Tget_size(ty), 4);
        H5Tclose(ty);
        float got[2][NY][NX];
        assert_true(H5Dread(d, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, got) >= 0);
        for (int s = 0; s < 2; s++)
            for (int r = 0; r < NY; r++)
                for (int i = 0; i < NX; i++)
                    assert_true(got[s][r][i] == fval(k, s, i, NY - 1 - r));
        /* chunked per time slice, compressed when deflate is there */
        hid_t dcpl = H5Dget_create_plist(d);
        hsize_t chunk[3];
        assert_int_equal(H5Pget_chunk(dcpl, 3, chunk), 3);
        assert_true(chunk[0] == 1 && chunk[1] == NY && chunk[2] == NX);
        if (H5Zfilter_avail(H5Z_FILTER_DEFLATE) > 0) {
            unsigned flags, cd[4];
            size_t ncd = 4;
            assert_true(H5Pget_filter_by_id2(dcpl, H5Z_FILTER_DEFLATE, &flags, &ncd, cd, 0, NULL,
                                             NULL) >= 0);
            assert_int_equal(cd[0], 1); /* DEFLATE_LEVEL */
        }
        H5Pclose(dcpl);
        char buf[256];
        read_str_attr(d, "units", buf, sizeof buf);
        assert_string_equal(buf, k == 0 ? "m" : "m2 s-1");
        read_str_attr(d, "grid_mapping", buf, sizeof buf);
        assert_string_equal(buf, "crs");
        H5Sclose(sp);
        H5Dclose(d);
    }

    char buf[4096];
    read_str_attr(f, "Conventions", buf, sizeof buf);
    assert_string_equal(buf, "CF-1.8");
    read_str_attr(f, "crs_wkt", buf, sizeof buf);
    assert_string_equal(buf, crs);
    read_str_attr(f, "method", buf, sizeof buf);
    assert_string_equal(buf, "alg");
    read_str_attr(f, "repose_version", buf, sizeof buf);
    assert_string_equal(buf, "0.1.0");
    read_str_attr(f, "job", buf, sizeof buf);
    assert_string_equal(buf, "dem: dem.tif\ntime:\n  end: 3 s\n");
    hid_t a = H5Aopen(f, "geotransform", H5P_DEFAULT);
    double gt[6];
    assert_true(H5Aread(a, H5T_NATIVE_DOUBLE, gt) >= 0);
    assert_true(gt[0] == 100.0 && gt[5] == -20.0);
    H5Aclose(a);
    assert_true(H5Fclose(f) >= 0);
}

/* ---- netCDF readers -------------------------------------------------- */

static int have_ncdump(void)
{
    return system("command -v ncdump >/dev/null 2>&1") == 0;
}

/* Run `ncdump args path`, returning its exit status and its output. */
static int run_ncdump(const char *args, const char *path, char **out)
{
    char cmd[1200], txt[600];
    snprintf(txt, sizeof txt, "%s/ncdump.txt", tu_dir);
    snprintf(cmd, sizeof cmd, "ncdump %s '%s' >'%s' 2>&1", args, path, txt);
    int rc = system(cmd);
    FILE *fp = fopen(txt, "r");
    assert_non_null(fp);
    fseek(fp, 0, SEEK_END);
    long n = ftell(fp);
    fseek(fp, 0, SEEK_SET);
    *out = calloc((size_t)n + 1, 1);
    assert_non_null(*out);
    assert_int_equal(fread(*out, 1, (size_t)n, fp), (size_t)n);
    fclose(fp);
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

static void test_ncdump_reads_it(void **state)
{
    (void)state;
    if (!have_ncdump()) {
        print_message("skipped: ncdump not installed (netcdf-bin)\n");
        skip();
    }
    char path[512];
    snprintf(path, sizeof path, "%s/series_nc.h5", tu_dir);
    write_series(path, "dem: \"dem.tif\"\n");
    char *out = NULL;
    int rc = run_ncdump("-h", path, &out);
    if (rc != 0)
        fail_msg("ncdump -h exited %d:\n%s", rc, out);
    const char *expect[] = {
        "time = UNLIMITED ; // (2 currently)",
        "step = UNLIMITED ; // (3 currently)",
        "y = 2 ;",
        "x = 3 ;",
        "double x(x) ;",
        "double y(y) ;",
        "double time(time) ;",
        "float depth(time, y, x) ;",
        "float flux_x(time, y, x) ;",
        "float flux_y(time, y, x) ;",
        "depth:units = \"m\" ;",
        "double volume_in(step) ;",
        "int lake_count(step) ;",
        "int iterations(step) ;",
        "mass_error:units = \"1\" ;",
        ":Conventions = \"CF-1.8\" ;",
        ":repose_version = \"0.1.0\" ;",
        ":geotransform = 100., 10., 0., 500., 0., -20. ;",
    };
    for (size_t k = 0; k < sizeof expect / sizeof *expect; k++)
        if (!strstr(out, expect[k]))
            fail_msg("ncdump -h lacks <%s>:\n%s", expect[k], out);
    free(out);

    rc = run_ncdump("-v step,y", path, &out);
    if (rc != 0)
        fail_msg("ncdump -v exited %d:\n%s", rc, out);
    if (!strstr(out, "step = 1, 2, 3 ;") || !strstr(out, "y = 490, 470 ;"))
        fail_msg("ncdump -v step,y:\n%s", out);
    free(out);

    rc = run_ncdump("-v depth", path, &out);
    assert_int_equal(rc, 0);
    /* snapshot 0, north row (j = 1) first: 10 11 12, then j = 0: 0 1 2 */
    if (!strstr(out, "10, 11, 12,\n  0, 1, 2,"))
        fail_msg("ncdump -v depth:\n%s", out);
    free(out);
}

/* ---- sizes and failures ---------------------------------------------- */

static void test_large_job_attribute(void **state)
{
    (void)state;
    size_t n = 200000; /* beyond the 64 KB of a compact attribute */
    char *job = malloc(n + 1);
    assert_non_null(job);
    for (size_t k = 0; k < n; k++)
        job[k] = (k % 80 == 79) ? '\n' : (char)('a' + k % 26);
    job[n] = '\0';
    char path[512];
    snprintf(path, sizeof path, "%s/bigjob.h5", tu_dir);
    write_series(path, job);
    hid_t f = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    assert_true(f >= 0);
    char *buf = malloc(n + 1);
    read_str_attr(f, "job", buf, n + 1);
    assert_string_equal(buf, job);
    H5Fclose(f);
    if (have_ncdump()) {
        char *out = NULL;
        assert_int_equal(run_ncdump("-h", path, &out), 0);
        free(out);
    }
    free(buf);
    free(job);
}

static void test_failures(void **state)
{
    (void)state;
    rp_georef ref;
    make_ref(&ref);
    rp_series *s = (rp_series *)1;
    rp_error err = {0};
    const char *bad = "/nonexistent_repose_dir/series.h5";
    assert_int_equal(create_series(&s, bad, &ref, "", "alg", "0.1.0", &err), RP_ERR_OUTPUT);
    assert_null(s);
    assert_non_null(strstr(err.msg, "cannot write </nonexistent_repose_dir/series.h5>: "));

    /* Not a regular file (a device, a folder): refused before HDF5 is
     * asked, and nothing is removed. */
    struct stat sb;
    const char *not_files[2] = {"/dev/full", tu_dir};
    for (int k = 0; k < 2; k++) {
        if (stat(not_files[k], &sb) != 0)
            continue;
        mode_t mode = sb.st_mode;
        assert_int_equal(create_series(&s, not_files[k], &ref, "", "alg", "0.1.0", &err),
                         RP_ERR_OUTPUT);
        assert_null(s);
        assert_non_null(strstr(err.msg, not_files[k]));
        assert_non_null(strstr(err.msg, "not a regular file"));
        assert_int_equal(stat(not_files[k], &sb), 0);
        assert_int_equal(sb.st_mode, mode);
    }
    assert_int_equal(rp_series_close(NULL, &err), RP_OK);
}

/* The disk fills up after the file was created (a file size limit gives
 * EFBIG): an append or the close reports an output error, and the process
 * lives on (HDF5 1.10 used to crash at exit after a failed close). */
static void test_disk_fills_mid_run(void **state)
{
    (void)state;
    enum { BX = 300, BY = 200 };
    rp_georef ref;
    make_ref(&ref);
    ref.g.nx = BX;
    ref.g.ny = BY;
    float *f = malloc((size_t)BX * BY * sizeof *f);
    assert_non_null(f);
    unsigned u = 1;
    for (int k = 0; k < BX * BY; k++) {
        u = u * 1103515245u + 12345u; /* incompressible enough */
        f[k] = (float)(u >> 8);
    }
    char path[512];
    snprintf(path, sizeof path, "%s/full.h5", tu_dir);
    struct rlimit old, lim;
    assert_int_equal(getrlimit(RLIMIT_FSIZE, &old), 0);
    lim = old;
    lim.rlim_cur = 100000; /* room for the header and a snapshot or so */
    void (*prev)(int) = signal(SIGXFSZ, SIG_IGN);
    assert_int_equal(setrlimit(RLIMIT_FSIZE, &lim), 0);

    rp_series *s = NULL;
    rp_error err = {0};
    rp_status st = create_series(&s, path, &ref, "", "alg", "0.1.0", &err);
    assert_int_equal(st, RP_OK);
    int n = 0;
    for (; n < 10 && st == RP_OK; n++)
        st = rp_series_append_fields(s, n, f, f, f, &err);
    rp_error cerr = {0};
    rp_status cst = rp_series_close(s, &cerr);

    assert_int_equal(setrlimit(RLIMIT_FSIZE, &old), 0);
    signal(SIGXFSZ, prev);
    assert_int_equal(st, RP_ERR_OUTPUT);
    assert_true(n < 10);
    assert_non_null(strstr(err.msg, path));
    assert_non_null(strstr(err.msg, "File too large"));
    assert_int_equal(cst, RP_ERR_OUTPUT);
    assert_non_null(strstr(cerr.msg, path));
    free(f);
}

static void test_one_cell(void **state)
{
    (void)state;
    rp_georef ref;
    make_ref(&ref);
    ref.g.nx = ref.g.ny = 1;
    ref.crs_wkt = (char *)"";
    char path[512];
    snprintf(path, sizeof path, "%s/one.h5", tu_dir);
    rp_series *s = NULL;
    rp_error err = {0};
    assert_int_equal(create_series(&s, path, &ref, NULL, NULL, NULL, &err), RP_OK);
    float z = 2.5f;
    assert_int_equal(rp_series_append_fields(s, 0.0, &z, &z, &z, &err), RP_OK);
    assert_int_equal(rp_series_close(s, &err), RP_OK);
    hid_t f = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    assert_true(f >= 0);
    assert_int_equal(H5Lexists(f, "crs", H5P_DEFAULT), 0); /* no CRS, no grid mapping */
    float got = 0;
    hid_t d = H5Dopen2(f, "depth", H5P_DEFAULT);
    assert_true(H5Dread(d, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, &got) >= 0);
    assert_true(got == 2.5f);
    H5Dclose(d);
    H5Fclose(f);
    if (have_ncdump()) {
        char *out = NULL;
        assert_int_equal(run_ncdump("-h", path, &out), 0);
        assert_non_null(strstr(out, "step = UNLIMITED ; // (0 currently)"));
        free(out);
    }
}

/* A field of several chunk bands (1 MB of rows each: 437 rows of 600
 * cells, the last band short) is written band by band: every value lands
 * at its place, north row first, in each of two snapshots. */
static void test_many_bands(void **state)
{
    (void)state;
    enum { MX = 600, MY = 1000 };
    rp_georef ref;
    make_ref(&ref);
    ref.g.nx = MX;
    ref.g.ny = MY;
    ref.crs_wkt = (char *)"";
    size_t n = (size_t)MX * MY;
    float *f = malloc(n * sizeof *f), *got = malloc(2 * n * sizeof *got);
    assert_non_null(f);
    assert_non_null(got);
    char path[512];
    snprintf(path, sizeof path, "%s/bands.h5", tu_dir);
    rp_series *s = NULL;
    rp_error err = {0};
    assert_int_equal(create_series(&s, path, &ref, NULL, NULL, NULL, &err), RP_OK);
    for (int t = 0; t < 2; t++) {
        for (size_t k = 0; k < n; k++)
            f[k] = (float)k + 0.5f * (float)t;
        assert_int_equal(rp_series_append_fields(s, t, f, f, f, &err), RP_OK);
    }
    assert_int_equal(rp_series_close(s, &err), RP_OK);
    hid_t h = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    assert_true(h >= 0);
    hid_t d = H5Dopen2(h, "flux_y", H5P_DEFAULT);
    assert_true(H5Dread(d, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, got) >= 0);
    H5Dclose(d);
    H5Fclose(h);
    for (int t = 0; t < 2; t++)
        for (int r = 0; r < MY; r++)
            for (int i = 0; i < MX; i++) {
                size_t k = (size_t)(MY - 1 - r) * MX + (size_t)i; /* file row r: grid row MY-1-r */
                assert_true(got[(size_t)t * n + (size_t)r * MX + (size_t)i] ==
                            (float)k + 0.5f * (float)t);
            }
    free(f);
    free(got);
}

/* The CF attributes: time coordinates from time.start, bounds, fill
 * values, grid mapping of a UTM CRS with its projection parameters. */
static void test_cf_attributes(void **state)
{
    (void)state;
    rp_georef ref;
    make_ref(&ref);
    ref.crs_wkt = (char *)"PROJCS[\"WGS 84 / UTM zone 33N\",GEOGCS[\"WGS 84\",DATUM[\"WGS_1984\","
                          "SPHEROID[\"WGS 84\",6378137,298.257223563]],PRIMEM[\"Greenwich\",0],"
                          "UNIT[\"degree\",0.0174532925199433]],PROJECTION[\"Transverse_Mercator\"],"
                          "PARAMETER[\"latitude_of_origin\",0],PARAMETER[\"central_meridian\",15],"
                          "PARAMETER[\"scale_factor\",0.9996],PARAMETER[\"false_easting\",500000],"
                          "PARAMETER[\"false_northing\",0],UNIT[\"metre\",1],"
                          "AUTHORITY[\"EPSG\",\"32633\"]]";
    char path[512];
    snprintf(path, sizeof path, "%s/cf.h5", tu_dir);
    rp_series *s = NULL;
    rp_error err = {0};
    rp_series_opts o = {.ref = &ref, .start_utc = "2024-06-01T12:00:00Z", .with_flux = 1,
                        .water = 1, .fill = -9999.0f};
    assert_int_equal(rp_series_create(&s, path, &o, &err), RP_OK);
    float depth[NX * NY] = {0, 1, -9999.0f, 3, 4, 5};
    rp_step_record r = {.t_s = 60, .volume_in = 2, .volume_stored = 1, .volume_out = 0.5,
                        .volume_lost = 0.5, .lake_count = 1};
    assert_int_equal(rp_series_append_step(s, &r, &err), RP_OK);
    assert_int_equal(rp_series_append_fields(s, 60, depth, depth, depth, &err), RP_OK);
    assert_int_equal(rp_series_close(s, &err), RP_OK);

    hid_t f = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    assert_true(f >= 0);
    char buf[4096];
    hid_t d = H5Dopen2(f, "time", H5P_DEFAULT);
    read_str_attr(d, "units", buf, sizeof buf);
    assert_string_equal(buf, "seconds since 2024-06-01T12:00:00Z");
    read_str_attr(d, "calendar", buf, sizeof buf);
    assert_string_equal(buf, "standard");
    read_str_attr(d, "standard_name", buf, sizeof buf);
    assert_string_equal(buf, "time");
    H5Dclose(d);
    d = H5Dopen2(f, "x", H5P_DEFAULT);
    read_str_attr(d, "bounds", buf, sizeof buf);
    assert_string_equal(buf, "x_bnds");
    H5Dclose(d);
    double xb[NX][2];
    d = H5Dopen2(f, "x_bnds", H5P_DEFAULT);
    assert_true(H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, xb) >= 0);
    assert_true(xb[0][0] == 100.0 && xb[0][1] == 110.0 && xb[2][1] == 130.0);
    H5Dclose(d);
    d = H5Dopen2(f, "depth", H5P_DEFAULT);
    float fill = 0;
    hid_t a = H5Aopen(d, "_FillValue", H5P_DEFAULT);
    assert_true(H5Aread(a, H5T_NATIVE_FLOAT, &fill) >= 0);
    assert_true(fill == -9999.0f);
    H5Aclose(a);
    read_str_attr(d, "standard_name", buf, sizeof buf);
    assert_string_equal(buf, "flood_water_thickness");
    H5Dclose(d);
    d = H5Dopen2(f, "crs", H5P_DEFAULT);
    read_str_attr(d, "grid_mapping_name", buf, sizeof buf);
    assert_string_equal(buf, "transverse_mercator");
    double v = 0;
    a = H5Aopen(d, "longitude_of_central_meridian", H5P_DEFAULT);
    assert_true(H5Aread(a, H5T_NATIVE_DOUBLE, &v) >= 0 && v == 15.0);
    H5Aclose(a);
    a = H5Aopen(d, "scale_factor_at_central_meridian", H5P_DEFAULT);
    assert_true(H5Aread(a, H5T_NATIVE_DOUBLE, &v) >= 0 && v == 0.9996);
    H5Aclose(a);
    a = H5Aopen(d, "false_easting", H5P_DEFAULT);
    assert_true(H5Aread(a, H5T_NATIVE_DOUBLE, &v) >= 0 && v == 500000.0);
    H5Aclose(a);
    int epsg = 0;
    a = H5Aopen(d, "epsg_code", H5P_DEFAULT);
    assert_true(H5Aread(a, H5T_NATIVE_INT, &epsg) >= 0 && epsg == 32633);
    H5Aclose(a);
    H5Dclose(d);
    H5Fclose(f);

    rp_step_table t;
    assert_int_equal(rp_series_read_steps(path, &t, &err), RP_OK);
    assert_int_equal(t.n, 1);
    assert_true(t.t_s[0] == 60.0 && t.v[3][0] == 0.5);
    assert_string_equal(rp_series_step_var(3, NULL), "volume_lost");
    rp_step_table_free(&t);
}

/* output.flux: false: the series has no flux variables, and the rest is
 * whole; it reopens (resume) without them. */
static void test_without_flux(void **state)
{
    (void)state;
    rp_georef ref;
    make_ref(&ref);
    char path[512];
    snprintf(path, sizeof path, "%s/noflux.h5", tu_dir);
    rp_series *s = NULL;
    rp_error err = {0};
    rp_series_opts o = {.ref = &ref, .with_flux = 0, .water = 0, .fill = NAN};
    assert_int_equal(rp_series_create(&s, path, &o, &err), RP_OK);
    float z[NX * NY] = {0};
    assert_int_equal(rp_series_append_fields(s, 1.0, z, NULL, NULL, &err), RP_OK);
    assert_int_equal(rp_series_close(s, &err), RP_OK);
    assert_int_equal(rp_series_reopen(&s, path, &ref, 0, 0, 1, &err), RP_OK);
    assert_int_equal(rp_series_append_fields(s, 2.0, z, NULL, NULL, &err), RP_OK);
    assert_int_equal(rp_series_close(s, &err), RP_OK);
    hid_t f = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    assert_true(f >= 0);
    assert_int_equal(H5Lexists(f, "flux_x", H5P_DEFAULT), 0);
    assert_true(H5Lexists(f, "depth", H5P_DEFAULT) > 0);
    hid_t d = H5Dopen2(f, "depth", H5P_DEFAULT);
    assert_int_equal(H5Aexists(d, "standard_name"), 0); /* sand: CF has no name for it */
    H5Dclose(d);
    H5Fclose(f);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_layout_and_values),
        cmocka_unit_test(test_ncdump_reads_it),
        cmocka_unit_test(test_large_job_attribute),
        cmocka_unit_test(test_failures),
        cmocka_unit_test(test_disk_fills_mid_run),
        cmocka_unit_test(test_one_cell),
        cmocka_unit_test(test_many_bands),
        cmocka_unit_test(test_cf_attributes),
        cmocka_unit_test(test_without_flux),
    };
    /* No H5close(): the file broken by test_disk_fills_mid_run is left
     * open on purpose, and shutting HDF5 1.10 down over it would crash
     * (see series_free in series_h5.c). */
    return cmocka_run_group_tests(tests, setup, teardown);
}
