"""What a set of poses can see: the SVD of the identification Jacobian, before any fit.

The whitened identification Jacobian (:mod:`pm_pin.calibration.jacobian`),
with each column in units of its parameter's tolerance, maps a change of the
parameters to a change of the residuals in units of their noise. Its singular
values sigma_j say how well each combination v_j of parameters is seen: the
data pin down a move along v_j to +-1/sigma_j tolerances.

- sigma_j = 0 (to rounding): **not seen at all**. The combination changes no
  measurement, whatever its size: two parameter sets that differ along it are
  the same machine for these poses. Fitting it would fit noise (or rounding),
  so :func:`analyse` **fixes** one parameter per such direction at its
  current value and reports what it is *merged into*: moving the fixed one is
  the same as moving the others by the coefficients shown. Which parameter is
  fixed follows :data:`~pm_pin.calibration.model.FIX_PREFERENCE` (the centre
  joint, the rail starts along their rails, the rails' side angles), so the
  choice is the same from one data set to the next and reads as physics: the
  base can move without the orientation changing, the slider zero offset and
  the rail start along the rail are the same thing, tilts do not see a turn
  of the base about the vertical.
- 1/sigma_j > ``weak_limit`` (1 tolerance by default): **weakly seen**. The
  data know that combination less well than the tolerance does: fitting it
  adds more noise than it removes error. They are fixed too (``fix_weak``, the
  default, one at a time until none is left: of the parameters with at least
  half the largest share in the direction, a rod length first, then a rail
  anchor, a platform anchor, a rail angle, a slider zero offset last,
  :data:`WEAK_FIX_ORDER`), or only reported with ``fix_weak=False``.
- 1/sigma_j > ``bound`` / :data:`BOUND_SIGMAS` (with ``bound`` given, as the fit
  gives its own): **beyond the bound**. Fitted, the combination would land
  wherever the noise pushes it, past the largest move the fit allows (+-40
  tolerances): it would end on that bound, at a value nothing identifies, with
  a standard deviation of hundreds of tolerances. On the paper's machine each
  rod length against its slider zero offset is such a combination (+-300-700
  tolerances with 30 poses). One parameter of each is fixed, the same way as a
  weak one, even with ``fix_weak=False``, and the report names it and the
  parameters that take it up.

A fitted parameter that takes up a fixed one, or that is part of a weakly
seen combination left free, is an **effective** value: right for the machine's
motion over the measured poses, not a measurement of that part on its own.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from pm_pin.calibration.jacobian import evaluate, weights
from pm_pin.calibration.measurements import Measurements
from pm_pin.calibration.model import FIX_PREFERENCE, ErrorModel
from pm_pin.errors import InvalidArgument

FloatArray = NDArray[np.float64]

#: Singular values below this fraction of the largest count as zero (not seen).
NULL_RTOL = 1e-8

#: A combination known to worse than bound / BOUND_SIGMAS tolerances is beyond the fit's
#: bound: a 3-sigma draw of its noise would already leave the region the fit may search.
BOUND_SIGMAS = 3.0

#: A parameter with at least this fraction of a combination's largest share (in
#: tolerance units) is one of its main parameters (a rod's slider zero offset: 0.36).
MAIN_SHARE = 0.3

#: Reason of a parameter fixed because its combination is beyond the fit's bound.
BEYOND_BOUND = "beyond the bound"


@dataclass(frozen=True)
class Direction:
    """A combination of parameters, in their report units.

    Attributes:
        terms: (parameter name, coefficient) pairs, largest first; coefficients
            in [mm] or [deg] per unit of the direction.
        std_tolerances: How well the data know it, in tolerances (inf: not at all).
        main: The parameters with at least :data:`MAIN_SHARE` of the largest share
            (in tolerance units): the ones the combination is mostly made of.
    """

    terms: tuple[tuple[str, float], ...]
    std_tolerances: float
    main: tuple[str, ...] = ()

    def text(self, model: ErrorModel, n: int = 4) -> str:
        """The largest ``n`` terms in words (``+0.88 mm b1_side, ...``)."""
        parts = []
        for name, c in self.terms[:n]:
            unit = model.parameters[model.index(name)].unit
            parts.append(f"{c:+.3g} {unit} {name}")
        more = len(self.terms) - n
        return ", ".join(parts) + (f" (+{more} more)" if more > 0 else "")


@dataclass(frozen=True)
class Identifiability:
    """What the poses see of the error model (module docstring).

    Attributes:
        names: Parameter names, model order.
        singular_values: Of the whitened, tolerance-scaled Jacobian, largest first.
        rank: Number of combinations the poses see.
        fixed: Parameters fixed (not fitted), in the order they were chosen.
        reasons: Per fixed parameter: ``"not seen"``, ``"weak"``, ``"beyond the
            bound"`` (:data:`BEYOND_BOUND`) or ``"by request"``.
        merged: Per parameter fixed as not seen: the free parameters that take
            it up, as a :class:`Direction` (coefficients per +1 mm or +1 deg of
            the fixed one).
        weak_fixed: Per parameter fixed as weak or beyond the bound: the
            combination that made it so (its ``main`` parameters take it up).
        weak: Combinations of the free parameters the data know less well than
            ``weak_limit`` tolerances.
        free: Parameters fitted.
        condition: Condition number of the free parameters' scaled Jacobian.
    """

    names: tuple[str, ...]
    singular_values: FloatArray
    rank: int
    fixed: tuple[str, ...]
    reasons: tuple[str, ...]
    merged: dict[str, Direction]
    weak: tuple[Direction, ...]
    free: tuple[str, ...]
    condition: float
    model: ErrorModel = field(repr=False, compare=False)
    weak_fixed: dict[str, Direction] = field(default_factory=dict)
    bound: float | None = None

    def effective(self) -> dict[str, tuple[str, ...]]:
        """Fitted parameters that are effective values, each with the parameters it
        is seen together with (a weak combination left free, or a fixed parameter it
        takes up, named first)."""
        out: dict[str, set[str]] = {}
        free = set(self.free)
        groups = [d.main for d in self.weak] + [
            (name, *d.main) for name, d in self.weak_fixed.items()
        ]
        for group in groups:
            for name in group:
                if name in free:
                    out.setdefault(name, set()).update(g for g in group if g != name)
        # the parameters taken up (fixed ones) first, then the others by name
        return {
            k: tuple(sorted(v, key=lambda n: (n not in self.weak_fixed, n))) for k, v in out.items()
        }

    def report(self) -> str:
        """The findings in words, one line each."""
        m = self.model
        lines = [
            f"identifiability: {len(self.names)} parameters, the poses see {self.rank} "
            f"combinations; {len(self.free)} fitted, {len(self.fixed)} fixed "
            f"(condition number {self.condition:.3g})"
        ]
        for name, why in zip(self.fixed, self.reasons, strict=True):
            p = m.parameters[m.index(name)]
            if why == "not seen" and name in self.merged:
                d = self.merged[name]
                lines.append(
                    f"  {name} ({p.label}): not seen; +1 {p.unit} of it is the same machine as "
                    f"{d.text(m)}: fixed, merged into those"
                )
            elif why in ("weak", BEYOND_BOUND):
                d = self.weak_fixed.get(name)
                others = [n for n in (d.main if d else ()) if n != name]
                up = f", taken up by {', '.join(others)}" if others else ""
                known = f"+-{d.std_tolerances:.3g} tolerances" if d else "?"
                if why == "weak":
                    lines.append(f"  {name} ({p.label}): weakly seen ({known}): fixed{up}")
                else:
                    lines.append(
                        f"  {name} ({p.label}): known only to {known}, beyond the "
                        f"+-{self.bound:g} tolerances the fit may move it: fixed at its "
                        f"start even with weak combinations kept{up}"
                    )
            else:
                lines.append(f"  {name} ({p.label}): fixed {why}")
        for d in self.weak:
            lines.append(
                f"  weakly seen (+-{d.std_tolerances:.2g} tolerances), fitted as effective "
                f"values: {d.text(m)}"
            )
        return "\n".join(lines)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready summary."""
        return {
            "parameters": len(self.names),
            "rank": self.rank,
            "fitted": list(self.free),
            "fixed": [
                {
                    "name": n,
                    "reason": r,
                    "merged_into": dict(self.merged[n].terms) if n in self.merged else {},
                    "taken_up_by": [
                        k
                        for k in (self.weak_fixed[n].main if n in self.weak_fixed else ())
                        if k != n
                    ],
                    "std_tolerances": (
                        self.weak_fixed[n].std_tolerances if n in self.weak_fixed else None
                    ),
                }
                for n, r in zip(self.fixed, self.reasons, strict=True)
            ],
            "weak": [
                {"terms": dict(d.terms), "std_tolerances": d.std_tolerances, "main": list(d.main)}
                for d in self.weak
            ],
            "effective": {k: list(v) for k, v in self.effective().items()},
            "bound_tolerances": self.bound,
            "condition": self.condition,
            "singular_values": self.singular_values.tolist(),
        }


