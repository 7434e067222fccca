"""A servo on a closed chain: FK and IK each from the last solution, warm-started.

A :class:`~pm_pin.chain.model.ChainModel` keeps nothing from call to call
that could change an answer: ``cm.fk(qa, guess)`` depends on its arguments
only. A loop that solves sample after sample of a path wants the speed of a
warm start (the last step operator, the last residual, the last mode; see
:mod:`pm_pin.chain.solve`); :class:`ChainServo` owns one, with the last
solution ``q`` as the next guess, both in plain view::

    servo = cm.servo()          # from home (or cm.servo(q))
    for qa in path:
        q = servo.fk(qa)        # from servo.q, then servo.q = q

Its answers keep the assembly mode of its last solution like ``cm.fk(qa,
servo.q)`` does. On the compiled core (``cm.backend == "core"``) they are those
answers bit for bit (the core's warm start is the guess; ``warm`` is unused); on
the Python engine they equal them to within the solver tolerance (|c| <=
``tol``), not bit for bit: the warm start changes the iterates.
:meth:`ChainServo.reset` starts it afresh.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pm_pin.chain.ik import ChainIK  # the model's solvers (the model imports this module)
from pm_pin.chain.solve import WarmStart

FloatArray = NDArray[np.float64]


class ChainServo:
    """FK and IK on ``model``, each from the last solution, with a warm start it owns.

    Attributes:
        model: The chain (a :class:`~pm_pin.chain.model.ChainModel` or a subclass,
            e.g. the paper's :class:`~pm_pin.psus.model.PsusModel`).
        q: The last solution (nq,), the next call's guess (read-only).
        warm: The warm start (:class:`~pm_pin.chain.solve.WarmStart`).

    Args:
        model: The chain.
        q: Starting configuration (default: the model's home).
    """

    def __init__(self, model: ChainIK, q: ArrayLike | None = None) -> None:
        self.model = model
        self.reset(q)

    def reset(self, q: ArrayLike | None = None) -> None:
        """Start again from ``q`` (default: home), with no warm start."""
        start = self.model.q_home if q is None else self.model.check_configuration(q, "q")
        self.q = self._keep(np.array(start, dtype=float))
        self.warm = WarmStart()

    @staticmethod
    def _keep(q: FloatArray) -> FloatArray:
        q.setflags(write=False)  # the next guess: nobody else writes to it
        return q

    def fk(self, values: ArrayLike, **kwargs: Any) -> FloatArray:
        """The model's ``fk(values, guess=self.q, **kwargs)`` with the warm start; sets ``q``.

        ``values``: actuated values [m] or [rad] (for the paper's model, slider
        travels [m]). Returns a copy of the new ``q``.
        """
        q = self.model.fk(values, self.q, warm=self.warm, **kwargs)
        self.q = self._keep(q)
        return q.copy()

    def ik(self, *targets: Any, **kwargs: Any) -> FloatArray:
        """The model's ``ik(*targets, guess=self.q, **kwargs)`` with the warm start; sets ``q``.

        ``targets``: as the model's IK takes them (a frame and its position [m]
        and/or rotation; for the paper's model, the platform rotation). Returns a
        copy of the new ``q``.
        """
        q = self.model.ik(*targets, guess=self.q, warm=self.warm, **kwargs)
        self.q = self._keep(q)
        return q.copy()

    def __repr__(self) -> str:
        return f"ChainServo({self.model!r})"
