/* The importable face of the compiled core: an empty Python module.
 *
 * Setuptools builds pm_pin.core._kinematics as an extension so that pip compiles the
 * core at install time and puts the shared library where `import pm_pin` finds it. The
 * kernels themselves (pmc_*.c, no Python headers) are plain exported C functions in the
 * same library, loaded with ctypes by pm_pin/core/chain.py. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

static struct PyModuleDef pmc_module = {
    PyModuleDef_HEAD_INIT, "_kinematics",
    "The compiled closed-chain kinematics of pm_pin (C functions, loaded with ctypes).", -1,
    NULL, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__kinematics(void) { return PyModule_Create(&pmc_module); }
