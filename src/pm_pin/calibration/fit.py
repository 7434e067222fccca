"""The fit: weighted, robust nonlinear least squares on the FK residual.

:func:`calibrate` estimates the as-built parameters from measurements:

1. **What can be fitted** (:func:`pm_pin.calibration.identifiability.analyse`,
   at the design, before any fit): combinations the poses do not see are fixed
   and merged; weakly seen ones are fixed too (``fix_weak``) rather than fitted
   to noise.
2. **Weighted least squares** on the whitened FK residuals
   (:mod:`pm_pin.calibration.jacobian`: each pose's residual scaled by the
   inverse Cholesky factor of its covariance from the stated orientation and
   joint noise), with the analytic Jacobian, by
   ``scipy.optimize.least_squares`` (trust region reflective, parameters in
   tolerance units, bounded to +-``bound`` tolerances so that a wild step
   cannot leave the machines that assemble; the bounds are constraints of the
   trust region, and a parameter that ends on one is reported, left out of the
   covariance and of the degrees of freedom). Combinations the poses know to
   worse than a third of the bound are never fitted, even with
   ``fix_weak=False``: they would end on the bound (module
   :mod:`~pm_pin.calibration.identifiability`). A first pass with the plain
   squared loss from the design, the weights recomputed there, then:
3. **Robust** pass with the ``loss`` (default ``"huber"``, ``f_scale`` = 3:
   a whitened residual component beyond 3 standard deviations counts linearly,
   not quadratically, so one bad reading pulls the fit by its size, not its
   square; inside 3 sigma the loss is the plain square, so clean data are
   fitted exactly as by least squares and the covariance below holds).
   ``"soft_l1"``, ``"cauchy"``, ``"arctan"`` and ``"linear"`` are accepted too.
4. **Covariance**: (J^T J)^-1 of the whitened, robustly reweighted Jacobian at
   the solution (over the fitted parameters not on a bound), in SI units. Its
   square roots are the standard deviations of the fitted parameters *if the
   stated noise is right*: the chi-squared test of
   :mod:`pm_pin.calibration.validation` checks that.
5. **Outliers**: a pose whose whitened residual is improbable under the noise
   (chi-squared, 2 or 3 degrees of freedom, below 0.001 / N) is flagged and left
   out of the chi-squared test; the robust loss has already kept it from pulling
   the fit.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from pm_pin.calibration._scipy import scipy_module
from pm_pin.calibration.identifiability import BEYOND_BOUND, Identifiability, analyse
from pm_pin.calibration.jacobian import Evaluation, Weights, evaluate, weights
from pm_pin.calibration.measurements import Measurements
from pm_pin.calibration.model import ErrorModel, Tolerances
from pm_pin.calibration.validation import Validation, validate_fit
from pm_pin.errors import ConvergenceError, InvalidArgument
from pm_pin.psus.params import MechanismParams

FloatArray = NDArray[np.float64]

LOSSES = ("huber", "soft_l1", "cauchy", "arctan", "linear")

#: Relative tolerances of the least squares (cost, step, gradient): the residuals come
#: from a Newton forward kinematics, so the cost is not known to the last digit.
TOL = 1e-10


@dataclass(frozen=True)
class CalibrationResult:
    """What :func:`calibrate` found.

    Attributes:
        params: The calibrated machine (as-built parameters; write it with
            ``params.save(path)``, every ``pm-pin`` command takes it as ``--params``).
        nominal: The design it started from.
        model: The error model.
        x: Parameter vector [m, rad] (fixed ones at their starting value), (n,).
        std: Standard deviation of each parameter [m, rad] (0 for fixed ones), (n,).
        covariance: Of the fitted parameters [m, rad], (n, n) (zero rows for fixed).
        identifiability: What the poses see (and what was fixed, and why).
        fitted: Names of the fitted parameters.
        evaluation: Residuals and Jacobians at the solution (fit poses).
        whitened: Whitened residuals at the solution, (m,).
        outliers: Labels of poses flagged as outliers.
        validation: Chi-squared test and hold-out errors before and after.
        iterations: Residual evaluations of the two passes.
        loss: The robust loss used, and ``f_scale``.
        at_bound: Fitted parameters that ended on the fit's bound (not identified:
            no standard deviation, not counted as fitted in the chi-squared test).
    """

    params: MechanismParams
    nominal: MechanismParams
    model: ErrorModel
    x: FloatArray
    std: FloatArray
    covariance: FloatArray
    identifiability: Identifiability
    fitted: tuple[str, ...]
    evaluation: Evaluation = field(repr=False)
    whitened: FloatArray = field(repr=False)
    outliers: tuple[str, ...]
    validation: Validation
    iterations: int
    loss: tuple[str, float]
    at_bound: tuple[str, ...] = ()

    def note(self, name: str) -> str:
        """What the value of parameter ``name`` is: fixed (why), on the bound,
        effective (seen only together with others), or its label."""
        ident = self.identifiability
        fixed = dict(zip(ident.fixed, ident.reasons, strict=True))
        p = self.model.parameters[self.model.index(name)]
        if name in fixed:
            return f"fixed ({fixed[name]})"
        if name in self.at_bound:
            return f"on the fit's bound: not identified, effective value; {p.label}"
        partners = ident.effective().get(name)
        if partners:
            shown = ", ".join(partners[:3]) + (" ..." if len(partners) > 3 else "")
            return f"effective (with {shown}); {p.label}"
        return p.label

    def table(self) -> str:
        """The parameters found, with their standard deviations and what was fixed.

        A value marked *effective* is not the part's own: the poses see it only
        together with the parameters named beside it (a weakly seen combination, or
        one that takes up a fixed parameter), and the value is what makes the model
        move as the machine does over the measured poses.
        """
        m = self.model
        shown = set(self.identifiability.fixed) | set(self.at_bound)
        lines = [f"{'parameter':<12} {'value':>10} {'+-1 sigma':>10}  unit  note"]
        for k, p in enumerate(m.parameters):
            v = p.to_report(self.x[k])
            s = "" if p.name in shown else f"{p.to_report(self.std[k]):.4f}"
            lines.append(f"{p.name:<12} {v:>10.4f} {s:>10}  {p.unit:<4}  {self.note(p.name)}")
        if any(self.note(n).startswith(("effective", "on the")) for n in self.fitted):
            lines.append(
                "effective: a value the poses see only together with the parameters named "
                "beside it; right for the machine's motion, not that part measured alone"
            )
        return "\n".join(lines)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready summary (report units: mm, deg)."""
        m = self.model
        fixed = set(self.identifiability.fixed)
        effective = self.identifiability.effective()
        return {
            "parameters": [
                {
                    "name": p.name,
                    "unit": p.unit,
                    "value": p.to_report(self.x[k]),
                    "std": (
                        None
                        if p.name in fixed or p.name in self.at_bound
                        else p.to_report(self.std[k])
                    ),
                    "fitted": p.name not in fixed,
                    "at_bound": p.name in self.at_bound,
                    "effective": p.name in effective or p.name in self.at_bound,
                    "note": self.note(p.name),
                }
                for k, p in enumerate(m.parameters)
            ],
            "identifiability": self.identifiability.to_dict(),
            "outliers": list(self.outliers),
            "validation": self.validation.to_dict(),
            "loss": {"name": self.loss[0], "f_scale": self.loss[1]},
            "iterations": self.iterations,
            "at_bound": list(self.at_bound),
        }


