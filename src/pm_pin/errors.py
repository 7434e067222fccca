"""Exceptions raised by pm_pin.

One class per failure; each carries the values that explain it, so a caller
can act on them without parsing the message. Every class derives from
:class:`PmPinError`; those caused by bad input also derive from
:class:`ValueError`.
"""

from __future__ import annotations


class PmPinError(Exception):
    """Base class of every error pm_pin raises on purpose."""


class InvalidParameters(PmPinError, ValueError):
    """A mechanism parameter is out of range or makes an unbuildable mechanism.

    Attributes:
        parameter: Name of the offending parameter (as in :class:`MechanismParams`,
            or the key as written in a parameter file).
        reason: What is wrong with it, in words a designer can act on.
        file: The parameter file it came from, or ``None``.
    """

    def __init__(self, parameter: str, reason: str, file: str | None = None) -> None:
        self.parameter = parameter
        self.reason = reason
        self.file = file
        where = f" in {file}" if file else ""
        super().__init__(f"invalid parameter {parameter!r}{where}: {reason}")


class InvalidArgument(PmPinError, ValueError):
    """A function argument that is not what it claims: not a rotation, NaN, wrong shape.

    Attributes:
        argument: The argument's name (as in the signature, or the flag on the command line).
        reason: What is wrong with it.
    """

    def __init__(self, argument: str, reason: str) -> None:
        self.argument = argument
        self.reason = reason
        super().__init__(f"{argument} {reason}")


class UnreachablePose(PmPinError, ValueError):
    """A platform orientation that a leg cannot reach.

    Attributes:
        leg: Leg number, 1..3.
        reason: ``"rod_too_short"`` (the rod cannot meet its rail),
            ``"before_rail_start"`` (slider would sit below B_i) or
            ``"beyond_rail_end"`` (slider would sit past D_i).
        excess_m: By how much the limit is exceeded [m].
        index: Batch index of the first offending pose (``()`` for one pose).
        detail: The explanation, without the leg and index prefix.
    """

    def __init__(
        self, leg: int, reason: str, excess_m: float, message: str, index: tuple[int, ...] = ()
    ) -> None:
        self.leg = leg
        self.reason = reason
        self.excess_m = excess_m
        self.index = index
        self.detail = message
        where = f" (pose {index})" if index else ""
        super().__init__(f"leg {leg} cannot reach{where}: {message}")


class SingularConfiguration(PmPinError):
    """The pose is at or too near a singularity for the requested quantity.

    Attributes:
        kind: ``"type I"`` (serial: a rod perpendicular to its rail, the
            slider rate blows up) or ``"type II"`` (parallel: the platform can
            move with the sliders locked).
        leg: The leg concerned, 1..3 (type I); for type II the leg whose row
            of K (its rod's moment arm about O1) is smallest, 1..3, or 0 when
            no single leg stands out (a continuum of assembly modes).
        condition_number: The measure that crossed the threshold.
        threshold: The threshold it crossed.
        axis: For type II, the unit axis (world frame) about which the platform
            can turn with the sliders locked; ``None`` for type I.
    """

    def __init__(
        self,
        kind: str,
        leg: int,
        condition_number: float,
        threshold: float,
        axis: tuple[float, float, float] | None = None,
        index: tuple[int, ...] = (),
    ) -> None:
        self.kind = kind
        self.leg = leg
        self.condition_number = condition_number
        self.threshold = threshold
        self.axis = axis
        self.index = index
        where = f" at pose {index}" if index else ""
        if kind == "type I":
            detail = (
                f"rod {leg} is nearly perpendicular to its rail "
                f"(condition number {condition_number:.3g} > {threshold:.3g})"
            )
        else:
            ax = "" if axis is None else " about axis ({:.3f}, {:.3f}, {:.3f})".format(*axis)
            who = f"; leg {leg} contributes least" if leg else ""
            detail = (
                f"the platform can turn{ax} with the sliders locked "
                f"(condition number {condition_number:.3g} > {threshold:.3g}{who})"
            )
        super().__init__(f"{kind} singularity{where}: {detail}")


class NotAssemblable(PmPinError, ValueError):
    """Slider travels for which the mechanism cannot be assembled.

    Attributes:
        leg: The leg that cannot close, 1..3, or 0 when no single leg is to blame
            (every leg can close on its own but not all three together).
        reason: Short code, e.g. ``"rod_cannot_reach_platform"``,
            ``"slider_outside_rail"``, ``"no_common_pose"``.
    """

    def __init__(self, leg: int, reason: str, message: str) -> None:
        self.leg = leg
        self.reason = reason
        super().__init__(message)


