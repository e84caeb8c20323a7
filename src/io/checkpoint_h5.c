/* checkpoint_h5.c - checkpoints as small HDF5 files; see checkpoint.h.
 *
 * Layout: datasets `h` and `state` (float64), scalar attributes named as
 * the fields of rp_checkpoint_meta, and string attributes `job` and
 * `method`.  Float64 throughout, so a resumed run continues from exactly
 * the numbers the interrupted one had. */
#include "repose/io/checkpoint.h"

#include <hdf5.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define N_META 12
static const char *meta_names[N_META] = {
    "step", "t_s", "next_out_s", "volume_in", "volume_out", "mass_error_max_abs",
    "iterations_total", "steps_not_converged", "iterations_max", "wall_seconds", "snapshots",
    "volume_lost",
};

static void pack(const rp_checkpoint_meta *m, double v[N_META])
{
    v[0] = (double)m->step; v[1] = m->t_s; v[2] = m->next_out_s; v[3] = m->volume_in;
    v[4] = m->volume_out; v[5] = m->mass_error_max_abs; v[6] = (double)m->iterations_total;
    v[7] = (double)m->steps_not_converged; v[8] = m->iterations_max; v[9] = m->wall_seconds;
    v[10] = (double)m->snapshots; v[11] = m->volume_lost;
}

static void unpack(const double v[N_META], rp_checkpoint_meta *m)
{
    m->step = (long)v[0]; m->t_s = v[1]; m->next_out_s = v[2]; m->volume_in = v[3];
    m->volume_out = v[4]; m->mass_error_max_abs = v[5]; m->iterations_total = (long)v[6];
    m->steps_not_converged = (long)v[7]; m->iterations_max = (int)v[8]; m->wall_seconds = v[9];
    m->snapshots = (long)v[10]; m->volume_lost = v[11];
}

static int put_str(hid_t obj, const char *name, const char *s)
{
    hid_t t = H5Tcopy(H5T_C_S1), sp = H5Screate(H5S_SCALAR), a = -1;
    int rc = -1;
    if (t >= 0 && sp >= 0 && H5Tset_size(t, strlen(s) + 1) >= 0 &&
        (a = H5Acreate2(obj, name, t, sp, H5P_DEFAULT, H5P_DEFAULT)) >= 0 &&
        H5Awrite(a, t, s) >= 0)
        rc = 0;
    if (a >= 0 && H5Aclose(a) < 0) rc = -1;
    if (sp >= 0) H5Sclose(sp);
    if (t >= 0) H5Tclose(t);
    return rc;
}

static char *get_str(hid_t obj, const char *name)
{
    hid_t a = H5Aopen(obj, name, H5P_DEFAULT);
    if (a < 0)
        return NULL;
    hid_t t = H5Aget_type(a);
    size_t n = t >= 0 ? H5Tget_size(t) : 0;
    char *s = n ? calloc(n + 1, 1) : NULL;
    hid_t mt = H5Tcopy(H5T_C_S1);
    if (s && (H5Tset_size(mt, n) < 0 || H5Aread(a, mt, s) < 0)) {
        free(s);
        s = NULL;
    }
    H5Tclose(mt);
    if (t >= 0) H5Tclose(t);
    H5Aclose(a);
    return s;
}

/* A vector with a Fletcher-32 checksum on its chunks, so that a flipped
 * bit is an error on reading, not a state no run computed.  (An empty
 * vector has no chunk to check.) */
static int put_vec(hid_t f, const char *name, const double *v, size_t n)
{
    hsize_t dim = n, chunk = n < ((size_t)1 << 20) ? n : ((size_t)1 << 20);
    hid_t sp = H5Screate_simple(1, &dim, NULL), d = -1, dcpl = H5Pcreate(H5P_DATASET_CREATE);
    int rc = -1;
    if (dcpl >= 0 && n > 0 &&
        (H5Pset_chunk(dcpl, 1, &chunk) < 0 || H5Pset_fletcher32(dcpl) < 0)) {
        H5Pclose(dcpl);
        dcpl = -1;
    }
    if (sp >= 0 && dcpl >= 0 &&
        (d = H5Dcreate2(f, name, H5T_IEEE_F64LE, sp, H5P_DEFAULT, dcpl, H5P_DEFAULT)) >= 0 &&
        (n == 0 || H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v) >= 0))
        rc = 0;
    if (d >= 0 && H5Dclose(d) < 0) rc = -1;
    if (dcpl >= 0) H5Pclose(dcpl);
    if (sp >= 0) H5Sclose(sp);
    return rc;
}

