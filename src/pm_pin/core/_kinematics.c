/* The importable face of the compiled core, and its fast entry points.
 *
 * Setuptools builds pm_pin.core._kinematics as an extension so that pip compiles the
 * core at install time and puts the shared library where `import pm_pin` finds it. The
 * kernels themselves (pmc_*.c, no Python headers) are plain exported C functions in the
 * same library, loaded with ctypes by pm_pin/core/chain.py.
 *
 * The two solvers of the hot path are also exposed here as METH_FASTCALL functions
 * (a ctypes call costs about 1 us more): fk / ik take a context (a capsule made by
 * `context`, holding the addresses of a pmc_model, its options, workspace, report and
 * task, all owned by the CoreChain that made it and kept alive by it) and the float64
 * buffers of the call (buffer protocol, C-contiguous, sizes checked here; numpy is not
 * needed to build this file). */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <string.h>

#include "pmc.h"

#define CTX_NAME "pm_pin.core._kinematics.context"

typedef struct ctx {
    const pmc_model *m;
    const pmc_options *opt;
    double *work;
    int *iwork;
    pmc_report *rep;
    pmc_task *task;
} ctx;

static void ctx_free(PyObject *cap) { PyMem_Free(PyCapsule_GetPointer(cap, CTX_NAME)); }

static void *address(PyObject *o)
{
    void *p = PyLong_AsVoidPtr(o);
    if (p == NULL && !PyErr_Occurred())
        PyErr_SetString(PyExc_ValueError, "a null address");
    return p;
}

/* context(model, options, work, iwork, report, task) -> capsule; arguments: addresses */
static PyObject *context(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "context takes 6 addresses");
        return NULL;
    }
    void *p[6];
    for (int i = 0; i < 6; ++i)
        if ((p[i] = address(args[i])) == NULL)
            return NULL;
    ctx *c = PyMem_Malloc(sizeof(ctx));
    if (c == NULL)
        return PyErr_NoMemory();
    c->m = p[0];
    c->opt = p[1];
    c->work = p[2];
    c->iwork = p[3];
    c->rep = p[4];
    c->task = p[5];
    PyObject *cap = PyCapsule_New(c, CTX_NAME, ctx_free);
    if (cap == NULL)
        PyMem_Free(c);
    return cap;
}

/* a C-contiguous float64 buffer of n doubles (writable if asked), else a Python error */
static int get_doubles(PyObject *o, Py_buffer *v, Py_ssize_t n, int writable, const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(o, v, flags) < 0)
        return -1;
    const char *f = v->format;
    if (v->itemsize != sizeof(double) || v->len != n * (Py_ssize_t)sizeof(double) || f == NULL ||
        !(strcmp(f, "d") == 0 || strcmp(f, "<d") == 0 || strcmp(f, "=d") == 0)) {
        PyBuffer_Release(v);
        PyErr_Format(PyExc_ValueError, "%s: %zd float64 values expected", name, n);
        return -1;
    }
    return 0;
}

/* copy n float64 values from a buffer of one or two dimensions, any strides (an IK target:
 * a row of a matrix, a block of a pose), into dst; else a Python error */
static int copy_doubles(PyObject *o, double *dst, Py_ssize_t n, const char *name)
{
    Py_buffer v;
    if (PyObject_GetBuffer(o, &v, PyBUF_STRIDES | PyBUF_FORMAT) < 0)
        return -1;
    const char *f = v.format;
    int ok = v.itemsize == sizeof(double) && v.len == n * (Py_ssize_t)sizeof(double) &&
             f != NULL && (strcmp(f, "d") == 0 || strcmp(f, "<d") == 0 || strcmp(f, "=d") == 0) &&
             (v.ndim == 1 || v.ndim == 2);
    if (ok) {
        const char *base = v.buf;
        Py_ssize_t rows = v.ndim == 2 ? v.shape[0] : 1, cols = v.shape[v.ndim - 1];
        Py_ssize_t rs = v.ndim == 2 ? v.strides[0] : 0, cs = v.strides[v.ndim - 1];
        for (Py_ssize_t i = 0; i < rows; ++i)
            for (Py_ssize_t j = 0; j < cols; ++j)
                memcpy(dst + i * cols + j, base + i * rs + j * cs, sizeof(double));
    }
    PyBuffer_Release(&v);
    if (!ok)
        PyErr_Format(PyExc_ValueError, "%s: %zd float64 values expected", name, n);
    return ok ? 0 : -1;
}

