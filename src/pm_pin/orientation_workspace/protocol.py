"""What the orientation searches ask of a machine: one classifier of orientations.

An :class:`OrientationEvaluator` answers, for a batch of platform orientations R
(the position, where the machine has one, held by the evaluator), whether each is
reachable, and if not why, which actuator or leg limits it, and the conditioning of
the reachable ones. The rays, maps and summary of this package use nothing else, so
any machine whose task has A B C can run them:

- the paper's 3-PSU/S: :class:`pm_pin.psus.workspace.LimitEvaluator` (closed form:
  rod reach, rails, joint cones, clearances, type I and type II singularities);
- any machine file: :class:`pm_pin.machine.orientations.ChainOrientationEvaluator`
  (the chain's batched closed-loop IK, then the machine workspace's causes).

A source that is not itself an evaluator but can build one (the paper's
:class:`~pm_pin.psus.mechanism.Mechanism`, the machine path's
:class:`~pm_pin.machine.engines.PaperEngine`) offers
``orientation_evaluator(limits)``; :func:`as_evaluator` takes either.
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import IntEnum
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int8]

#: Poses per block of a scan (the evaluators' working memory grows with it).
CHUNK = 1 << 16

#: Cause reported for a limit when the search range ends before any check fails.
BOX_EDGE = "box_edge"


@runtime_checkable
class OrientationEvaluator(Protocol):
    """Reachability of orientations, with the cause where not reachable.

    Attributes:
        reasons: The :class:`~enum.IntEnum` of its cause codes: ``OK = 0`` (reachable),
            every member with a ``label`` (its JSON name, e.g. ``"rail_end"``), a lower
            value checked first.
        cause_colors: Plot colour per nonzero code (matplotlib names); a code not in it
            is drawn grey.

    Evaluators may also offer ``codes_columns(X, lean)``: :meth:`codes` of the poses
    whose row-major vec(R) are the columns of ``X`` (9, n), without the check of R
    (the grid scan builds them exactly; ``lean`` as the paper's
    :meth:`~pm_pin.psus.workspace.LimitEvaluator.codes_columns`).
    """

    reasons: type[IntEnum]
    cause_colors: Mapping[int, str]

    def codes(self, R: ArrayLike) -> tuple[IntArray, IntArray, FloatArray]:
        """Per orientation ``(..., 3, 3)``: the cause code (int8, 0 reachable), the leg or
        actuator 1..n that limits (int8, 0 where none does), and the condition number of
        the actuation Jacobian (dimensionless; NaN where not reachable), each ``(...)``."""
        ...

    def limits_report(self) -> dict[str, Any]:
        """The limits it checks, in report units (mm, deg), keys carrying the unit."""
        ...


def as_evaluator(source: Any, limits: Any = None) -> OrientationEvaluator:
    """``source`` if it is an :class:`OrientationEvaluator` (``limits`` then ignored), else
    ``source.orientation_evaluator(limits)`` (a mechanism or an engine).

    Raises:
        TypeError: ``source`` is neither.
    """
    if isinstance(source, OrientationEvaluator):
        return source
    build = getattr(source, "orientation_evaluator", None)
    if build is None:
        raise TypeError(
            f"need an OrientationEvaluator or something with orientation_evaluator(limits), "
            f"got {type(source).__name__}"
        )
    ev: OrientationEvaluator = build(limits)
    return ev


def cause_label(reasons: type[IntEnum], code: int) -> str:
    """The label of a cause code; :data:`BOX_EDGE` for 0 (a search that met no limit)."""
    r = reasons(int(code))
    return BOX_EDGE if int(r) == 0 else str(r.label)  # type: ignore[attr-defined]


def reason_of_label(reasons: type[IntEnum], label: str) -> IntEnum:
    """The member of ``reasons`` whose label is ``label``.

    Raises:
        ValueError: no member has that label (the message lists the known ones).
    """
    for r in reasons:
        if r.label == label:  # type: ignore[attr-defined]
            return r
    known = ", ".join(r.label for r in reasons)  # type: ignore[attr-defined]
    raise ValueError(f"unknown reason {label!r}; known: {known}")