static int get_vec(hid_t f, const char *name, double *v, size_t n)
{
    hid_t d = H5Dopen2(f, name, H5P_DEFAULT);
    if (d < 0)
        return -1;
    hid_t sp = H5Dget_space(d);
    hsize_t dim = 0;
    int rc = -1; /* -1: another size; -2: the data do not read back (checksum) */
    if (sp >= 0 && H5Sget_simple_extent_dims(sp, &dim, NULL) == 1 && dim == n)
        rc = n == 0 || H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v) >= 0 ? 0
                                                                                         : -2;
    if (sp >= 0) H5Sclose(sp);
    H5Dclose(d);
    return rc;
}

rp_status rp_checkpoint_write(const char *path, const rp_checkpoint_meta *meta,
                              const char *job_yaml, const char *method, const double *h,
                              size_t n, const double *state, size_t m, rp_error *err)
{
    char tmp[4200];
    snprintf(tmp, sizeof tmp, "%s.partial", path);
    H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
    /* the 1.8 file format checksums object headers, and so the attributes
     * that hold the step, the time and the volumes */
    hid_t fapl = H5Pcreate(H5P_FILE_ACCESS);
    if (fapl >= 0 && H5Pset_libver_bounds(fapl, H5F_LIBVER_V18, H5F_LIBVER_LATEST) < 0) {
        H5Pclose(fapl);
        fapl = -1;
    }
    hid_t f = fapl >= 0 ? H5Fcreate(tmp, H5F_ACC_TRUNC, H5P_DEFAULT, fapl) : -1;
    if (fapl >= 0)
        H5Pclose(fapl);
    if (f < 0)
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write checkpoint <%s>", tmp);
    double v[N_META];
    pack(meta, v);
    int bad = put_vec(f, "h", h, n) || put_vec(f, "state", state, m) ||
              put_str(f, "job", job_yaml) || put_str(f, "method", method);
    hid_t sp = H5Screate(H5S_SCALAR);
    for (int k = 0; k < N_META && !bad; k++) {
        hid_t a = H5Acreate2(f, meta_names[k], H5T_IEEE_F64LE, sp, H5P_DEFAULT, H5P_DEFAULT);
        bad = a < 0 || H5Awrite(a, H5T_NATIVE_DOUBLE, &v[k]) < 0;
        if (a >= 0 && H5Aclose(a) < 0)
            bad = 1;
    }
    H5Sclose(sp);
    if (H5Fclose(f) < 0)
        bad = 1;
    if (bad || rename(tmp, path) != 0) {
        remove(tmp);
        return rp_fail(err, RP_ERR_OUTPUT, "cannot write checkpoint <%s>", path);
    }
    return RP_OK;
}

rp_status rp_checkpoint_read(const char *path, const char *job_yaml, const char *method,
                             rp_checkpoint_meta *meta, double *h, size_t n, double *state,
                             size_t m, rp_error *err)
{
    H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
    hid_t f = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    if (f < 0) {
        if (access(path, F_OK) == 0)
            return rp_fail(err, RP_ERR_INPUT, "checkpoint <%s> cannot be read: damaged or not a "
                           "repose checkpoint", path);
        return rp_fail(err, RP_ERR_INPUT, "no checkpoint to resume from <%s>", path);
    }
    rp_status st = RP_OK;
    char *job = get_str(f, "job"), *meth = get_str(f, "method");
    double v[N_META];
    if (!job || !meth)
        st = rp_fail(err, RP_ERR_INPUT, "checkpoint <%s> is unreadable", path);
    else if (strcmp(job, job_yaml) != 0)
        st = rp_fail(err, RP_ERR_INPUT,
                     "checkpoint <%s> was written for another job (the resolved job differs); "
                     "run without --resume to start again", path);
    else if (strcmp(meth, method) != 0)
        st = rp_fail(err, RP_ERR_INPUT, "checkpoint <%s> was written by method %s, not %s", path,
                     meth, method);
    for (int k = 0; k < N_META && st == RP_OK; k++) {
        hid_t a = H5Aopen(f, meta_names[k], H5P_DEFAULT);
        if (a < 0 || H5Aread(a, H5T_NATIVE_DOUBLE, &v[k]) < 0)
            st = rp_fail(err, RP_ERR_INPUT, "checkpoint <%s> lacks <%s>", path, meta_names[k]);
        if (a >= 0)
            H5Aclose(a);
    }
    int vh = st == RP_OK ? get_vec(f, "h", h, n) : 0;
    int vs = st == RP_OK && vh == 0 ? get_vec(f, "state", state, m) : 0;
    if (vh == -2 || vs == -2)
        st = rp_fail(err, RP_ERR_INPUT, "checkpoint <%s> is damaged: its %s fails its checksum",
                     path, vh == -2 ? "surface h" : "solver state");
    else if (vh || vs)
        st = rp_fail(err, RP_ERR_INPUT, "checkpoint <%s> does not fit this DEM and method", path);
    if (st == RP_OK)
        unpack(v, meta);
    free(job);
    free(meth);
    H5Fclose(f);
    return st;
}