/* the common part of fk / ik. fk: (ctx, qa, guess, out[, options[, keep]]); ik: (ctx,
 * position, rotation, guess, out[, options[, keep]]), position (3) / rotation (3 x 3,
 * any strides) None or copied into the context's task (its kind, joint and frame are set
 * by the caller). options: an address, 0 for the context's; keep: None, or a buffer of nq
 * doubles that a converged solution is copied into as well (left alone by a failed
 * solve). */
static PyObject *solve(PyObject *const *args, Py_ssize_t nargs, int fk)
{
    int o = fk ? 0 : 1; /* ik has one argument more before the guess */
    if (nargs < 4 + o || nargs > 6 + o) {
        PyErr_SetString(PyExc_TypeError, fk ? "takes (context, qa, guess, out[, options[, keep]])"
                                            : "takes (context, position, rotation, guess, out"
                                              "[, options[, keep]])");
        return NULL;
    }
    ctx *c = PyCapsule_GetPointer(args[0], CTX_NAME);
    if (c == NULL)
        return NULL;
    const pmc_options *opt = c->opt;
    if (nargs >= 5 + o) {
        void *p = PyLong_AsVoidPtr(args[4 + o]);
        if (p == NULL && PyErr_Occurred())
            return NULL;
        if (p != NULL)
            opt = p;
    }
    const pmc_model *m = c->m;
    Py_buffer in = {0}, guess, out, keep = {0};
    int with_keep = nargs == 6 + o && args[5 + o] != Py_None;
    if (fk) {
        if (get_doubles(args[1], &in, m->nactuated, 0, "actuated values") < 0)
            return NULL;
    } else {
        for (int k = 0; k < 2; ++k) { /* position, rotation: into the task */
            if (args[1 + k] == Py_None)
                continue;
            if (copy_doubles(args[1 + k], k ? c->task->rotation : c->task->position, k ? 9 : 3,
                             k ? "rotation" : "position") < 0)
                return NULL;
        }
    }
    if (get_doubles(args[2 + o], &guess, m->nq, 0, "guess") < 0)
        goto fail_in;
    if (get_doubles(args[3 + o], &out, m->nq, 1, "out") < 0)
        goto fail_guess;
    if (out.buf == guess.buf || (fk && out.buf == in.buf)) {
        PyErr_SetString(PyExc_ValueError, "out must not be an input");
        goto fail_out;
    }
    if (with_keep && get_doubles(args[5 + o], &keep, m->nq, 1, "keep") < 0)
        goto fail_out;
    int status = fk ? pmc_fk(m, in.buf, guess.buf, opt, c->work, c->iwork, out.buf, c->rep)
                    : pmc_ik(m, c->task, guess.buf, opt, c->work, c->iwork, out.buf, c->rep);
    if (with_keep) {
        if (status == PMC_OK)
            memmove(keep.buf, out.buf, (size_t)m->nq * sizeof(double));
        PyBuffer_Release(&keep);
    }
    PyBuffer_Release(&out);
    PyBuffer_Release(&guess);
    if (fk)
        PyBuffer_Release(&in);
    return PyLong_FromLong(status);
fail_out:
    PyBuffer_Release(&out);
fail_guess:
    PyBuffer_Release(&guess);
fail_in:
    if (fk)
        PyBuffer_Release(&in);
    return NULL;
}

/* fk(ctx, qa, guess, out[, options[, keep]]) -> status: pmc_fk into out */
static PyObject *fk(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    return solve(args, nargs, 1);
}

/* ik(ctx, position, rotation, guess, out[, options[, keep]]) -> status: pmc_ik of the
 * context's task into out */
static PyObject *ik(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    return solve(args, nargs, 0);
}

static PyMethodDef pmc_methods[] = {
    {"context", (PyCFunction)(void (*)(void))context, METH_FASTCALL,
     "context(model, options, work, iwork, report, task): a capsule of those addresses"},
    {"fk", (PyCFunction)(void (*)(void))fk, METH_FASTCALL,
     "fk(context, qa, guess, out[, options[, keep]]) -> status of pmc_fk, q into out "
     "(and into keep where it converged)"},
    {"ik", (PyCFunction)(void (*)(void))ik, METH_FASTCALL,
     "ik(context, position, rotation, guess, out[, options[, keep]]) -> status of pmc_ik of "
     "the context's task (position, rotation: None or copied into it)"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef pmc_module = {
    PyModuleDef_HEAD_INIT, "_kinematics",
    "The compiled closed-chain kinematics of pm_pin (C functions, loaded with ctypes; fk and "
    "ik: the fast entry points of the solvers).",
    -1, pmc_methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__kinematics(void) { return PyModule_Create(&pmc_module); }
