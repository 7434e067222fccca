"""Forward kinematics of one pose or a batch from a guess, and along a trajectory.

The front end of the continuation FK (:mod:`pm_pin.psus.kinematics.continuation`):
settings and inputs checked, one pose to the compiled kernel's certified Newton
(``pmc_psus_fk``) where the backend is ``"c"``, else (and where the certificate does not
hold) to the continuation with the backend's Newton; a batch to the compiled kernel's
loop or the numpy Newton; every refusal worded here.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NoReturn

import numpy as np
from numpy.typing import ArrayLike

from pm_pin import validate
from pm_pin.core.psus import CODES
from pm_pin.errors import (
    AssemblyModeChange,
    ConvergenceError,
    InvalidArgument,
    NotAssemblable,
)
from pm_pin.psus.conditioning import cond_from_gram
from pm_pin.psus.kinematics.newton import NewtonResult, Rows, Vec3, newton_arrays, rotation_angle
from pm_pin.psus.kinematics.results import (
    DEFAULT_FK_MAX_CONDITION,
    FK_TOL,
    AssemblyMode,
    BoolArray,
    FloatArray,
    _as_rotations,
    _as_travels,
    _first_index,
    _max_condition,
)
from pm_pin.rotations import angle_between

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.core.psus import PsusKernel
    from pm_pin.psus.geometry import Geometry
    from pm_pin.psus.kinematics.continuation import _Config

_NDARRAY, _F64 = np.ndarray, np.dtype(np.float64)
_EYE = np.eye(3)
_GUESS_NOT_ROTATION = CODES["GUESS_NOT_ROTATION"]


def _plain_settings(tol: object, max_iter: object, max_condition: object) -> bool:
    """True for valid settings of the usual types (they then need no further checking)."""
    return (
        type(tol) is float
        and 0.0 < tol < math.inf
        and type(max_iter) is int
        and max_iter >= 1
        and (
            max_condition is None
            or (type(max_condition) is float and 1.0 <= max_condition < math.inf)
        )
    )


class FKMixin:
    """The forward kinematics of :class:`~pm_pin.psus.closed_form.ClosedFormKinematics`."""

    geometry: Geometry
    L: FloatArray
    _kernel: PsusKernel | None

    if TYPE_CHECKING:  # pragma: no cover

        def _newton(
            self, s: list[float], R: Rows, tol: float, max_iter: int, first: Vec3 | None = None
        ) -> NewtonResult: ...

        def _own_config(self, s: list[float], G: Rows) -> _Config: ...

        def _certify(
            self, c: _Config, s: list[float], theta: float, limit: float | None
        ) -> str | None: ...

        def _track(
            self,
            s: list[float],
            c0: _Config,
            tol: float,
            max_iter: int,
            limit: float | None,
            plain: NewtonResult | None = None,
        ) -> NewtonResult: ...

        def fk_all(self, s: ArrayLike, max_condition: float = 1e10) -> list[AssemblyMode]: ...

        def _det_sign(self, R: FloatArray, s: FloatArray) -> int: ...

        def singularity_report(self, R: ArrayLike, s: ArrayLike | None = None) -> object: ...

        def _closure_error(self, R: FloatArray, s: FloatArray) -> FloatArray: ...

    def check_travels(self, s: ArrayLike, tol: float = 1e-9) -> FloatArray:
        """Validate slider travels [m]: finite, shape (..., 3), each inside its rail."""
        v = _as_travels(s)
        length = self.geometry.rail_length
        bad = (v < -tol) | (v > length + tol)
        if np.any(bad):
            index = _first_index(bad)
            i = index[-1]
            raise NotAssemblable(
                i + 1,
                "slider_outside_rail",
                f"slider {i + 1} travel {float(v[index]) * 1e3:.3f} mm is outside its rail "
                f"[0, {float(length[i]) * 1e3:.3f}] mm",
            )
        return v

    def _circles(self, s: FloatArray) -> tuple[FloatArray, FloatArray]:
        """For each leg: w_i = C_i - O1 and k_i with the closure w_i . (R a_i) = k_i."""
        g = self.geometry
        w = g.slider_points(s) - g.center
        ww = np.einsum("...ij,...ij->...i", w, w)
        k = 0.5 * (np.einsum("ij,ij->i", g.a, g.a) + ww - self.L**2)
        return w, k

    def _check_assemblable_legs(self, s: FloatArray) -> None:
        """Each leg alone must be closable: | |a_i| - L | <= |C_i - O1| <= |a_i| + L."""
        g = self.geometry
        w, _ = self._circles(s)
        dist = np.linalg.norm(w, axis=-1)
        ra = np.linalg.norm(g.a, axis=1)
        too_far = dist > ra + self.L + 1e-12
        too_near = dist < np.abs(ra - self.L) - 1e-12
        bad = too_far | too_near
        if np.any(bad):
            index = _first_index(bad)
            i = index[-1]
            what = "farther than" if too_far[index] else "nearer than"
            bound = ra[i] + self.L[i] if too_far[index] else abs(ra[i] - self.L[i])
            raise NotAssemblable(
                i + 1,
                "rod_cannot_reach_platform",
                f"leg {i + 1} cannot close: slider {i + 1} is {float(dist[index]) * 1e3:.3f} mm "
                f"from O1, {what} the {bound * 1e3:.3f} mm a rod of L = {self.L[i] * 1e3:.3f} mm "
                "allows",
            )

    def fk(
        self,
        s: ArrayLike,
        guess: ArrayLike | None = None,
        tol: float = FK_TOL,
        max_iter: int = 30,
        keep_mode: bool = True,
        check: bool = True,
        max_condition: float | None = DEFAULT_FK_MAX_CONDITION,
    ) -> FloatArray:
        """Forward kinematics by Newton's method on SO(3), from ``guess`` (default I).

        Solves f_i(R) = (|A_i - C_i|^2 - L^2) / (2 L) = 0 [m], linearised
        f(exp([d]x) R) ~ f + K d / L, updating R <- exp([d]x) R
        (:mod:`pm_pin.psus.kinematics.newton`). On the ``"c"`` backend one pose is one
        call of the compiled kernel where the certificate holds (a servo loop's guess);
        a batch ``(..., 3)`` is one call for all its poses, or vectorised numpy.

        **Contract.** With ``keep_mode`` (the default) the pose returned is the one
        reached by continuation from the guess: from the guess with its own travels
        (per leg the IK root on the side of ``s``) along the straight travel path to
        ``s``, det K's sign and every leg's IK branch kept all along (each step
        certified, :meth:`_certified`). Where the path meets kappa_II = cond(K) above
        ``max_condition`` (near a type II singularity two modes are close together
        and a guess a fraction of a degree off can lie on the other one's side), it
        is refused (:class:`AssemblyModeChange`, ``reason="near_type2"``; without a
        limit ``"type2_crossing"``), as are a guess with no travels of its own
        (``"guess_unreachable"``) and a leg meeting a type I singularity on the way
        (``"other_mode"``). Where the bound proves plain Newton from the guess lands
        on the path's end (a servo loop's guess), that one solve is the answer.
        ``keep_mode=False`` returns whatever pose plain Newton reaches (with the
        kappa_II check at it); ``max_condition=None`` turns the check off.

        Args:
            s: Slider travels [m], ``(3,)`` or ``(..., 3)``.
            guess: Starting orientation(s), ``(3, 3)`` or ``(..., 3, 3)``: rotations.
            tol: Convergence threshold on max |f_i| [m] (rod-length error).
            max_iter: Iteration cap.
            keep_mode: Refuse a solution in another assembly mode than the guess's.
            check: Check the guess is a rotation (:mod:`pm_pin.validate`);
                pass False only for a guess known to be clean.
            max_condition: Largest kappa_II accepted at the solution, or None.

        Raises:
            NotAssemblable: a slider outside its rail, a leg that cannot close,
                or travels for which the three legs cannot close together.
            ConvergenceError: Newton did not meet ``tol`` from this guess
                although assembly modes exist (the residual is the last
                iterate's, in mm).
            AssemblyModeChange: with ``keep_mode``, the continuation from the guess
                is refused (see the contract).
        """
        if (
            type(s) is _NDARRAY
            and s.shape == (3,)
            and s.dtype == _F64
            and (guess is None or (type(guess) is _NDARRAY and guess.shape == (3, 3)))
            and _plain_settings(tol, max_iter, max_condition)
        ):
            G = _EYE if guess is None else guess
            kernel = self._kernel
            if kernel is not None and keep_mode is True and G.dtype == _F64:
                limit = math.inf if max_condition is None else max_condition
                code, R, _ = kernel.fk(s, G, tol, max_iter, limit, True)
                if R is not None:
                    return R
                if code == _GUESS_NOT_ROTATION and check:
                    validate.rotation(G, "guess")  # words the refusal
                    raise InvalidArgument("guess", "is not a rotation matrix")
            elif check and guess is not None:
                G = validate.rotation(G, "guess")
            return self._fk_one(s.tolist(), G.tolist(), tol, max_iter, keep_mode, max_condition)
        v = _as_travels(s)
        tol = validate.positive(tol, "tol", "m")
        max_iter = validate.integer(max_iter, "max_iter", lo=1)
        if max_condition is not None:
            max_condition = _max_condition(max_condition)
        if v.shape != (3,) or (guess is not None and np.shape(guess) != (3, 3)):
            return self._fk_batch(v, guess, tol, max_iter, keep_mode, check, max_condition)
        G = np.eye(3) if guess is None else _as_rotations(guess, check, "guess")
        return self._fk_one(v.tolist(), G.tolist(), tol, max_iter, keep_mode, max_condition)

    def _fk_one(
        self,
        sl: list[float],
        Gl: Rows,
        tol: float,
        max_iter: int,
        keep_mode: bool,
        max_condition: float | None,
    ) -> FloatArray:
        """The single-pose FK of checked inputs (plain floats): plain Newton from the
        guess, then with ``keep_mode`` the continuation from the guess's own
        configuration (Newton's pose where a bound proves it the same); raises where it
        stops or where the pose is refused."""
        out = self._newton(sl, Gl, tol, max_iter)
        if out.R is None:
            self.check_travels(np.array(sl))  # NaN or off a rail: refused here, in words
        if keep_mode:
            out = self._track(sl, self._own_config(sl, Gl), tol, max_iter, max_condition, out)
        elif out.R is None or (
            max_condition is not None and out.kappa_exceeds(max_condition) is not None
        ):
            self._refuse_fk(sl, Gl, out, tol, max_iter, keep_mode, max_condition)
        return np.array(out.R)

    def _refuse_fk(
        self,
        sl: list[float],
        Gl: list[list[float]],
        out: NewtonResult,
        tol: float,
        max_iter: int,
        keep_mode: bool,
        max_condition: float | None,
    ) -> NoReturn:
        """Raise the error of a single-pose FK whose Newton result ``out`` is refused."""
        if out.R is None:
            self._explain_failure(np.array(sl), out, tol, max_iter)
        kappa = None if max_condition is None else out.kappa_exceeds(max_condition)
        raise AssemblyModeChange(
            None,
            float(angle_between(np.array(Gl), np.array(out.R))),
            math.nan,
            "near_type2",
            f"kappa_II = {kappa:.3g} > max_condition = {max_condition:g}",
        )

    def _explain_failure(self, v: FloatArray, out: NewtonResult, tol: float, it: int) -> NoReturn:
        """Raise the error that says why Newton failed: bad travels, no mode, or the guess."""
        self.check_travels(v)
        self._check_assemblable_legs(v)
        if not self.fk_all(v):  # raises NotAssemblable when no mode exists
            raise AssertionError("unreachable")  # pragma: no cover
        raise ConvergenceError(
            "forward kinematics (Newton) from this guess, although assembly modes exist "
            "(|f| in mm; pass a nearer guess or use fk_all)",
            out.iterations,
            out.residual * 1e3,
            tol * 1e3,
        )

    def _residual(self, R: FloatArray, s: FloatArray) -> float:
        return float(np.max(self._closure_error(R, s)))

    def _fk_batch(
        self,
        s: FloatArray,
        guess: ArrayLike | None,
        tol: float,
        max_iter: int,
        keep_mode: bool = True,
        check: bool = True,
        max_condition: float | None = None,
    ) -> FloatArray:
        """The FK of a batch: each pose as the single-pose FK gives it, the first refused
        named in the error. With ``keep_mode`` on the ``"c"`` backend one call of the
        compiled kernel; else the numpy Newton (:func:`newton_arrays`) for all at once,
        then the continuation where its pose is not certified."""
        v = self.check_travels(s)
        if guess is None:
            batch = v.shape[:-1]
        else:
            G0 = _as_rotations(guess, check, "guess")
            batch = validate.broadcast("s", v[..., 0], "guess", G0[..., 0, 0])
        v = np.ascontiguousarray(np.broadcast_to(v, (*batch, 3)).reshape(-1, 3))
        G = np.eye(3) if guess is None else _as_rotations(guess, check, "guess")
        n = v.shape[0]
        Gn = np.ascontiguousarray(np.broadcast_to(G, (*batch, 3, 3)).reshape(n, 3, 3))
        if keep_mode and self._kernel is not None:
            limit = math.inf if max_condition is None else max_condition
            Rc, code = self._kernel.fk_batch(v, Gn, tol, max_iter, limit, True)
            self._continue_batch(Rc, code == 0, v, Gn, batch, tol, max_iter, max_condition, True)
            return Rc.reshape(*batch, 3, 3)
        res = newton_arrays(self.geometry, v, Gn, tol, max_iter)
        out = np.ascontiguousarray(res.R.transpose(2, 0, 1)).reshape(*batch, 3, 3)
        if keep_mode:  # each pose by continuation from its guess, as a single one
            self._continue_batch(
                out.reshape(n, 3, 3), res.done, v, Gn, batch, tol, max_iter, max_condition
            )
            return out
        vb = v.reshape(*batch, 3)
        done = res.done
        if not np.all(done):
            index = _first_index(~done.reshape(batch))
            try:
                self.fk_all(vb[index])  # raises NotAssemblable when no mode exists
            except NotAssemblable as exc:
                raise NotAssemblable(exc.leg, exc.reason, f"pose {index}: {exc}") from None
            raise ConvergenceError(
                f"forward kinematics (Newton) of pose {index} from its guess, although "
                "assembly modes exist (|f| in mm)",
                max_iter,
                self._residual(out[index], vb[index]) * 1e3,
                tol * 1e3,
            )
        if max_condition is not None:
            K, det = res.K, res.det
            g = [[np.einsum("jn,jn->n", K[a], K[b]) for b in range(3)] for a in range(3)]
            kappa = cond_from_gram(
                g[0][0], g[1][1], g[2][2], g[0][1], g[0][2], g[1][2], np.abs(det)
            )
            near = kappa > max_condition
            if np.any(near):
                index = _first_index(near.reshape(batch))
                raise AssemblyModeChange(
                    None,
                    math.nan,
                    math.nan,
                    "near_type2",
                    f"pose {index}: kappa_II = {float(kappa.reshape(batch)[index]):.3g} > "
                    f"max_condition = {max_condition:g}",
                )
        return out

    def _continue_batch(
        self,
        out: FloatArray,
        done: BoolArray,
        v: FloatArray,
        G: FloatArray,
        batch: tuple[int, ...],
        tol: float,
        max_iter: int,
        max_condition: float | None,
        certified: bool = False,
    ) -> None:
        """Make each pose of a batch FK (rows of ``out``, (n, 3, 3), Newton's where
        ``done``) the one continuation reaches from its guess ``G`` at travels ``v``
        [m] (as the single-pose FK: the Newton pose where certified; ``certified``: the
        poses ``done`` are, by the compiled kernel); an error names the first pose
        refused."""
        for j in range(len(v)):
            sl, Gl = v[j].tolist(), G[j].tolist()
            index = np.unravel_index(j, batch) if batch else ()
            where = f"pose {tuple(int(i) for i in index)}"
            try:
                c0 = self._own_config(sl, Gl)
                if done[j] and certified:
                    continue
                if done[j]:
                    Rj = out[j].tolist()
                    if self._certify(c0, sl, rotation_angle(Gl, Rj), max_condition) is None:
                        continue
                out[j] = self._track(sl, c0, tol, max_iter, max_condition).R
            except AssemblyModeChange as exc:
                detail = f"{where}: {exc.detail}" if exc.detail else where
                raise AssemblyModeChange(
                    None, exc.jump_rad, exc.max_step_rad, exc.reason, detail
                ) from None
            except NotAssemblable as exc:
                raise NotAssemblable(exc.leg, exc.reason, f"{where}: {exc}") from None
            except ConvergenceError as exc:
                raise ConvergenceError(
                    f"forward kinematics of {where} from its guess",
                    exc.iterations,
                    exc.residual,
                    exc.tolerance,
                ) from None

    def fk_trajectory(
        self,
        s: ArrayLike,
        guess: ArrayLike | None = None,
        max_step_rad: float = 0.2,
        max_condition: float = 100.0,
    ) -> FloatArray:
        """Forward kinematics along a trajectory, staying in one assembly mode.

        Each sample starts Newton from the previous sample's pose; the first
        from ``guess`` (default I). If Newton fails or jumps by more than
        ``max_step_rad``, every assembly mode is computed and the nearest to
        the previous pose is taken; if even that is farther than
        ``max_step_rad`` the trajectory has left the mode (too coarse a
        sampling, or a mode that ends) and :class:`AssemblyModeChange` is
        raised naming the sample (``reason="jump"``). A sign change of det K
        between two samples means the motion passes through a type II
        singularity, where the forward kinematics is not unique: that is
        refused too (``reason="type2_crossing"``), however small the step.

        A motion of the platform *through* a type II singularity usually shows
        no sign change in the forward kinematics: the travels fold back there
        (ds/dt = J omega = 0 along the singular direction) and the solution
        that follows them turns back in the working mode, a confident wrong
        pose. So a sample whose condition number kappa_II exceeds
        ``max_condition`` is refused as well (``reason="near_type2"``). A fold
        between two samples farther apart than the region where kappa_II >
        ``max_condition`` (about +-0.9 deg around the paper's torsion
        singularity at the default 100) cannot be seen: sample finer.

        Args:
            s: Slider travels [m], ``(N, 3)``.
            guess: Orientation near the first sample's mode, (3, 3).
            max_step_rad: Largest rotation [rad] allowed between samples, in (0, pi].
            max_condition: Largest kappa_II = cond(K / (R L)) accepted along the motion.

        Returns:
            Orientations ``(N, 3, 3)``.
        """
        v = self.check_travels(s)
        if v.ndim != 2:
            raise InvalidArgument("s", f"a trajectory of travels has shape (N, 3), got {v.shape}")
        max_step_rad = validate.number(max_step_rad, "max_step_rad", "rad", 0.0, math.pi, True)
        max_condition = _max_condition(max_condition)
        prev = np.eye(3) if guess is None else _as_rotations(guess, name="guess")
        out = np.empty((len(v), 3, 3))
        # the guess's side of the singularity: that of its own configuration, from which
        # the first sample is the continuation (as fk); a guess with no travels of its own
        # is judged with the first sample's travels
        sign_prev = 0 if guess is None or not len(v) else self._det_sign(prev, v[0])
        first: NewtonResult | None = None
        if len(v):
            sl0, Gl = v[0].tolist(), prev.tolist()
            try:
                c0 = self._own_config(sl0, Gl)
            except AssemblyModeChange:
                c0 = None
            if c0 is not None:
                sign_prev = 1 if c0.det > 0.0 else -1 if c0.det < 0.0 else 0
                try:
                    first = self._track(sl0, c0, FK_TOL, 30, max_condition)
                except AssemblyModeChange as exc:
                    raise AssemblyModeChange(
                        0, math.nan, max_step_rad, exc.reason, exc.detail
                    ) from None
        for n, sn in enumerate(v):
            if n == 0 and first is not None:
                res = first
            else:
                res = self._newton(sn.tolist(), prev.tolist(), FK_TOL, 30)
            Rn = None if res.R is None else np.array(res.R)
            step = math.inf if Rn is None else float(angle_between(prev, Rn))
            if Rn is not None and step <= max_step_rad and res.end is not None:
                sign = 1 if res.end[0] > 0.0 else -1 if res.end[0] < 0.0 else 0
            else:
                modes = self.fk_all(sn)  # raises NotAssemblable when there is none
                dists = [float(angle_between(prev, m.R)) for m in modes]
                best = int(np.argmin(dists))
                if dists[best] > max_step_rad:
                    raise AssemblyModeChange(n, dists[best], max_step_rad)
                Rn, sign = modes[best].R, modes[best].jacobian_det_sign
            if sign_prev and sign and sign != sign_prev:
                raise AssemblyModeChange(
                    n, float(angle_between(prev, Rn)), max_step_rad, "type2_crossing"
                )
            kappa = float(self.singularity_report(Rn, sn).type2_condition)
            if kappa > max_condition:
                raise AssemblyModeChange(
                    n,
                    float(angle_between(prev, Rn)),
                    max_step_rad,
                    "near_type2",
                    f"kappa_II = {kappa:.3g} > max_condition = {max_condition:g}",
                )
            sign_prev = sign or sign_prev
            prev = Rn
            out[n] = prev
        return out
