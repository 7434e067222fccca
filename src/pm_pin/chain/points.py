"""The hot-loop kernel of a chain closed by point ('3d') closures only.

The solvers evaluate c(q) and G = dc/dq several times per call; through one
``updateFramePlacement`` and one ``getFrameJacobian`` per frame, each returning
a new array, the Python and the bindings cost far more than the arithmetic. Here:

- c(q): after ``pin.forwardKinematics`` the joint placements oMi live in one
  block of ``data`` (a ``std::vector`` of SE3: 9 doubles of rotation, column
  major, then 3 of translation). A read-only numpy view of that block is made
  once; p_f = R_j t_f + p_j is linear in the 12 numbers of joint j, so
  c = p_a - p_b for every closure is one product of those numbers with a
  constant matrix (``weights``: +-t_f and +-1; on a larger chain, after one
  ``take`` of the 24 numbers per closure).
- G: legacy ``RigidConstraintModel`` point contacts in ``LOCAL_WORLD_ALIGNED``
  have Jacobian J_a,lin - J_b,lin, stacked by ``pin.getConstraintsJacobian``
  in one call (after one ``calc`` per closure).

Both rest on layouts and conventions of the bindings, so :func:`point_kernel`
checks them (addresses of every placement, values at a test configuration,
the Jacobian against the frames' own) and returns None where they do not
hold: the model then keeps its per-frame path.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.lib.stride_tricks import as_strided
from numpy.typing import NDArray

from pm_pin.chain.closures import PointClosure

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

_SE3_DOUBLES = 12  # an SE3 in the vector: rotation (3x3, column major), then translation
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Largest weights matrix over every placement number (3 k x 12 njoints) used as is; a
#: larger chain takes its 24 k numbers first (a product with mostly zeros would cost more).
_FULL_WEIGHTS = 4096


class PointKernel:
    """c(q) and G for point closures from one view of ``data`` (module docstring).

    Attributes:
        data: The ``pin.Data`` the view reads (the kernel is valid for it only).
        placements: Read-only view of every joint placement, (njoints * 12,); it
            does not own ``data``'s memory: valid while the kernel (which holds
            ``data``) lives.
        index: Positions in ``placements`` of the numbers c is made of, (24 k,), or
            None: ``weights`` then spans every placement number.
        weights: c = weights @ placements[index], (3 k, 24 k), or c = weights @
            placements, (3 k, 12 njoints) [m] and [-].
        models, datas: The ``LOCAL_WORLD_ALIGNED`` point contacts, one per closure.
    """

    def __init__(
        self,
        model: pin.Model,
        data: pin.Data,
        placements: FloatArray,
        closures: Sequence[PointClosure],
    ) -> None:
        k = len(closures)
        index = np.zeros((3 * k, 8), dtype=np.intp)
        weights = np.zeros((3 * k, 24 * k))
        for i, c in enumerate(closures):
            sides = ((c.joint_a, c.placement_a, 1.0), (c.joint_b, c.placement_b, -1.0))
            for side, (joint, placement, sign) in enumerate(sides):
                t = np.asarray(placement.translation, dtype=float)
                base = _SE3_DOUBLES * joint
                for r in range(3):  # row r of R_j t_f + p_j: R[r, 0..2] and p[r]
                    row = 3 * i + r
                    cols = slice(8 * row + 4 * side, 8 * row + 4 * side + 4)
                    index[row, 4 * side : 4 * side + 3] = (base + r, base + 3 + r, base + 6 + r)
                    index[row, 4 * side + 3] = base + 9 + r
                    weights[row, cols] = (sign * t[0], sign * t[1], sign * t[2], sign)
        self.data = data
        self.placements = placements
        full = np.zeros((3 * k, placements.size))
        for row in range(3 * k):  # the same weights on every placement number
            np.add.at(full[row], index[row], weights[row, 8 * row : 8 * row + 8])
        if full.size <= _FULL_WEIGHTS:  # one product, no take: faster for small chains
            self.index: IntArray | None = None
            self.weights: FloatArray = full
        else:
            self.index = index.ravel()
            self.weights = weights
        rigid = [
            pin.RigidConstraintModel(
                pin.ContactType.CONTACT_3D,
                model,
                c.joint_a,
                c.placement_a,
                c.joint_b,
                c.placement_b,
                _LWA,
            )
            for c in closures
        ]
        self.models = pin.StdVec_RigidConstraintModel(rigid)
        self.datas = pin.StdVec_RigidConstraintData([r.createData() for r in rigid])
        self._pairs = list(zip(self.models, self.datas, strict=True))

    def residual(self) -> FloatArray:
        """c (3 k,) [m] at the placements in ``data`` (after ``pin.forwardKinematics``)."""
        if self.index is None:
            return np.asarray(self.weights.dot(self.placements))
        return np.asarray(self.weights.dot(self.placements.take(self.index)))

    def jacobian(self, model: pin.Model) -> FloatArray:
        """G (3 k, nv) at the kinematics in ``data`` (after ``pin.computeJointJacobians``)."""
        d = self.data
        for cm, cd in self._pairs:
            cm.calc(model, d, cd)
        return np.asarray(pin.getConstraintsJacobian(model, d, self.models, self.datas))


def origin_index(joints: Sequence[int]) -> IntArray:
    """Positions in :attr:`PointKernel.placements` of the origins p_j of ``joints``,
    (3 len(joints),): x, y, z of each joint in turn."""
    return np.array([_SE3_DOUBLES * j + 9 + r for j in joints for r in range(3)], dtype=np.intp)


def _placements_view(model: pin.Model, data: pin.Data) -> FloatArray | None:
    """``data.oMi`` as one read-only (njoints * 12,) view of its memory, or None if the
    bindings do not hand out views of one contiguous block of column-major SE3s."""
    first = data.oMi[0].rotation
    if not (isinstance(first, np.ndarray) and first.dtype == np.float64):
        return None
    if first.shape != (3, 3) or first.strides != (8, 24):  # column major, 8-byte doubles
        return None
    start = first.__array_interface__["data"][0]
    size = 8 * _SE3_DOUBLES
    for j in range(model.njoints):
        M = data.oMi[j]
        r, t = M.rotation, M.translation
        if not (isinstance(t, np.ndarray) and t.dtype == np.float64 and t.strides == (8,)):
            return None
        if r.__array_interface__["data"][0] != start + size * j:
            return None
        if t.__array_interface__["data"][0] != start + size * j + 72:
            return None
    view = as_strided(first, shape=(_SE3_DOUBLES * model.njoints,), strides=(8,), writeable=False)
    return np.asarray(view)


def point_kernel(
    model: pin.Model, data: pin.Data, closures: Sequence[PointClosure]
) -> PointKernel | None:
    """The kernel of these point closures, or None where its checks fail (module docstring).

    Leaves ``data`` at a test configuration (neutral moved by a fixed velocity).
    """
    placements = _placements_view(model, data)
    if placements is None or not closures:
        return None
    kernel = PointKernel(model, data, placements, closures)
    v = 0.4 * np.sin(np.arange(1, model.nv + 1, dtype=float))  # a configuration that is
    q = pin.integrate(model, pin.neutral(model), v)  # nowhere special, the same every time
    pin.forwardKinematics(model, data, q)
    for j in range(model.njoints):  # the view reads the placements, not stale memory
        M = data.oMi[j]
        here = placements[_SE3_DOUBLES * j : _SE3_DOUBLES * (j + 1)]
        if not (
            np.array_equal(here[:9], np.asarray(M.rotation).ravel(order="F"))
            and np.array_equal(here[9:], np.asarray(M.translation))
        ):
            return None
    plain_c = np.concatenate([c.residual(model, data) for c in closures])
    pin.computeJointJacobians(model, data)
    plain_G = np.concatenate([c.jacobian(model, data) for c in closures])
    scale = 1.0 + float(np.abs(plain_c).max(initial=0.0)) + float(np.abs(plain_G).max())
    c, G = kernel.residual(), kernel.jacobian(model)
    worst = max(float(np.abs(c - plain_c).max()), float(np.abs(G - plain_G).max()))
    if not worst <= 1e-14 * scale:
        return None  # another convention of the contact Jacobian: keep the frames' path
    return kernel
