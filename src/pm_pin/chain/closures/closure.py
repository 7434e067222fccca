"""A loop closure: two frames of the spanning tree that must stay together.

A closure between frames a and b (names from the closure YAML) contributes
``rows`` scalar equations c(q) = 0 and their Jacobian G = dc/dq (rows x nv),
plus the acceleration drift gamma(q, v) with G a + gamma = d2c/dt2, which the
inverse dynamics needs to turn actuated accelerations into joint accelerations.
Concrete closures: :class:`~pm_pin.chain.closures.point.PointClosure` ('3d')
and :class:`~pm_pin.chain.closures.frame.FrameClosure` ('6d').

Every method reads the kinematics already in ``data``: placements after
``pin.forwardKinematics(model, data, q)``, Jacobians after
``pin.computeJointJacobians``, drift after ``pin.forwardKinematics(model,
data, q, v, 0)``. The model computes those once for all closures.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pm_pin.chain.tree import frame_id

FloatArray = NDArray[np.float64]


class Closure(ABC):
    """Base of the closure kinds.

    Args:
        model: The Pinocchio model of the tree.
        frame_a, frame_b: Names of the two frames (they must exist in ``model``).
    """

    #: Number of scalar equations.
    rows: ClassVar[int]
    #: The YAML ``type`` value.
    kind: ClassVar[str]
    #: Pinocchio's legacy contact type for the constraint dynamics.
    contact_type: ClassVar[Any]

    def __init__(self, model: pin.Model, frame_a: str, frame_b: str) -> None:
        self.names = (frame_a, frame_b)
        self.fa = frame_id(model, frame_a)
        self.fb = frame_id(model, frame_b)
        Fa, Fb = model.frames[self.fa], model.frames[self.fb]
        self.joint_a, self.joint_b = int(Fa.parentJoint), int(Fb.parentJoint)
        self.placement_a, self.placement_b = Fa.placement, Fb.placement

    @property
    def name(self) -> str:
        """``frame_a-frame_b``."""
        return f"{self.names[0]}-{self.names[1]}"

    @abstractmethod
    def residual(self, model: pin.Model, data: pin.Data) -> FloatArray:
        """c (rows,): [m] for positions, [rad] for orientations."""

    @abstractmethod
    def jacobian(self, model: pin.Model, data: pin.Data) -> FloatArray:
        """G = dc/dq (rows, nv)."""

    @abstractmethod
    def drift(self, model: pin.Model, data: pin.Data) -> FloatArray:
        """gamma (rows,) on the manifold: d2c/dt2 at zero joint acceleration."""

    def rigid_constraint_model(self, model: pin.Model) -> pin.RigidConstraintModel:
        """The legacy ``RigidConstraintModel`` (``LOCAL``) that the constraint dynamics take."""
        cm = pin.RigidConstraintModel(
            self.contact_type,
            model,
            self.joint_a,
            self.placement_a,
            self.joint_b,
            self.placement_b,
            pin.ReferenceFrame.LOCAL,
        )
        cm.name = self.name
        return cm

    @abstractmethod
    def anchor_constraint_model(self, model: pin.Model) -> pin.ConstraintModel:
        """The same closure as a Pinocchio 4.x ``ConstraintModel``."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.names[0]!r}, {self.names[1]!r})"