def _solve(
    model: ErrorModel,
    meas: Measurements,
    x0: FloatArray,
    free: NDArray[np.int64],
    W: Weights,
    loss: str,
    f_scale: float,
    bound: float,
    max_nfev: int,
) -> tuple[FloatArray, FloatArray, int, Evaluation, NDArray[np.bool_]]:
    """One least-squares pass from x0 over the ``free`` parameters.

    Returns (x, jac, nfev, evaluation, on_bound): ``on_bound`` marks the free
    parameters that ended on their bound (scipy's active set).
    """
    least_squares = scipy_module("optimize").least_squares
    scale = model.scale[free]
    cache: dict[bytes, Evaluation] = {}
    last_R: list[FloatArray] = []

    def full(u: FloatArray) -> FloatArray:
        x = x0.copy()
        x[free] = x0[free] + u * scale
        return x

    def ev_at(u: FloatArray) -> Evaluation:
        key = u.tobytes()
        if key not in cache:
            guess = None
            if last_R and not meas.is_rotation.all():
                # tilt poses start from the last model orientation (R about the vertical)
                guess = np.where(meas.is_rotation[:, None, None], np.nan_to_num(meas.R), last_R[0])
            ev = evaluate(model, full(u), meas, guess)
            cache.clear()
            cache[key] = ev
            last_R[:] = [ev.R]
        return cache[key]

    def fun(u: FloatArray) -> FloatArray:
        return W.apply(ev_at(u).e)

    def jac(u: FloatArray) -> FloatArray:
        return W.apply(ev_at(u).de_dx[:, free] * scale)

    u0 = np.zeros(len(free))
    res = least_squares(
        fun,
        u0,
        jac=jac,
        bounds=(-bound - x0[free] / scale, bound - x0[free] / scale),
        method="trf",
        loss=loss,
        f_scale=f_scale,
        x_scale=1.0,  # u is in tolerance units already
        xtol=TOL,
        ftol=TOL,
        gtol=TOL,
        max_nfev=max_nfev,
    )
    if res.status == 0:
        r = fun(res.x)
        chi2 = float(r @ r)
        raise ConvergenceError(
            "calibration fit (least squares)",
            int(res.nfev),
            math.sqrt(chi2),
            TOL,
            detail=(
                f"whitened residual norm {math.sqrt(chi2):.4g} (chi-squared {chi2:.4g} over "
                f"{len(r)} residuals) still changing by more than {TOL:g} of itself; "
                f"{int(np.count_nonzero(res.active_mask))} of {len(free)} parameters on the "
                "bound; fix the parameters the poses see weakly (no --keep-weak) or measure "
                "more poses"
            ),
        )
    x = full(res.x)
    on_bound = np.asarray(res.active_mask) != 0
    return x, np.asarray(res.jac), int(res.nfev), evaluate(model, x, meas), on_bound


