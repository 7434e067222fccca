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
    const pmc_task *task;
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

/* the common part of fk / ik: (ctx, input, guess, out[, options[, keep]]); options: an
 * address, 0 for the context's; keep: None, or a buffer of nq doubles that a converged
 * solution is copied into as well (left alone by a failed solve) */
static PyObject *solve(PyObject *const *args, Py_ssize_t nargs, int fk)
{
    if (nargs < 4 || nargs > 6) {
        PyErr_SetString(PyExc_TypeError,
                        "takes (context, input, guess, out[, options[, keep]])");
        return NULL;
    }
    ctx *c = PyCapsule_GetPointer(args[0], CTX_NAME);
    if (c == NULL)
        return NULL;
    const pmc_options *opt = c->opt;
    if (nargs >= 5) {
        void *p = PyLong_AsVoidPtr(args[4]);
        if (p == NULL && PyErr_Occurred())
            return NULL;
        if (p != NULL)
            opt = p;
    }
    const pmc_model *m = c->m;
    Py_buffer in = {0}, guess, out, keep = {0};
    int with_in = fk, with_keep = nargs == 6 && args[5] != Py_None;
    if (with_in && get_doubles(args[1], &in, m->nactuated, 0, "actuated values") < 0)
        return NULL;
    if (get_doubles(args[2], &guess, m->nq, 0, "guess") < 0)
        goto fail_in;
    if (get_doubles(args[3], &out, m->nq, 1, "out") < 0)
        goto fail_guess;
    if (out.buf == guess.buf || (with_in && out.buf == in.buf)) {
        PyErr_SetString(PyExc_ValueError, "out must not be an input");
        goto fail_out;
    }
    if (with_keep && get_doubles(args[5], &keep, m->nq, 1, "keep") < 0)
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
    if (with_in)
        PyBuffer_Release(&in);
    return PyLong_FromLong(status);
fail_out:
    PyBuffer_Release(&out);
fail_guess:
    PyBuffer_Release(&guess);
fail_in:
    if (with_in)
        PyBuffer_Release(&in);
    return NULL;
}

/* fk(ctx, qa, guess, out[, options[, keep]]) -> status: pmc_fk into out */
static PyObject *fk(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    return solve(args, nargs, 1);
}

/* ik(ctx, None, guess, out[, options[, keep]]) -> status: pmc_ik of the context's task */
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
     "ik(context, None, guess, out[, options[, keep]]) -> status of pmc_ik of the "
     "context's task"},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef pmc_module = {
    PyModuleDef_HEAD_INIT, "_kinematics",
    "The compiled closed-chain kinematics of pm_pin (C functions, loaded with ctypes; fk and "
    "ik: the fast entry points of the solvers).",
    -1, pmc_methods, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__kinematics(void) { return PyModule_Create(&pmc_module); }
