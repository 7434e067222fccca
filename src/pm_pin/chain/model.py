"""A closed chain on Pinocchio: a URDF spanning tree plus loop closures.

:class:`ChainModel` loads any URDF + closure YAML in the
``example-parallel-robots`` convention (:mod:`pm_pin.chain.spec`): closures
of type '3d' (points) and '6d' (frames), any number of loops, actuated joints
of any one-DOF kind (revolute, continuous, prismatic), passive joints of any
kind Pinocchio parses. The YAML's joint replacements (``SPHERICAL``,
``UJOINT_AB``, ``FIXED``) are applied by rebuilding the Pinocchio model
(:mod:`pm_pin.chain.replace`; ``replace_joints=False`` keeps the URDF's
joints). The loader checks what Pinocchio does not (a tree, depth-first
order, the values of masses, inertias, limits and origins, frames that exist,
a home that closes); every refusal is a :class:`~pm_pin.errors.DescriptionError`
naming the file and the element.

**Coordinates.** q (nq,) is Pinocchio's configuration, v (nv,) its velocity.
Sets of coordinates that a solver may move are given as velocity indices;
``idx_actuated`` are the velocity indices of the actuated joints in
``name_mot`` order. When every joint is a one-DOF revolute or prismatic joint
(``euclidean``) q and v share their indices and a step is ``q[idx] += dq``;
otherwise steps go through ``pin.integrate``.

**Home.** ``pm_pin.home`` in the YAML gives joint values (the rest at
neutral), checked to close every loop to :data:`HOME_TOL`. Without it the
chain is assembled (:mod:`pm_pin.chain.home`) and ``home_source`` says
how; a chain that does not assemble is refused with the gap of each closure
that stays open.

**Closures.** c(q) stacks every closure's residual ([m] for positions, [rad]
for orientations), G = dc/dq its Jacobian (rows, nv); a chain closed by
points only evaluates both through :mod:`pm_pin.chain.points` (one view of
the joint placements, one stacked contact Jacobian). Some rows can be
redundant (a planar loop closed as '6d' repeats the plane's constraints).
``independent_rows`` is a maximal independent set of rows of G *on the
constraint manifold* (at home, and at two projected configurations near it
if home is special), checked against the SVD rank; the solvers step on
those rows and fall back to a rank-revealing step where they are singular
(:mod:`pm_pin.chain.solve`), and check convergence on every row. On the
manifold G_a dq_a + G_p dq_p = 0, hence the velocity map (actuated rates in)

    v = V dq_a/dt,   V_p = -G_p^+ G_a     (G_p^+: least-norm inverse on the independent rows)

**Mimic joints** (``<mimic>`` in the URDF) are loaded as independent joints
(Pinocchio's default); an actuated one is driven on its own like any motor
(``mimic`` lists the couplings), a passive one is refused: pm_pin does not
model the coupling, and the chain would be wrong without it.

**Solvers**: :mod:`pm_pin.chain.solve` (projection, assembly, closed-loop
FK keeping the assembly mode) and :mod:`pm_pin.chain.ik` (IK of a frame's
pose). The model keeps no state between calls that could change an answer:
the same call gives the same answer whatever ran before. A warm start across
calls is the caller's (:meth:`ChainModel.servo`, a
:class:`~pm_pin.chain.servo.ChainServo` holding its last q).
Joint limits are not enforced by the solvers: :meth:`ChainModel.check_limits`
checks a solution. One ``pin.Data`` is shared by all methods: a model is not
thread-safe.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from pm_pin.chain import replace as _replace
from pm_pin.chain.closures import CLOSURE_KINDS, Closure, PointClosure
from pm_pin.chain.home import HOME_TOL, did_you_mean, find_home, independent_rows, rows_on_manifold
from pm_pin.chain.ik import ChainIK
from pm_pin.chain.points import PointKernel, point_kernel
from pm_pin.chain.replace import Replacement
from pm_pin.chain.servo import ChainServo
from pm_pin.chain.solve import DEFAULT_TOL, MAX_STEP, RANK_RTOL
from pm_pin.chain.spec import ClosureSpec, parse_closure_yaml
from pm_pin.chain.tree import check_depth_first, check_urdf_tree, frame_id
from pm_pin.core.export import CoreArrays, se3_row
from pm_pin.errors import (
    DescriptionError,
    InvalidArgument,
    JointLimitViolation,
    SingularConfiguration,
)
from pm_pin.validate import all_finite, finite_array

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

__all__ = [
    "BACKENDS",
    "DEFAULT_TOL",
    "HOME_TOL",
    "MAX_STEP",
    "RANK_RTOL",
    "ChainModel",
    "independent_rows",
]

#: The backends of :class:`ChainModel` (its ``backend`` argument).
BACKENDS = ("auto", "core", "python")


_ONE_DOF = ("JointModelR", "JointModelP")  # revolute (any axis) and prismatic joints, nq = nv = 1


class ChainSingularity(SingularConfiguration):
    """The actuators cannot move a frame in some direction here (a generic chain's type I).

    Attributes (beyond :class:`~pm_pin.errors.SingularConfiguration`'s):
        frame: The output frame; rows: the twist rows asked for.
    """

    def __init__(self, frame: str, rows: Sequence[int], condition: float, threshold: float):
        self.frame, self.rows = frame, list(rows)
        self.kind, self.leg, self.axis, self.index = "type I", 0, None, ()
        self.condition_number, self.threshold = condition, threshold
        Exception.__init__(
            self,
            f"singular configuration: the actuators cannot move frame {frame!r} along every "
            f"selected twist row {self.rows} (condition number {condition:.3g} > {threshold:.3g})",
        )


def _is_one_dof(joint: Any) -> bool:
    short = joint.shortname()
    return short.startswith(_ONE_DOF) and not short.startswith("JointModelRUB")


class ChainModel(ChainIK):
    """A closed chain: Pinocchio tree, closures, actuated joints and a home configuration.

    Build it with :meth:`from_files` or :meth:`from_strings`. Attributes:

    - ``model``, ``data``: the Pinocchio model of the tree and its data;
    - ``visual_model``, ``collision_model``: ``pin.GeometryModel`` (empty when
      loaded without meshes);
    - ``closures``: one :class:`~pm_pin.chain.closures.Closure` per YAML pair;
    - ``constraint_models``, ``constraint_datas``: legacy
      ``pin.RigidConstraintModel`` per closure, for the dynamics;
    - ``anchor_constraint_models``, ``anchor_constraint_datas``: the same
      closures as 4.x ``pin.ConstraintModel``;
    - ``idx_actuated`` / ``idx_passive``: velocity indices; ``actuated_names``;
    - ``independent_rows``, ``n_constraints``, ``redundant_rows``;
    - ``q_home`` (read-only) and ``home_source`` (``"yaml"`` or how it was found);
    - ``lower``, ``upper``: position limits (nq,);
    - ``replacement``: the joint replacements applied
      (:class:`~pm_pin.chain.replace.Replacement`); ``mimic``: the actuated
      joints' mimic couplings;
    - ``urdf``, ``spec``, ``tree``, ``where``.

    Args:
        urdf: URDF text.
        spec: The parsed closure YAML.
        where: Name of the description in error messages.
        package_dirs: Folders to look up ``package://`` mesh paths in.
        meshes: Load the visual and collision geometry (``False``: none).
        base_dir: The URDF's folder (relative mesh paths, and ``package://``
            paths resolved from it and its parents).
        replace_joints: Apply the YAML's ``joint_name``/``joint_type``
            replacements (default); ``False`` keeps the URDF's joints (the
            names are still checked).
        backend: Where FK and IK run (:data:`BACKENDS`): ``"auto"`` (default) the
            compiled core (:mod:`pm_pin.core`) where it is built and runs this chain,
            else Python; ``"core"`` the core or an :class:`~pm_pin.errors.InvalidArgument`
            saying why it cannot; ``"python"`` the Python engine
            (:mod:`pm_pin.chain.solve`). :attr:`backend` says which runs.
    """

    def __init__(
        self,
        urdf: str,
        spec: ClosureSpec,
        where: str = "description",
        package_dirs: Sequence[str | os.PathLike[str]] | None = None,
        meshes: bool = True,
        base_dir: str | os.PathLike[str] | None = None,
        replace_joints: bool = True,
        backend: str = "auto",
    ) -> None:
        self.urdf = urdf
        self.spec = spec
        self.where = where
        w_urdf = f"{where} (URDF)"
        w_yaml = spec.source if spec.source is not None else f"{where} (closure YAML)"
        self.tree = check_urdf_tree(urdf, w_urdf)
        try:
            model = pin.buildModelFromXML(urdf)
        except (RuntimeError, ValueError) as exc:
            raise DescriptionError(w_urdf, f"pinocchio refused it: {exc}") from None
        check_depth_first(model, f"{where} (pinocchio model)")
        geoms = self._load_geometry(model, urdf, package_dirs, meshes, base_dir, w_urdf)
        self.replacement = Replacement()
        self._replace_flag = replace_joints
        if replace_joints and spec.replace_names:
            model, geoms, self.replacement = _replace.replace_joints(
                model, spec.replace_names, spec.replace_types, geoms, w_yaml
            )
            check_depth_first(model, f"{where} (model with the YAML's joint replacements)")
        elif spec.replace_names:
            for name in spec.replace_names:
                if not model.existJointName(name):
                    raise DescriptionError(
                        f"{w_yaml}: joint_name {name!r}",
                        f"no such moving joint{did_you_mean(name, model.names)}",
                    )
        self.model: pin.Model = model
        self.data = model.createData()
        if geoms:
            self.visual_model, self.collision_model = geoms
        else:
            self.visual_model, self.collision_model = pin.GeometryModel(), pin.GeometryModel()
        self.nq, self.nv = int(model.nq), int(model.nv)
        self._load_actuated(w_yaml)
        self._load_mimic(w_urdf)
        self._load_closures(w_yaml)
        self.lower = np.array(model.lowerPositionLimit)
        self.upper = np.array(model.upperPositionLimit)
        self._load_home(w_yaml)
        self._load_rows()
        self._load_backend(backend)

    # ------------------------------------------------------------------ loading
    @staticmethod
    def _load_geometry(
        model: pin.Model,
        urdf: str,
        package_dirs: Sequence[str | os.PathLike[str]] | None,
        meshes: bool,
        base_dir: str | os.PathLike[str] | None,
        where: str,
    ) -> list[pin.GeometryModel]:
        if not meshes:
            return []
        dirs = [str(p) for p in (package_dirs or [])]
        if base_dir is not None:  # package:// paths are often relative to a folder above
            base = Path(base_dir).resolve()
            dirs += [str(base), *(str(p) for p in base.parents)]
        models = []
        for kind in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
            try:
                if dirs:
                    models.append(pin.buildGeomFromUrdfString(model, urdf, kind, package_dirs=dirs))
                else:
                    models.append(pin.buildGeomFromUrdfString(model, urdf, kind))
            except (RuntimeError, ValueError, OSError) as exc:
                raise DescriptionError(
                    where,
                    f"cannot load its geometry ({exc}); give package_dirs (--package-dir), or "
                    "load without meshes (meshes=False, --no-meshes)",
                ) from None
        return models

    def _load_actuated(self, where: str) -> None:
        model = self.model
        idx_v, idx_q = [], []
        for name in self.spec.actuated:
            if not model.existJointName(name):
                raise DescriptionError(
                    f"{where}: name_mot {name!r}",
                    f"no such moving joint{did_you_mean(name, model.names)}",
                )
            joint = model.joints[model.getJointId(name)]
            if joint.nv != 1:
                raise DescriptionError(
                    f"{where}: name_mot {name!r}",
                    f"is a {joint.shortname()} with {joint.nv} DOF; an actuated joint must "
                    "have one (revolute, continuous or prismatic)",
                )
            idx_v.append(int(joint.idx_v))
            idx_q.append(int(joint.idx_q))
        self.actuated_names = tuple(self.spec.actuated)
        self.idx_actuated: IntArray = np.asarray(idx_v, dtype=np.intp)
        self._idx_actuated_q: IntArray = np.asarray(idx_q, dtype=np.intp)
        self._actuated_unbounded = [
            model.joints[model.getJointId(n)].nq == 2 for n in self.spec.actuated
        ]
        self._any_unbounded = any(self._actuated_unbounded)
        act = set(idx_v)
        self.idx_passive: IntArray = np.asarray(
            [k for k in range(self.nv) if k not in act], dtype=np.intp
        )
        self.euclidean = all(_is_one_dof(model.joints[j]) for j in range(1, model.njoints))

    def _load_mimic(self, where: str) -> None:
        """Mimic couplings: kept for actuated joints (driven on their own), refused for passive."""
        self.mimic: dict[str, tuple[str, float, float]] = {}
        for name, (primary, mult, offset) in self.tree.mimic.items():
            if not self.model.existJointName(name):
                continue  # locked by a FIXED replacement
            if name not in self.actuated_names:
                raise DescriptionError(
                    f"{where}: joint {name!r} <mimic>",
                    f"is a passive joint that mimics {primary!r} (q = {mult:g} q_{primary} + "
                    f"{offset:g}); pm_pin does not model mimic couplings: list it in name_mot "
                    "to drive it on its own, or remove the <mimic> element",
                )
            self.mimic[name] = (primary, mult, offset)

    def _load_closures(self, where: str) -> None:
        model = self.model
        closures: list[Closure] = []
        frame_names = [f.name for f in model.frames]
        for (a, b), kind in zip(self.spec.pairs, self.spec.types, strict=True):
            for name in (a, b):
                if frame_id(model, name) < 0:
                    raise DescriptionError(
                        f"{where}: closed_loop frame {name!r}",
                        f"no such frame in the URDF{did_you_mean(name, frame_names)}",
                    )
            if (
                model.frames[frame_id(model, a)].parentJoint
                == model.frames[frame_id(model, b)].parentJoint
            ):
                raise DescriptionError(
                    f"{where}: closed_loop {[a, b]}",
                    "both frames move with the same joint: the closure constrains nothing",
                )
            closures.append(CLOSURE_KINDS[kind](model, a, b))
        self.closures = closures
        self.n_constraints = sum(c.rows for c in closures)
        self._point_frames = (
            [(c.fa, c.fb) for c in closures]
            if closures and all(type(c) is PointClosure for c in closures)
            else None
        )
        if self._point_frames is not None:  # the hot loops' layout: every a, then every b
            k = len(closures)
            self._point_frame_ids = [c.fa for c in closures] + [c.fb for c in closures]
            # the linear rows of k stacked 6-row frame Jacobians
            self._linear_rows = (np.arange(k)[:, None] * 6 + np.arange(3)).ravel()
        # c and G from one view of the joint placements (None: the frames' path above)
        self._points: PointKernel | None = (
            None
            if self._point_frames is None
            else point_kernel(model, self.data, [c for c in closures if type(c) is PointClosure])
        )
        self._row_slices = []
        start = 0
        for c in closures:
            self._row_slices.append(slice(start, start + c.rows))
            start += c.rows
        cms = [c.rigid_constraint_model(model) for c in closures]
        self.constraint_models = pin.StdVec_RigidConstraintModel(cms)
        self.constraint_datas = pin.StdVec_RigidConstraintData([c.createData() for c in cms])
        anchors = [c.anchor_constraint_model(model) for c in closures]
        self.anchor_constraint_models = pin.StdVec_ConstraintModel(anchors)
        self.anchor_constraint_datas = [c.createData() for c in anchors]
        # rows the solvers use: unknown (rank-revealing steps) until found on the manifold
        self._solver_rows: IntArray | None = (
            np.zeros(0, dtype=np.intp) if self.n_constraints else None
        )

    def _load_home(self, where: str) -> None:
        q, self.home_source = find_home(self, where, ChainModel)
        self.q_home: FloatArray = np.array(q)
        self.q_home.setflags(write=False)

    def _load_rows(self) -> None:
        rows, rank = rows_on_manifold(self)
        self.independent_rows: IntArray = rows
        self.redundant_rows = self.n_constraints - len(rows)
        if len(rows) == self.n_constraints:
            self._solver_rows = None  # all independent: the plain square/normal-equation steps
        elif len(rows) == rank:
            self._solver_rows = rows
        # else: the greedy set disagrees with the SVD rank; keep rank-revealing steps everywhere

    def _load_backend(self, backend: str) -> None:
        """The compiled core of this chain (``self._core``), as ``backend`` asks."""
        if backend not in BACKENDS:
            raise InvalidArgument("backend", f"must be one of {list(BACKENDS)}, got {backend!r}")
        self._core = None
        self._backend_reason = "backend='python' was asked for"
        if backend == "python":
            return
        why = self._core_refusal()
        if why and backend == "core":
            raise InvalidArgument("backend", f"'core' cannot run this chain: {why}")
        self._backend_reason = why

    def _core_refusal(self) -> str:
        """Why the compiled core cannot run this chain ("" when it runs it: ``self._core`` set)."""
        from pm_pin import core

        if not core.available():
            return f"the compiled core is not built ({core.reason()})"
        if self._solver_rows is not None and len(self._solver_rows) == 0:
            return (
                "its independent closure rows disagree with the SVD rank, so the Python "
                "engine's rank-revealing steps run"
            )
        from pm_pin.core.chain import CoreChain

        model = self.model
        frames = {}
        for f in model.frames:
            if f.name not in frames:
                fr = model.frames[frame_id(model, f.name)]  # the frame _frame_id picks
                frames[f.name] = (int(fr.parentJoint), se3_row(fr.placement))
        try:
            self._core = CoreChain(CoreArrays.from_chain(self), frames, self.q_home)
        except core.UnsupportedModel as exc:
            return str(exc)
        if self._data_q is None:  # kept: data may still lag behind the q in it
            self._data_q = np.zeros(self.nq)
        return ""

    @property
    def backend(self) -> str:
        """``"core"`` where FK and IK run in the compiled core, else ``"python"``
        (:attr:`backend_reason` says why)."""
        return "python" if self._core is None else "core"

    @property
    def backend_reason(self) -> str:
        """Why the Python engine runs ("" on the core)."""
        return "" if self._core is not None else self._backend_reason

    @property
    def closure_frames(self) -> list[tuple[int, int]]:
        """Per closure, the frame ids (a, b)."""
        return [(c.fa, c.fb) for c in self.closures]

    def servo(self, q: ArrayLike | None = None) -> ChainServo:
        """A servo on this model: FK and IK each from its last solution (default start: home).

        It owns the warm start (:class:`~pm_pin.chain.servo.ChainServo`); the model
        keeps none, so its own ``fk``/``ik`` answers depend on their arguments only.
        """
        return ChainServo(self, q)

    # ------------------------------------------------------------ constructors
    @classmethod
    def from_strings(
        cls, urdf: str, closure_yaml: str, where: str = "description", **kwargs: Any
    ) -> ChainModel:
        """Load from the URDF text and the closure YAML text (``kwargs`` as the constructor)."""
        spec = parse_closure_yaml(closure_yaml, f"{where} (closure YAML)")
        return cls(urdf, spec, where, **kwargs)

    @classmethod
    def from_files(
        cls,
        urdf_path: str | os.PathLike[str],
        yaml_path: str | os.PathLike[str],
        package_dirs: Sequence[str | os.PathLike[str]] | None = None,
        meshes: bool = True,
        **kwargs: Any,
    ) -> ChainModel:
        """Load a URDF and its closure YAML (both UTF-8 text).

        Mesh paths (``package://`` or relative) are looked up in
        ``package_dirs`` and in the URDF's folder and its parents; with
        ``meshes=False`` no geometry is loaded. ``kwargs`` as the constructor
        (``replace_joints``).
        """
        texts = []
        for p in (Path(urdf_path), Path(yaml_path)):
            try:
                texts.append(p.read_text(encoding="utf-8"))
            except OSError as exc:
                raise DescriptionError(str(p), f"cannot read: {exc.strerror}") from None
            except UnicodeDecodeError as exc:
                raise DescriptionError(
                    str(p), f"not UTF-8 text (byte {exc.start}: {exc.reason})"
                ) from None
        spec = parse_closure_yaml(texts[1], str(yaml_path))
        return cls(
            texts[0],
            spec,
            str(urdf_path),
            package_dirs=package_dirs,
            meshes=meshes,
            base_dir=Path(urdf_path).parent,
            **kwargs,
        )

    # -------------------------------------------------------------- closures
    def _res(self, q: FloatArray) -> FloatArray:
        """c(q); leaves the forward kinematics of q in ``data``."""
        m, d = self.model, self.data
        pin.forwardKinematics(m, d, q)
        points = self._points
        if points is not None and points.data is d:  # only '3d' closures, the hot loops
            if points.index is None:
                return points.weights.dot(points.placements)
            return points.weights.dot(points.placements.take(points.index))
        if self._point_frames is not None:  # only '3d' closures: p_a - p_b, stacked
            ufp, k = pin.updateFramePlacement, self.n_constraints
            p = np.concatenate([ufp(m, d, f).translation for f in self._point_frame_ids])
            return p[:k] - p[k:]
        if not self.closures:
            return np.zeros(0)
        return np.concatenate([c.residual(m, d) for c in self.closures])

    def _jac(self) -> FloatArray:
        """G at the configuration of the last :meth:`_res` call."""
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d)
        points = self._points
        if points is not None and points.data is d:
            return points.jacobian(m)
        if self._point_frames is not None:  # J_a,lin - J_b,lin, stacked
            gfj, lwa = pin.getFrameJacobian, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            J = np.concatenate([gfj(m, d, f, lwa) for f in self._point_frame_ids])
            k = 2 * self.n_constraints  # rows of the a frames' Jacobians
            return (J[:k] - J[k:]).take(self._linear_rows, axis=0)
        if not self.closures:
            return np.zeros((0, self.nv))
        return np.concatenate([c.jacobian(m, d) for c in self.closures])

    def residual(self, q: ArrayLike) -> FloatArray:
        """Closure residual c(q), (n_constraints,): [m] for positions, [rad] for orientations."""
        return self._res(self.check_configuration(q))

    def residual_and_jacobian(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """c(q) and its Jacobian G = dc/dq, (n_constraints, nv).

        Column units: per velocity coordinate, [m/m] or [m/rad] for position rows.
        """
        c = self._res(self.check_configuration(q))
        return c, self._jac()

    def constraint_jacobian(self, q: ArrayLike) -> FloatArray:
        """G = dc/dq, (n_constraints, nv) (see :meth:`residual_and_jacobian`)."""
        return self.residual_and_jacobian(q)[1]

    def constraint_drift(self, q: ArrayLike, v: ArrayLike) -> FloatArray:
        """gamma(q, v), (n_constraints,): G a + gamma = d2c/dt2 on the manifold."""
        m, d = self.model, self.data
        pin.forwardKinematics(
            m, d, self.check_configuration(q), np.asarray(v, dtype=float), np.zeros(self.nv)
        )
        return np.concatenate([c.drift(m, d) for c in self.closures])

    def legacy_constraint_jacobian(self, q: ArrayLike) -> FloatArray:
        """The Jacobian of the legacy ``RigidConstraintModel`` closures, (n_constraints, nv).

        For a '3d' closure block i is R_a,i^T G_i: the relative velocity of
        frame a with respect to frame b, in frame a (``LOCAL``).
        """
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, self.check_configuration(q))
        for cm, cd in zip(self.constraint_models, self.constraint_datas, strict=True):
            cm.calc(m, d, cd)
        return np.array(
            pin.getConstraintsJacobian(m, d, self.constraint_models, self.constraint_datas)
        )

    def anchor_constraint_jacobian(self, q: ArrayLike) -> FloatArray:
        """Jacobian of the 4.x ``ConstraintModel`` closures, (n_constraints, nv).

        On the manifold a '3d' block equals -R_a,i^T G_i (the 4.x models take
        the opposite sign to the legacy ones); off it they add a term in the
        position error.
        """
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, self.check_configuration(q))
        for cm, cd in zip(self.anchor_constraint_models, self.anchor_constraint_datas, strict=True):
            cm.calc(m, d, cd)
        return np.array(
            pin.getConstraintsJacobian(
                m, d, self.anchor_constraint_models, self.anchor_constraint_datas
            )
        )

    # ------------------------------------------------------------- coordinates
    def check_configuration(self, q: ArrayLike, name: str = "q") -> FloatArray:
        """q as a real float array of shape (nq,), finite; else InvalidArgument naming ``name``."""
        if isinstance(q, np.ndarray) and q.dtype == np.float64 and q.shape == (self.nq,):
            if not all_finite(q):  # the fast path of the hot loops
                finite_array(q, name)
            return q
        arr = finite_array(q, name)
        if arr.shape != (self.nq,):
            raise InvalidArgument(name, f"must have shape ({self.nq},), got {arr.shape}")
        return arr

    def actuated(self, q: ArrayLike) -> FloatArray:
        """Actuated joint values [m] or [rad], ``name_mot`` order."""
        qv = np.asarray(q, dtype=float)
        out = qv[self._idx_actuated_q].copy()
        for k, unbounded in enumerate(self._actuated_unbounded):
            if unbounded:
                i = self._idx_actuated_q[k]
                out[k] = math.atan2(qv[i + 1], qv[i])
        return out

    def with_actuated(self, q: ArrayLike, values: ArrayLike) -> FloatArray:
        """A copy of q with the actuated joints set to ``values`` [m] or [rad]."""
        vals = finite_array(values, "actuated values")
        if vals.shape != (len(self.idx_actuated),):
            raise InvalidArgument(
                "actuated values",
                f"must have shape ({len(self.idx_actuated)},), got {vals.shape}",
            )
        return self._with_actuated_fast(self.check_configuration(q), vals)

    def _with_actuated_fast(self, q: FloatArray, vals: FloatArray) -> FloatArray:
        out = q.copy()
        if not self._any_unbounded:
            out[self._idx_actuated_q] = vals
            return out
        for k, unbounded in enumerate(self._actuated_unbounded):
            i = self._idx_actuated_q[k]
            if unbounded:
                out[i : i + 2] = (math.cos(vals[k]), math.sin(vals[k]))
            else:
                out[i] = vals[k]
        return out

    def joint_names(self) -> list[str]:
        """Name of the joint owning each velocity coordinate, in order (nv,)."""
        names = [""] * self.nv
        for j in range(1, self.model.njoints):
            jm = self.model.joints[j]
            for k in range(jm.nv):
                names[jm.idx_v + k] = self.model.names[j]
        return names

    def check_limits(self, q: ArrayLike, tol: float = 1e-12) -> None:
        """Raise :class:`~pm_pin.errors.JointLimitViolation` at the first joint off its limits."""
        qv = np.asarray(q, dtype=float)
        bad = np.flatnonzero((qv < self.lower - tol) | (qv > self.upper + tol))
        if bad.size:
            k = int(bad[0])
            names = [""] * self.nq
            for j in range(1, self.model.njoints):
                jm = self.model.joints[j]
                for i in range(jm.nq):
                    names[jm.idx_q + i] = self.model.names[j]
            raise JointLimitViolation(
                names[k], float(qv[k]), float(self.lower[k]), float(self.upper[k])
            )

    # ------------------------------------------------------------ velocities
    def velocity_map(self, q: ArrayLike) -> FloatArray:
        """v = V dq_a/dt on the manifold: V (nv, n_actuated), V_p = -G_p^+ G_a.

        Raises:
            numpy.linalg.LinAlgError: at a configuration where the passive
                block cannot be solved (a singularity).
        """
        G = self.constraint_jacobian(q)
        return self._velocity_map(G)

    def _velocity_map(self, G: FloatArray) -> FloatArray:
        na = len(self.idx_actuated)
        V = np.zeros((self.nv, na))
        V[self.idx_actuated, np.arange(na)] = 1.0
        if not self.closures:
            return V
        if self.redundant_rows:
            G = G[self.independent_rows]
        Gp, Ga = G[:, self.idx_passive], G[:, self.idx_actuated]
        if Gp.shape[0] == Gp.shape[1]:
            V[self.idx_passive] = -np.linalg.solve(Gp, Ga)
        else:
            # wide: idle passive motions (least-norm picks none); tall: actuators not independent
            sol, _, rank, _ = np.linalg.lstsq(Gp, -Ga, rcond=None)
            if rank < Gp.shape[0]:
                raise np.linalg.LinAlgError(
                    f"the passive block of the closure Jacobian has rank {rank} < "
                    f"{Gp.shape[0]}: the actuated rates are not independent here"
                )
            V[self.idx_passive] = sol
        return V

    def frame_jacobian(
        self, q: ArrayLike, frame: str, reference: Any = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    ) -> FloatArray:
        """Twist of ``frame`` per actuated rate on the manifold: J_f V, (6, n_actuated).

        Rows: linear [m/s] then angular [rad/s] per unit actuated rate.
        """
        qv = self.check_configuration(q)
        fid = self._frame_id(frame)
        G = self.constraint_jacobian(qv)
        V = self._velocity_map(G)
        Jf = pin.getFrameJacobian(self.model, self.data, fid, reference)
        return np.asarray(Jf @ V)

    def actuation_jacobian(
        self,
        q: ArrayLike,
        frame: str,
        rows: Sequence[int] | None = None,
        reference: Any = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
    ) -> FloatArray:
        """Actuated rates per output rate: dq_a/dt = J x_dot, (n_actuated, len(rows)).

        x_dot are the ``rows`` (default all six: linear [m/s] then angular
        [rad/s]) of ``frame``'s twist in ``reference``; J inverts the
        selected rows of :meth:`frame_jacobian` (exactly when square, else
        the least-squares / least-norm pseudo-inverse).

        Raises:
            SingularConfiguration: the actuators cannot move the output in some
                selected direction here (J_f V lost rank: its smallest singular
                value is below RANK_RTOL |J_f| |V|).
        """
        sel = list(range(6)) if rows is None else [int(r) for r in rows]
        qv = self.check_configuration(q)
        fid = self._frame_id(frame)
        V = self._velocity_map(self.constraint_jacobian(qv))
        Jf = pin.getFrameJacobian(self.model, self.data, fid, reference)[sel]
        JfV = Jf @ V
        # relative to the largest output rate the chain could have: |J_f| |V|
        scale = float(np.linalg.norm(Jf, 2) * np.linalg.norm(V, 2))
        sv = np.linalg.svd(JfV, compute_uv=False)
        smallest = float(sv[min(JfV.shape) - 1]) if sv.size else 0.0
        if scale == 0.0 or smallest <= RANK_RTOL * scale:
            cond = math.inf if smallest == 0.0 else scale / smallest
            raise ChainSingularity(frame, sel, cond, 1.0 / RANK_RTOL)
        if JfV.shape[0] == JfV.shape[1]:
            return np.asarray(np.linalg.inv(JfV))
        return np.asarray(np.linalg.pinv(JfV))

    def _frame_id(self, frame: str) -> int:
        fid = frame_id(self.model, frame) if isinstance(frame, str) else -1
        if fid < 0:
            names = [f.name for f in self.model.frames]
            hint = did_you_mean(frame, names) if isinstance(frame, str) else ""
            raise InvalidArgument("frame", f"{frame!r} is not a frame of the model{hint}")
        return fid

    def __repr__(self) -> str:
        kinds = ", ".join(f"{self.spec.types.count(k)} x {k}" for k in sorted(set(self.spec.types)))
        return (
            f"{type(self).__name__}(nq={self.nq}, nv={self.nv}, closures=[{kinds}], "
            f"actuated={list(self.actuated_names)})"
        )