def calibrate(
    measurements: Measurements,
    nominal: MechanismParams | None = None,
    *,
    tolerances: Tolerances | None = None,
    loss: str = "huber",
    f_scale: float = 3.0,
    fix: Sequence[str] = (),
    fix_weak: bool = True,
    weak_limit: float = 1.0,
    bound: float = 40.0,
    max_nfev: int = 200,
    progress: Callable[[str], None] | None = None,
) -> CalibrationResult:
    """Estimate the as-built parameters of a machine from measured poses.

    Args:
        measurements: Joint readings and measured orientations
            (:class:`~pm_pin.calibration.measurements.Measurements`); poses
            marked ``holdout`` are kept out of the fit and validate it.
        nominal: The design (default: the paper's Table 1). As-built deviations
            it already has are the starting point.
        tolerances: Scales of the parameters (:class:`~pm_pin.calibration.model.Tolerances`).
        loss: Robust loss of ``scipy.optimize.least_squares`` (module docstring).
        f_scale: Where the loss turns robust, in standard deviations (3).
        fix: Parameters to keep at their starting value whatever the data say.
        fix_weak: Fix combinations the poses see worse than ``weak_limit``
            tolerances (module :mod:`~pm_pin.calibration.identifiability`).
        weak_limit: In tolerances (1: the data must know a combination better
            than the tolerance does, or it is not fitted).
        bound: Largest move of a parameter from its start, in tolerances.
        max_nfev: Residual evaluations allowed per pass.
        progress: Called with a line of text at each stage.

    Returns:
        A :class:`CalibrationResult`.

    Raises:
        InvalidArgument: no pose to fit, fewer residuals than parameters to fit,
            an unknown loss or parameter name.
        ConvergenceError: the least squares did not converge.
    """
    if loss not in LOSSES:
        raise InvalidArgument("loss", f"must be one of {', '.join(LOSSES)}, got {loss!r}")
    if not (isinstance(f_scale, int | float) and math.isfinite(f_scale) and f_scale > 0):
        raise InvalidArgument("f_scale", f"must be a number > 0, got {f_scale!r}")
    say = progress or (lambda _msg: None)
    model = ErrorModel(nominal, tolerances)
    fit_set = measurements.subset(~measurements.holdout)
    if len(fit_set) == 0:
        raise InvalidArgument("measurements", "no pose to fit: every pose is marked holdout")
    say(f"identifiability: SVD of the identification Jacobian at the design ({len(fit_set)} poses)")
    ident = analyse(model, fit_set, fix=fix, weak_limit=weak_limit, fix_weak=fix_weak, bound=bound)
    free = np.array([model.index(n) for n in ident.free], dtype=np.int64)
    if fit_set.residual_rows <= len(free):
        raise InvalidArgument(
            "measurements",
            f"{len(fit_set)} poses give {fit_set.residual_rows} residuals for {len(free)} "
            "parameters the poses see: no degree of freedom is left to check the fit; measure "
            "more poses",
        )
    x0 = np.zeros(len(model))
    W0 = weights(evaluate(model, x0, fit_set), fit_set)
    say(
        f"fit: weighted least squares of {len(free)} parameters on "
        f"{fit_set.residual_rows} residuals"
    )
    x1, _, n1, ev1, _ = _solve(model, fit_set, x0, free, W0, "linear", 1.0, bound, max_nfev)
    W1 = weights(ev1, fit_set)
    say(f"fit: robust pass ({loss}, f_scale {f_scale:g} sigma)")
    # the bounds stay +-bound tolerances from the design in both passes
    x, jac, n2, ev, on_bound = _solve(model, fit_set, x1, free, W1, loss, f_scale, bound, max_nfev)
    r = W1.apply(ev.e)
    # covariance of the fitted parameters from the (robustly reweighted) whitened Jacobian;
    # a parameter on its bound is held there: no variance, no degree of freedom
    inner = ~on_bound
    Ju = jac[:, inner]
    Cu = np.linalg.pinv(Ju.T @ Ju, rcond=1e-15, hermitian=True)
    scale = model.scale[free[inner]]
    cov = np.zeros((len(model), len(model)))
    cov[np.ix_(free[inner], free[inner])] = Cu * np.outer(scale, scale)
    std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    # outliers: poses whose whitened residual is improbable under the stated noise
    chi2 = scipy_module("stats").chi2
    rows = ev.pose_of_row
    per_pose = np.bincount(rows, weights=r * r, minlength=len(fit_set))
    dof = np.where(fit_set.is_rotation, 3, 2)
    p_pose = chi2.sf(per_pose, dof)
    bad = p_pose < 1e-3 / len(fit_set)
    outliers = tuple(fit_set.labels[k] for k in np.flatnonzero(bad))
    params = model.params(x, round_for_file=True)
    say(
        "validation: chi-squared test"
        + (" and hold-out poses" if measurements.holdout.any() else "")
    )
    weak = [
        model.index(n)
        for n, why in zip(ident.fixed, ident.reasons, strict=True)
        if why in ("weak", BEYOND_BOUND)
    ]
    val = validate_fit(
        model,
        x,
        cov,
        fit_set,
        bad,
        int(inner.sum()),
        weak,
        measurements.subset(measurements.holdout),
    )
    return CalibrationResult(
        params=params,
        nominal=model.nominal,
        model=model,
        x=x,
        std=std,
        covariance=cov,
        identifiability=ident,
        fitted=ident.free,
        evaluation=ev,
        whitened=r,
        outliers=outliers,
        validation=val,
        iterations=n1 + n2,
        loss=(loss, float(f_scale)),
        at_bound=tuple(model.names[k] for k in free[on_bound]),
    )