def scaled_jacobian(model: ErrorModel, x: FloatArray, meas: Measurements) -> FloatArray:
    """Whitened Jacobian with columns in tolerance units, (m, n)."""
    ev = evaluate(model, x, meas)
    W = weights(ev, meas)
    return W.apply(ev.de_dx) * model.scale


def _direction(model: ErrorModel, v: FloatArray, std: float) -> Direction:
    """A direction in scaled units -> report units, largest terms first, tiny ones dropped."""
    phys = np.array([p.to_report(c * p.scale) for p, c in zip(model.parameters, v, strict=True)])
    big = np.max(np.abs(v)) if len(v) else 0.0
    order = np.argsort(-np.abs(v))
    terms = tuple((model.names[k], float(phys[k])) for k in order if abs(v[k]) > 1e-3 * big)
    main = tuple(model.names[k] for k in order if abs(v[k]) >= MAIN_SHARE * big)
    return Direction(terms, std, main)


def _free_direction(model: ErrorModel, free: list[int], v: FloatArray, std: float) -> Direction:
    """A direction over the ``free`` parameters (scaled units) as a :class:`Direction`."""
    full = np.zeros(len(model))
    full[free] = v
    return _direction(model, full, std)


#: Which parameter of a weakly seen combination to fix, by kind: a rod length before
#: the rail anchors across the rail, the platform anchors, the rail angles, and the
#: slider zero offsets last (homing errors are usually the largest, and the zero
#: offset takes a rod length's error up best: a longer rod looks like a shifted slider).
WEAK_FIX_ORDER = ("rod", "b", "a", "rail", "zero")