class AssemblyModeChange(PmPinError):
    """A solution or a trajectory in another assembly mode than the one asked for.

    Attributes:
        sample: Index of the trajectory sample where it happened (``None`` for
            a single forward kinematics call).
        jump_rad: Rotation [rad] from the previous pose (or the guess) to the
            pose found; NaN when not measured.
        max_step_rad: The largest rotation allowed between samples [rad]; NaN
            when no step limit applies.
        reason: ``"jump"`` (the nearest mode is too far from the previous
            pose), ``"type2_crossing"`` (the sign of det K changes between two
            samples: the motion passes through a type II singularity), ``"near_type2"``
            (a sample's condition number kappa_II exceeds the threshold: near a type II
            singularity the travels cannot tell the modes apart, and a motion through it
            folds back in the forward kinematics), ``"other_mode"`` (Newton converged
            to a pose of another assembly mode than the guess's: another sign of det K or
            another IK branch; or, followed from the guess, a leg's IK branch would change
            on the way) or ``"guess_unreachable"`` (the guess has no slider travels of its
            own, so it names no assembly mode to keep).
    """

    def __init__(
        self,
        sample: int | None,
        jump_rad: float,
        max_step_rad: float,
        reason: str = "jump",
        detail: str = "",
    ) -> None:
        self.sample = sample
        self.jump_rad = jump_rad
        self.max_step_rad = max_step_rad
        self.reason = reason
        self.detail = detail
        where = "" if sample is None else f"sample {sample}: "
        if reason == "jump":
            text = (
                f"the nearest assembly mode is {jump_rad:.3g} rad from the previous pose "
                f"(> {max_step_rad:.3g} rad allowed): the trajectory crosses a type II "
                "singularity or is sampled too coarsely"
            )
        elif reason == "near_type2":
            text = (
                "the motion passes so near a type II singularity that the forward kinematics "
                "cannot tell the assembly mode from the slider travels"
            )
        elif reason == "type2_crossing":
            before = "the guess" if not sample else "the previous sample"
            text = (
                f"the sign of det K changes from {before}: the motion passes through a type II "
                "singularity, where the forward kinematics is not unique"
            )
        elif reason == "guess_unreachable":
            text = (
                "the guess is not a configuration of the machine (no slider travels of its "
                "own), so it names no assembly mode to keep: pass a reachable guess, or use "
                "fk_all for every mode"
            )
        else:
            text = "the forward kinematics converged to another assembly mode than the guess's"
        super().__init__(where + text + (f" ({detail})" if detail else ""))


class ConvergenceError(PmPinError):
    """An iterative solver stopped before meeting its tolerance.

    Attributes:
        iterations: Iterations used.
        residual: Final residual norm, in the solver's units (stated in the message).
        tolerance: The tolerance it had to meet.

    ``detail`` replaces the message's "residual > tolerance" where that comparison is
    not the stopping test (a least squares, whose residual is not driven to zero).
    """

    def __init__(
        self,
        what: str,
        iterations: int,
        residual: float,
        tolerance: float,
        detail: str | None = None,
    ) -> None:
        self.iterations = iterations
        self.residual = residual
        self.tolerance = tolerance
        tail = detail or f"residual {residual:.3g} > tolerance {tolerance:.3g}"
        super().__init__(f"{what} did not converge in {iterations} iterations: {tail}")


class JointLimitViolation(PmPinError, ValueError):
    """A solution that puts a joint outside its limits.

    Attributes:
        joint: The joint's name.
        value: Its value [m] or [rad].
        lower, upper: Its limits [m] or [rad].
    """

    def __init__(self, joint: str, value: float, lower: float, upper: float) -> None:
        self.joint = joint
        self.value = value
        self.lower = lower
        self.upper = upper
        side = "below its lower" if value < lower else "above its upper"
        super().__init__(
            f"joint {joint!r} would sit at {value:.6g}, {side} limit "
            f"[{lower:.6g}, {upper:.6g}] (m or rad)"
        )


class DescriptionError(PmPinError, ValueError):
    """A robot description (URDF + closure YAML) that is malformed or inconsistent.

    Attributes:
        where: The file, element or frame concerned.
        what: What is wrong, in words that say what to fix.
    """

    def __init__(self, where: str, what: str) -> None:
        self.where = where
        self.what = what
        super().__init__(f"{where}: {what}")


class InfeasiblePath(PmPinError, ValueError):
    """An orientation path that no timing can run within the limits.

    Attributes:
        s: Path parameter [-] (0 at the start, 1 at the end) where it fails.
        xyz_deg: The pose there, as the paper's X-Y-Z angles [deg].
        reason: Short code: ``"unreachable"`` (a leg cannot reach the pose),
            ``"rail_limit"`` (a slider outside the joint limits),
            ``"singular"`` (at or near a singularity), ``"mode_change"`` (the
            path crosses a type II singularity between two grid points),
            ``"static_torque"`` (a motor cannot hold the pose even at rest) or
            ``"no_feasible_speed"`` (the limits conflict there).
        axis: The slider concerned, 1..3, or 0 when no single one is.
    """

    def __init__(
        self, s: float, xyz_deg: tuple[float, float, float], reason: str, axis: int, detail: str
    ) -> None:
        self.s = s
        self.xyz_deg = xyz_deg
        self.reason = reason
        self.axis = axis
        pose = "A, B, C = ({:.3f}, {:.3f}, {:.3f}) deg".format(*xyz_deg)
        super().__init__(f"infeasible path at s = {s:.4f} ({pose}): {detail}")


class RateEstimateWarning(UserWarning):
    """A trajectory's rates were estimated from its samples, with a notable error.

    Attributes:
        trajectory: The trajectory's name.
        error: The estimated relative error of its rates [-]
            (:attr:`pm_pin.trajectory.OrientationTrajectory.rate_error`).
    """

    def __init__(self, trajectory: str, error: float, message: str) -> None:
        self.trajectory = trajectory
        self.error = error
        super().__init__(message)
