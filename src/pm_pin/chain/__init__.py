"""Generic closed chains: URDF tree + closure YAML -> Pinocchio model, closures, solvers,
mobility, constrained dynamics, meshcat scenes.

Nothing here knows the paper's mechanism: :mod:`pm_pin.psus` is one client.
Imports run one way: this package imports Pinocchio, numpy, yaml and pm_pin's
bottom modules (:mod:`pm_pin.errors`, :mod:`pm_pin.rotations`,
:mod:`pm_pin.validate`, :mod:`pm_pin._io`) only. The meshcat scene,
:mod:`pm_pin.chain.scene`, is imported on its own (it loads meshcat).

Modules: :mod:`~pm_pin.chain.spec` (closure YAML), :mod:`~pm_pin.chain.tree`
(URDF checks), :mod:`~pm_pin.chain.replace` (joint replacements),
:mod:`~pm_pin.chain.closures` ('3d', '6d'), :mod:`~pm_pin.chain.model`
(:class:`ChainModel`), :mod:`~pm_pin.chain.home` (home and independent rows),
:mod:`~pm_pin.chain.solve` (projection, assembly, FK), :mod:`~pm_pin.chain.ik`
(IK of a frame pose), :mod:`~pm_pin.chain.servo` (FK/IK warm-started from the last
solution, state the caller owns), :mod:`~pm_pin.chain.mobility`,
:mod:`~pm_pin.chain.dynamics`, :mod:`~pm_pin.chain.scene`.
"""

from pm_pin.chain.closures import CLOSURE_KINDS, Closure, FrameClosure, PointClosure
from pm_pin.chain.dynamics import ChainDynamics, ForceProfile, SimulationResult
from pm_pin.chain.home import independent_rows
from pm_pin.chain.ik import PoseTask
from pm_pin.chain.mobility import count_joints, format_mobility_table, mobility_report
from pm_pin.chain.model import ChainModel, ChainSingularity
from pm_pin.chain.replace import Replacement, replace_joints
from pm_pin.chain.servo import ChainServo
from pm_pin.chain.solve import WarmStart
from pm_pin.chain.spec import ClosureSpec, parse_closure_yaml
from pm_pin.chain.tree import UrdfTree, check_depth_first, check_urdf_tree

__all__ = [
    "CLOSURE_KINDS",
    "ChainDynamics",
    "ChainModel",
    "ChainServo",
    "ChainSingularity",
    "Closure",
    "ClosureSpec",
    "ForceProfile",
    "FrameClosure",
    "PointClosure",
    "PoseTask",
    "Replacement",
    "SimulationResult",
    "UrdfTree",
    "WarmStart",
    "check_depth_first",
    "check_urdf_tree",
    "count_joints",
    "format_mobility_table",
    "independent_rows",
    "mobility_report",
    "parse_closure_yaml",
    "replace_joints",
]