def _weak_choice(v: FloatArray, names: Sequence[str]) -> int:
    """Index (in ``names``) of the parameter to fix for the weak direction ``v``.

    Among the parameters with at least half the largest share, the first kind of
    :data:`WEAK_FIX_ORDER`; within a kind, the largest share.
    """
    a = np.abs(v)
    cand = np.flatnonzero(a >= 0.5 * a.max())

    def rank(k: int) -> tuple[int, float]:
        kind = next(
            (i for i, pre in enumerate(WEAK_FIX_ORDER) if names[k].startswith(pre)),
            len(WEAK_FIX_ORDER),
        )
        return kind, -float(a[k])

    return int(min(cand, key=rank))


def gauge(null: FloatArray, names: Sequence[str], preference: Sequence[str]) -> list[int]:
    """Parameters to fix so that no combination in the null space (columns) remains.

    Walks ``preference`` then the rest in order; fixes a parameter when it takes
    part in what is left of the null space, then keeps only the null vectors that
    leave it at zero.
    """
    order = [names.index(n) for n in preference if n in names]
    order += [k for k in range(len(names)) if k not in order]
    N = null.copy()
    fixed: list[int] = []
    for k in order:
        if N.shape[1] == 0:
            break
        row = N[k]
        if np.linalg.norm(row) > 1e-6:
            fixed.append(k)
            # the null vectors with no component on k
            _, _, vt = np.linalg.svd(row[None, :])
            N = N @ vt[1:].T
    return fixed


