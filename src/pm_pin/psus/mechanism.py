"""The :class:`Mechanism` facade: one object per parameter set.

It holds the parameters and geometry and hands out the closed-form kinematics
(inverse and forward, Jacobians, singularities); the Pinocchio model is built
on first use by :meth:`Mechanism.pinocchio`.
"""

from __future__ import annotations

from functools import cached_property
from typing import TYPE_CHECKING, Literal, overload

from numpy.typing import ArrayLike

from pm_pin.psus.closed_form import (
    DEFAULT_FK_MAX_CONDITION,
    DEFAULT_MAX_CONDITION,
    FK_TOL,
    AssemblyMode,
    BoolArray,
    ClosedFormKinematics,
    FloatArray,
    IKResult,
    SingularityReport,
)
from pm_pin.psus.geometry import Geometry
from pm_pin.psus.kinematics.backend import Backend
from pm_pin.psus.params import MechanismParams

if TYPE_CHECKING:  # pragma: no cover
    from pm_pin.psus.dynamics import Dynamics, RailFriction
    from pm_pin.psus.model import PsusModel
    from pm_pin.psus.workspace.limits import LimitEvaluator, WorkspaceLimits


class Mechanism:
    """The 3-PSU/S rotational parallel mechanism of one parameter set.

    Args:
        params: Geometry, working mode and inertias; default: the paper's Table 1.
        backend: Which code runs the kinematics and the one-motion inverse dynamics:
            ``"auto"`` (default: the compiled core where it is built, else numpy),
            ``"c"`` (the compiled core; refused where it is not built) or ``"python"``
            (the numpy reference). :attr:`backend` says which runs.

    Example::

        mech = Mechanism()
        s = mech.ik(rotation_xyz(0.1, 0.0, 0.0))   # slider travels [m]
    """

    def __init__(self, params: MechanismParams | None = None, backend: Backend = "auto") -> None:
        self.params = MechanismParams() if params is None else params
        self.geometry: Geometry = self.params.geometry
        self.kinematics = ClosedFormKinematics(self.geometry, self.params.ik_branch, backend)

    @property
    def backend(self) -> str:
        """``"c"`` where the compiled core runs the kinematics (batch IK, FK, ``fk_all``'s
        polish) and the one-motion inverse dynamics, ``"python"`` where numpy does."""
        return self.kinematics.backend

    def __repr__(self) -> str:
        p = self.params
        return (
            f"Mechanism(d={p.d * 1e3:g} mm, r={p.r * 1e3:g} mm, L={p.L * 1e3:g} mm, "
            f"h1={p.h1 * 1e3:g} mm, h2={p.h2 * 1e3:g} mm, R={p.R * 1e3:g} mm)"
        )

    # -------------------------------------------------------------- inverse
    @overload
    def ik(
        self,
        R: ArrayLike,
        branch: int | ArrayLike | None = ...,
        on_unreachable: Literal["raise"] = ...,
        check: bool = ...,
    ) -> FloatArray: ...

    @overload
    def ik(
        self,
        R: ArrayLike,
        branch: int | ArrayLike | None = ...,
        *,
        on_unreachable: Literal["mask"],
        check: bool = ...,
    ) -> tuple[FloatArray, BoolArray]: ...

    def ik(
        self,
        R: ArrayLike,
        branch: int | ArrayLike | None = None,
        on_unreachable: Literal["raise", "mask"] = "raise",
        check: bool = True,
    ) -> FloatArray | tuple[FloatArray, BoolArray]:
        """Slider travels [m] ``(..., 3)`` for orientations ``(..., 3, 3)``.

        ``check=False`` skips the rotation check of R (for hot loops whose input
        is known to be clean). See :meth:`pm_pin.psus.closed_form.ClosedFormKinematics.ik`.
        """
        return self.kinematics.ik(R, branch, on_unreachable=on_unreachable, check=check)  # type: ignore[call-overload,no-any-return]

    def ik_status(self, R: ArrayLike, branch: int | ArrayLike | None = None) -> IKResult:
        """IK with a per-leg :class:`~pm_pin.psus.closed_form.LegStatus`; never raises for reach."""
        return self.kinematics.ik_status(R, branch)

    @overload
    def jacobian(
        self,
        R: ArrayLike,
        s: ArrayLike | None = ...,
        max_condition: float = ...,
        on_singular: Literal["raise"] = ...,
    ) -> FloatArray: ...

    @overload
    def jacobian(
        self,
        R: ArrayLike,
        s: ArrayLike | None = ...,
        max_condition: float = ...,
        *,
        on_singular: Literal["flag"],
    ) -> tuple[FloatArray, BoolArray]: ...

    def jacobian(
        self,
        R: ArrayLike,
        s: ArrayLike | None = None,
        max_condition: float = DEFAULT_MAX_CONDITION,
        on_singular: Literal["raise", "flag"] = "raise",
    ) -> FloatArray | tuple[FloatArray, BoolArray]:
        """Actuation Jacobian [m/rad], ds/dt = J omega (omega in the world frame).

        See :meth:`pm_pin.psus.closed_form.ClosedFormKinematics.jacobian`.
        """
        return self.kinematics.jacobian(R, s, max_condition, on_singular=on_singular)  # type: ignore[call-overload]

    def jacobian_inverse(
        self, R: ArrayLike, s: ArrayLike | None = None, max_condition: float = DEFAULT_MAX_CONDITION
    ) -> FloatArray:
        """omega = J^-1 ds/dt [rad/m]."""
        return self.kinematics.jacobian_inverse(R, s, max_condition)

    def singularity_report(self, R: ArrayLike, s: ArrayLike | None = None) -> SingularityReport:
        """Type I / type II condition numbers and the sign of det K."""
        return self.kinematics.singularity_report(R, s)

    # -------------------------------------------------------------- forward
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
        """One orientation for travels ``s`` [m], by continuation from ``guess`` (default I).

        ``tol`` is the largest rod-length error accepted [m]; ``max_iter`` the
        iteration cap of each Newton solve. With ``keep_mode`` the pose is the end of
        the straight travel path from the guess's own travels, followed in its
        assembly mode; a path that meets kappa_II > ``max_condition`` (None: no
        limit), or a guess with no travels of its own, raises
        :class:`~pm_pin.errors.AssemblyModeChange`. See
        :meth:`pm_pin.psus.closed_form.ClosedFormKinematics.fk`.
        """
        return self.kinematics.fk(s, guess, tol, max_iter, keep_mode, check, max_condition)

    def fk_all(self, s: ArrayLike) -> list[AssemblyMode]:
        """Every real assembly mode for travels ``s`` [m] (3,).

        See :meth:`pm_pin.psus.closed_form.ClosedFormKinematics.fk_all`.
        """
        return self.kinematics.fk_all(s)

    def fk_trajectory(
        self,
        s: ArrayLike,
        guess: ArrayLike | None = None,
        max_step_rad: float = 0.2,
        max_condition: float = 100.0,
    ) -> FloatArray:
        """FK along travels ``(N, 3)`` [m], staying in the assembly mode of ``guess``.

        See :meth:`pm_pin.psus.closed_form.ClosedFormKinematics.fk_trajectory`.
        """
        return self.kinematics.fk_trajectory(s, guess, max_step_rad, max_condition)

    def servo_fk(self, s: ArrayLike, guess: ArrayLike) -> FloatArray:
        """Forward kinematics for a servo loop: one pose, warm from the previous one.

        :meth:`fk` with its defaults: on the ``"c"`` backend one call of the compiled
        kernel (Newton from the guess and the certificate that its pose is the
        continuation's end; a few microseconds), with the same contract and refusals.

        Args:
            s: Slider travels [m], (3,).
            guess: The previous orientation, (3, 3).
        """
        return self.kinematics.fk(s, guess)

    # ------------------------------------------------------------- pinocchio
    @cached_property
    def _pinocchio(self) -> PsusModel:
        from pm_pin.psus.model import PsusModel

        return PsusModel.from_params(self.params)

    def pinocchio(self) -> PsusModel:
        """The Pinocchio closed-chain model of this mechanism (built once, on first call)."""
        return self._pinocchio

    @cached_property
    def _dynamics(self) -> Dynamics:
        from pm_pin.psus.dynamics import Dynamics

        return Dynamics(self.pinocchio(), self.kinematics)

    def dynamics(self) -> Dynamics:
        """Inverse and forward dynamics on the Pinocchio model (built once, on first call)."""
        return self._dynamics

    def orientation_evaluator(self, limits: WorkspaceLimits | None = None) -> LimitEvaluator:
        """The paper's classifier of orientations with ``limits`` (default
        :class:`~pm_pin.psus.workspace.WorkspaceLimits`): what the searches of
        :mod:`pm_pin.orientation_workspace` run on when given this mechanism."""
        from pm_pin.psus.workspace.limits import LimitEvaluator

        return LimitEvaluator(self, limits)

    def inverse_dynamics(
        self,
        R: ArrayLike,
        omega: ArrayLike | float = 0.0,
        omega_dot: ArrayLike | float = 0.0,
        friction: RailFriction | None = None,
    ) -> FloatArray:
        """Slider forces [N] (positive towards D_i), (..., 3), for platform motions.

        ``omega`` [rad/s] and ``omega_dot`` [rad/s^2] are in the world frame;
        with both zero the forces hold the pose against gravity. See
        :class:`pm_pin.psus.dynamics.Dynamics`.
        """
        return self._dynamics.inverse_dynamics(R, omega, omega_dot, friction)
