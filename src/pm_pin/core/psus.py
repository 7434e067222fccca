"""The 3-PSU/S kernel of the compiled core (``pmc_psus.c``), loaded with ctypes.

The C takes the geometry as a struct (:class:`PsusStruct`, filled from plain arrays by
:func:`psus_struct`), so the one library built at install serves every parameter set:
the batch inverse kinematics, the Newton forward kinematics with its continuation
certificate, ``fk_all``'s polish and the one-motion inverse dynamics' kinematics.
:mod:`pm_pin.psus.kinematics` and :mod:`pm_pin.psus.dynamics` are its users; they
keep the numpy reference of every kernel, which runs where this one does not load.

Where the C sources beside this file differ from those the library was built from (an
edited or mutated source tree, see ``tools/mutate.py``), the kernel is rebuilt from
them with the system's C compiler into a temporary directory, once per process; without
a compiler it is unavailable (:func:`reason` says why) rather than stale.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pm_pin.core import _lib

FloatArray = NDArray[np.float64]

_HERE = Path(__file__).resolve().parent
#: The sources of the kernel: the extension's build is checked against their hash.
SOURCES = ("pmc_psus.h", "pmc_psus.c")

_D, _I = ctypes.c_double, ctypes.c_int

#: Codes of the C (pmc_psus.h), by name.
CODES: dict[str, int] = {
    "OK": 0,
    "IK_NOT_FINITE": -1,
    "IK_ROD_TOO_SHORT": -2,
    "IK_BEFORE_RAIL_START": -3,
    "IK_BEYOND_RAIL_END": -4,
    "FK_JOINT_OUT_OF_RANGE": -11,
    "FK_SINGULAR": -12,
    "FK_NO_CONVERGENCE": -13,
    "FK_OTHER_MODE": -14,
    "GUESS_NOT_ROTATION": -21,
    "GUESS_UNREACHABLE": -22,
    "FK_UNCERTIFIED": -23,
}
#: Causes of a failed certificate (pmc_psus_certify), by code.
CERT_CAUSES = {1: "unique", 2: "branch", 3: "kappa"}
#: Where a batch IK pass stopped (pmc_psus_ik_batch).
BATCH_DONE, BATCH_CHECK, BATCH_NOT_FINITE, BATCH_UNREACHABLE = 0, 1, 2, 3


class PsusStruct(ctypes.Structure):
    """``pmc_psus``: the geometry (see pmc_psus.h for each field's meaning and unit)."""

    _fields_ = (
        ("a", _D * 9),
        ("c", _D * 9),
        ("u", _D * 9),
        ("L", _D * 3),
        ("rail", _D * 3),
        ("branch", _D * 3),
        ("zero", _D * 3),
        ("ik_slack", _D),
        ("travel_slack", _D),
        ("rot_tol", _D),
        ("fk_tol", _D),
        ("fk_max_iter", _I),
        ("home_det_sign", _I),
    )


class PsusDynStruct(ctypes.Structure):
    """``pmc_psus_dyn``: the geometry and the Pinocchio model's layout."""

    _fields_ = (
        ("g", PsusStruct),
        ("QL", _D * 27),
        ("offset", _D * 3),
        ("kmax", _D),
        ("nv", _I),
        ("js", _I * 3),
        ("jp", _I * 3),
        ("ju1", _I * 3),
        ("ju2", _I * 3),
    )


#: ``pmc_psus_newton_out`` as doubles: R (9), K (9), det, lu (3), f2, det0, lu0 (3),
#: residual, then two ints (iterations, same) in the last double's place.
NEWTON_DOUBLES = 29
_R, _K, _DET, _LU, _F2, _DET0, _LU0, _RES = 0, 9, 18, 19, 22, 23, 24, 27
#: ``pmc_psus_config`` as doubles: s, R, K, adj, det, lu, wn, sig1, sig3.
CONFIG_DOUBLES = 39


def psus_struct(
    a: FloatArray,
    c: FloatArray,
    u: FloatArray,
    L: Sequence[float],
    rail: Sequence[float],
    branch: Sequence[float],
    home_det_sign: int,
    *,
    zero: Sequence[float] = (0.0, 0.0, 0.0),
    ik_slack: float = 1e-12,
    travel_slack: float = 1e-9,
    rot_tol: float = 1e-9,
    fk_tol: float = 1e-15,
    fk_max_iter: int = 30,
) -> PsusStruct:
    """The ``pmc_psus`` struct of a geometry: anchors ``a``, c_i = O1 - B_i and rail units
    ``u`` (3, 3) each, rod and rail lengths, branches (-1/+1) and det K's sign at home
    (lengths in one unit: [m] for pm_pin, [mm] for LinuxCNC; the slacks and ``fk_tol``
    in it too)."""
    g = PsusStruct()
    for name, rows in (("a", a), ("c", c), ("u", u)):
        getattr(g, name)[:] = [float(x) for x in np.asarray(rows, dtype=float).ravel()]
    g.L[:] = [float(x) for x in L]
    g.rail[:] = [float(x) for x in rail]
    g.branch[:] = [float(x) for x in branch]
    g.zero[:] = [float(x) for x in zero]
    g.ik_slack, g.travel_slack, g.rot_tol, g.fk_tol = ik_slack, travel_slack, rot_tol, fk_tol
    g.fk_max_iter, g.home_det_sign = int(fk_max_iter), int(home_det_sign)
    return g


def source_hash() -> str:
    """sha256 of the kernel's sources beside this module ("" where they are not there)."""
    h = hashlib.sha256()
    for name in SOURCES:
        path = _HERE / name
        if not path.is_file():
            return ""
        h.update(path.read_bytes())
    return h.hexdigest()


_state: dict[str, object] = {}
_load_lock = threading.Lock()


def _rebuild() -> tuple[ctypes.CDLL | None, str]:
    """The kernel built from the sources beside this module, in a temporary directory."""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        return None, "the C sources differ from the build and no C compiler is found"
    out = Path(tempfile.mkdtemp(prefix="pm_pin_psus_")) / "pmc_psus.so"
    cmd = [cc, "-std=c99", "-O3", "-fno-math-errno", "-shared", "-fPIC"]
    cmd += ["-o", str(out), str(_HERE / "pmc_psus.c"), "-lm"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return None, f"rebuilding the edited C sources failed ({exc})"
    if proc.returncode != 0:
        return None, f"rebuilding the edited C sources failed: {proc.stderr.strip()[:300]}"
    return ctypes.CDLL(str(out)), ""


def _load() -> tuple[ctypes.CDLL | None, str]:
    lib = _lib.library()
    if lib is None:
        return None, _lib.reason()
    try:
        fn = lib.pmc_psus_source_hash
    except AttributeError:
        return None, "the compiled core has no 3-PSU/S kernel (an older build)"
    fn.restype = ctypes.c_char_p
    built = (fn() or b"").decode()
    current = source_hash()
    if current and built != current:
        return _rebuild()
    return lib, ""


def library() -> ctypes.CDLL | None:
    """The library with the 3-PSU/S kernel, or None (see :func:`reason`)."""
    if "lib" not in _state:
        with _load_lock:
            if "lib" not in _state:
                lib, why = _load()
                if lib is not None:
                    sizes = (ctypes.c_int * 4)()
                    lib.pmc_psus_sizes(sizes, 4)
                    want = [ctypes.sizeof(PsusStruct), 8 * NEWTON_DOUBLES]
                    want += [8 * CONFIG_DOUBLES, ctypes.sizeof(PsusDynStruct)]
                    if list(sizes) != want:
                        lib, why = None, f"struct sizes {list(sizes)} != the bindings' {want}"
                _state["reason"] = why
                _state["lib"] = lib
    lib = _state["lib"]
    return lib if isinstance(lib, ctypes.CDLL) else None


def available() -> bool:
    """True where the 3-PSU/S kernel is built and loads."""
    return library() is not None


def reason() -> str:
    """Why the kernel is unavailable ("" when it is loaded)."""
    library()
    return str(_state["reason"])


def _ptr(x: ctypes.Structure | FloatArray | ctypes.c_int) -> ctypes.c_void_p:
    if isinstance(x, np.ndarray):
        return ctypes.c_void_p(x.ctypes.data)
    return ctypes.cast(ctypes.pointer(x), ctypes.c_void_p)


class PsusKernel:
    """The kinematics kernels on one geometry (``pmc_psus``), with their call buffers.

    Safe to share between threads: a lock guards the buffers (ctypes releases the GIL
    in the call).
    """

    def __init__(self, geometry: PsusStruct) -> None:
        lib = library()
        if lib is None:
            raise RuntimeError(f"the compiled 3-PSU/S kernel is unavailable: {reason()}")
        self.struct = geometry
        self._lock = threading.Lock()
        self._g = _ptr(geometry)
        # No argtypes on the per-pose calls: they would convert every argument on each
        # call; the arguments passed are the pointers and ctypes numbers made here.
        self._newton, self._fk = lib.pmc_psus_newton, lib.pmc_psus_fk
        self._newton.restype = self._fk.restype = ctypes.c_int
        self._certify = lib.pmc_psus_certify
        self._certify.restype = ctypes.c_int
        self._own = lib.pmc_psus_own_config
        self._own.restype = ctypes.c_int
        self._batch = lib.pmc_psus_ik_batch
        vp, ssize = ctypes.c_void_p, ctypes.c_ssize_t
        self._batch.argtypes = (vp, vp, ssize, ssize, vp, _I, vp, vp, vp)
        self._batch.restype = ssize
        self._fkb = lib.pmc_psus_fk_batch
        self._fkb.argtypes = (vp, ssize, vp, vp, _D, _I, _D, _I, vp, vp)
        self._fkb.restype = None
        #: call buffers: travels, the guess (row-major), the first step, the output
        self._s = np.zeros(3)
        self._G = np.zeros(9)
        self._G33 = self._G.reshape(3, 3)
        self._first = np.zeros(3)
        self._out = np.zeros(NEWTON_DOUBLES)
        self._ints = self._out[28:].view(np.int32)
        self._cfg = np.zeros(CONFIG_DOUBLES)
        self._leg, self._why = ctypes.c_int(0), ctypes.c_int(0)
        self._p = (_ptr(self._s), _ptr(self._G), _ptr(self._first), _ptr(self._out))
        self._pleg, self._pwhy = ctypes.byref(self._leg), ctypes.byref(self._why)
        self._settings: dict[tuple[float, int, float, bool], tuple[object, ...]] = {}

    def _fk_args(self, tol: float, max_iter: int, limit: float, keep: bool) -> tuple[object, ...]:
        key = (tol, max_iter, limit, keep)
        args = self._settings.get(key)
        if args is None:
            ps, pG, _, pout = self._p
            args = (self._g, ps, pG, _D(tol), _I(max_iter), _D(limit), _I(int(keep)), pout)
            args += (self._pleg, self._pwhy)
            if len(self._settings) < 64:
                self._settings[key] = args
        return args

    def fk(
        self, s: FloatArray, G: FloatArray, tol: float, max_iter: int, limit: float, keep: bool
    ) -> tuple[int, FloatArray | None, FloatArray | None]:
        """``pmc_psus_fk`` of travels ``s`` (3,) from the guess ``G`` (3, 3): the code, the
        pose (3, 3) where the code is 0, else None, and the whole Newton output (29,)
        where it is not 0 (else None)."""
        args = self._fk_args(tol, max_iter, limit, keep)
        with self._lock:
            self._s[:] = s
            self._G33[...] = G
            code: int = self._fk(*args)
            if code == 0:
                R = self._out[:9].reshape(3, 3).copy()
                return 0, R, None
            return code, None, self._out.copy()

    def own_failure(self) -> tuple[int, int]:
        """The leg and cause (1 rod short, 2 off the rail) of the last GUESS_UNREACHABLE."""
        return self._leg.value, self._why.value

    def newton(
        self,
        s: Sequence[float],
        R: Sequence[Sequence[float]],
        first: Sequence[float] | None,
        tol: float,
        max_iter: int,
    ) -> tuple[int, FloatArray]:
        """``pmc_psus_newton``: the code and the output (29,) (see :data:`NEWTON_DOUBLES`)."""
        ps, pG, pf, pout = self._p
        with self._lock:
            self._s[:] = s
            self._G33[...] = R
            if first is not None:
                self._first[:] = first
            code: int = self._newton(
                self._g, ps, pG, None if first is None else pf, _D(tol), _I(max_iter), pout
            )
            return code, self._out.copy()

    def fk_batch(
        self,
        s: FloatArray,
        G: FloatArray,
        tol: float,
        max_iter: int,
        limit: float,
        keep: bool,
    ) -> tuple[FloatArray, NDArray[np.intc]]:
        """``pmc_psus_fk_batch`` of travels (n, 3) from guesses (n, 3, 3): poses and codes."""
        s = np.ascontiguousarray(s, dtype=float)
        G = np.ascontiguousarray(G, dtype=float)
        n = s.shape[0]
        R = np.empty((n, 3, 3))
        code = np.empty(n, dtype=np.intc)
        self._fkb(
            self._g, n, s.ctypes.data, G.ctypes.data, tol, max_iter, limit, int(keep),
            R.ctypes.data, code.ctypes.data,
        )  # fmt: skip
        return R, code

    def ik_batch(
        self,
        X: FloatArray,
        b: FloatArray,
        start: int,
        stop: int,
        check: bool,
        out: FloatArray,
        ok: NDArray[np.bool_] | None,
    ) -> tuple[int, int]:
        """``pmc_psus_ik_batch`` of poses ``start`` to ``stop - 1`` of X (n, 9), C-contiguous,
        branches ``b`` (3,), into ``out`` (n, 3) and ``ok`` (n,) (None: stop at the first
        invalid pose). Returns ``(code, pose)`` where the pass stopped."""
        code = ctypes.c_int(0)
        bb = np.ascontiguousarray(b, dtype=float)
        p = self._batch(
            self._g, bb.ctypes.data, start, stop, X.ctypes.data, int(check), out.ctypes.data,
            None if ok is None else ok.ctypes.data, ctypes.addressof(code),
        )  # fmt: skip
        return code.value, int(p)

    def certify(
        self, config: FloatArray, s: Sequence[float], theta: float, limit: float
    ) -> str | None:
        """``pmc_psus_certify`` of a ``pmc_psus_config`` (39,): None, or the failed bound."""
        cfg = np.ascontiguousarray(config, dtype=float)
        sv = np.array(s, dtype=float)
        code = self._certify(self._g, _ptr(cfg), _ptr(sv), _D(theta), _D(limit))
        return CERT_CAUSES.get(code)

    def own_config(self, s: Sequence[float], G: FloatArray) -> tuple[int, FloatArray, int, int]:
        """``pmc_psus_own_config``: code, the config (39,), the leg and the cause."""
        sv = np.array(s, dtype=float)
        Gv = np.ascontiguousarray(G, dtype=float).ravel()
        cfg = np.zeros(CONFIG_DOUBLES)
        leg, why = ctypes.c_int(0), ctypes.c_int(0)
        code = self._own(
            self._g, _ptr(sv), _ptr(Gv), _ptr(cfg), ctypes.byref(leg), ctypes.byref(why)
        )
        return int(code), cfg, leg.value, why.value


class MotionKernel:
    """The one-motion inverse dynamics' kinematics (``pmc_psus_motion``) of one model.

    Not thread-safe (nor is the Pinocchio data it feeds): it keeps its call buffers,
    and writes q, v, a into ``qva``, the buffer ``pin.rnea`` reads.
    """

    def __init__(self, dyn: PsusDynStruct, qva: FloatArray) -> None:
        lib = library()
        if lib is None:
            raise RuntimeError(f"the compiled 3-PSU/S kernel is unavailable: {reason()}")
        self.struct = dyn
        self._motion, self._project = lib.pmc_psus_motion, lib.pmc_psus_project
        self._motion.restype = ctypes.c_int
        self._project.restype = None
        #: inputs: R (row-major), omega [rad/s], omega_dot [rad/s^2]
        self._in = np.zeros(15)
        self._R, self._w, self._wd = self._in[:9].reshape(3, 3), self._in[9:12], self._in[12:]
        self._qva = qva
        self._out = np.zeros(49)
        self._f = self._out[46:]
        self._tau = np.zeros(qva.shape[0] // 3)
        d, out = _ptr(dyn), _ptr(self._out)
        self._margs = (d, _ptr(self._in), _ptr(qva), out)
        self._pargs = (d, _ptr(self._tau), out)

    def motion(self, R: FloatArray, omega: FloatArray, omega_dot: FloatArray) -> int:
        """Run the kernel on R (3, 3), omega and omega_dot (3,) (float arrays): 0, or the
        ``PMC_PSUS_MOTION_*`` code of why the caller must decide."""
        self._R[...] = R
        self._w[...] = omega
        self._wd[...] = omega_dot
        code: int = self._motion(*self._margs)
        return code

    def project(self, tau: FloatArray) -> FloatArray:
        """Slider forces [N] (3,), f = V^T tau, for the last motion run (code 0)."""
        self._tau[...] = tau
        self._project(*self._pargs)
        return self._f.copy()

    def sdot(self) -> list[float]:
        """Slider rates [m/s] of the last motion run."""
        sd: list[float] = self._out[7:10].tolist()
        return sd

    def state(self) -> tuple[FloatArray, FloatArray]:
        """The last motion's q, v, a (3 nv,) and output (49,): E^-1, sdot, W_k, U factors."""
        return self._qva.copy(), self._out.copy()