def analyse(
    model: ErrorModel,
    meas: Measurements,
    x: FloatArray | None = None,
    fix: Sequence[str] = (),
    weak_limit: float = 1.0,
    fix_weak: bool = True,
    bound: float | None = None,
) -> Identifiability:
    """The SVD analysis of the module docstring at parameters x (default: the design).

    Args:
        model: The error model.
        meas: The poses (their joints and measured orientations; only the
            joints and the kinds matter to first order).
        x: Where to linearise [m, rad] (default: zero, the design).
        fix: Parameters to fix whatever the data say.
        weak_limit: A combination known to worse than this many tolerances is weak.
        fix_weak: Fix weakly seen combinations as well.
        bound: The fit's largest move of a parameter, in tolerances; combinations
            known to worse than ``bound / BOUND_SIGMAS`` are fixed whatever
            ``fix_weak`` says (module docstring). None: no such rule.
    """
    x0 = np.zeros(len(model)) if x is None else np.asarray(x, dtype=float)
    for name in fix:
        model.index(name)  # unknown names are refused, listing the known ones
    if len(meas) == 0:
        raise InvalidArgument("measurements", "no pose to calibrate from")
    J = scaled_jacobian(model, x0, meas)
    _, sv, vt = np.linalg.svd(J, full_matrices=True)
    n = len(model)
    sig = np.zeros(n)
    sig[: len(sv)] = sv
    null_mask = sig <= NULL_RTOL * sig[0]
    rank = int((~null_mask).sum())
    null = vt[null_mask].T  # (n, d)
    names = list(model.names)
    fixed = gauge(null, names, FIX_PREFERENCE)
    reasons = ["not seen"] * len(fixed)
    merged: dict[str, Direction] = {}
    if fixed:
        # per fixed parameter: the null vector with +1 on it and 0 on the other fixed ones
        F = null[fixed]  # (f, d)
        coef = np.linalg.lstsq(F, np.eye(len(fixed)), rcond=None)[0]  # (d, f)
        for j, k in enumerate(fixed):
            v = null @ coef[:, j]
            v[fixed] = 0.0
            per = model.parameters[k].to_report(model.scale[k])  # +1 report unit of k
            merged[names[k]] = _direction(model, -v / per, float("inf"))
    for name in fix:
        k = names.index(name)
        if k not in fixed:
            fixed.append(k)
            reasons.append("by request")
    weak: list[Direction] = []
    weak_fixed: dict[str, Direction] = {}
    beyond = math.inf if bound is None else bound / BOUND_SIGMAS
    while True:
        free = [k for k in range(n) if k not in fixed]
        Jf = J[:, free]
        _, s2, v2 = np.linalg.svd(Jf, full_matrices=False)
        std = 1.0 / np.maximum(s2, 1e-300)
        limit = min(weak_limit, beyond) if fix_weak else beyond
        to_fix = np.flatnonzero(std > limit)
        if not len(to_fix):
            weak = [
                _free_direction(model, free, v2[j], float(std[j]))
                for j in np.flatnonzero(std > weak_limit)
            ]
            break
        j = int(to_fix[np.argmax(std[to_fix])])
        k = free[_weak_choice(v2[j], [names[f] for f in free])]
        fixed.append(k)
        reasons.append("weak" if fix_weak and std[j] > weak_limit else BEYOND_BOUND)
        weak_fixed[names[k]] = _free_direction(model, free, v2[j], float(std[j]))
    cond = float(s2[0] / s2[-1]) if len(s2) and s2[-1] > 0 else float("inf")
    return Identifiability(
        names=tuple(names),
        singular_values=sig,
        rank=rank,
        fixed=tuple(names[k] for k in fixed),
        reasons=tuple(reasons),
        merged=merged,
        weak=tuple(weak),
        free=tuple(names[k] for k in free),
        condition=cond,
        model=model,
        weak_fixed=weak_fixed,
        bound=bound,
    )
