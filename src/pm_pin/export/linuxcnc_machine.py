"""LinuxCNC 2.9 configuration for any machine file: a kinematics component on the C core.

``pm-pin machine export linuxcnc MACHINE.toml DIR`` writes, for any closed chain a
machine file describes (:mod:`pm_pin.machine.file`):

- ``<name>.comp``: the kinematics component (``halcompile --install``). It compiles
  the compiled core's own C99 sources (``pmc.h``, ``pmc_kin.c``, ``pmc_solve.c``,
  ``pmc_blocks.c``, ``pmc_linalg.c`` and their private headers, copied into DIR next
  to it: halcompile adds the folder of the ``.comp`` to the include path) with a
  generated header,
  ``pmm_model.h``, that holds the machine's ``pmc_model`` arrays as static
  constants (:class:`pm_pin.core.export.CoreArrays`, ``%.17g``: exact), and the
  machine-level kinematics ``pmm_kins.c`` (plain C99, no LinuxCNC header: the same
  text builds the host harness of :func:`harness_source`).
- ``<name>.ini``, ``<name>.hal``: one joint per actuator (limits, velocity and
  acceleration from the machine file, the step ``SCALE`` from its drive), software
  step generators with the loop closed on their count, the task letters as
  ``[TRAJ] COORDINATES`` with a box of axis limits (:func:`axis_box`) and ``[TRAJ] HOME``
  the home pose (where LinuxCNC starts the forward kinematics); ``<name>.ngc``,
  a short program inside the box; ``<name>.tbl`` and ``<name>.var``.

**Kinematics.** Inverse: the core's closed-loop IK (``pmc_ik``) of the tool frame
at the commanded pose, warm-started from the last IK solution (and, if that fails,
from the last FK configuration), in its working mode (the last solution's, as the core
reported it, passed with the guess: ``pmc_options.guess_mode``); it refuses (error, LinuxCNC
refuses the move) a pose it cannot solve or whose joints leave their limits. Forward:
the core's FK (``pmc_fk``) warm-started from the configuration of the last task
position it returned, in that assembly mode; it refuses rather than returns a wrong
pose (no convergence, a mode change, a singular tracked path, joints outside their
limits by more than :data:`FK_LIMIT_MARGIN`).

**Units and conventions.** LinuxCNC's units: X Y Z [mm], A B C [deg]; joints [mm]
(prismatic) or [deg] (revolute), the machine values of the file (URDF value plus
``offset``). A B C are the tool frame's orientation about the world's X, Y, Z,
R = Rz(C) Ry(B) Rx(A) (roll, pitch, yaw: LinuxCNC's ``PmRpy``, genhexkins' convention);
forward kinematics returns B in [-90, 90] deg and A, C within 180 deg of the previous
pose's. Coordinates outside the task are held at home (a delta's orientation, a planar
machine's Z) and returned as 0.
"""

from __future__ import annotations

import itertools
import math
import os
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from pm_pin._io import OutputSet
from pm_pin.core.blocks import BlockPlan, block_plan
from pm_pin.core.export import CoreArrays, se3_row
from pm_pin.errors import ConvergenceError, JointLimitViolation
from pm_pin.machine.model import Machine

FloatArray = NDArray[np.float64]

#: The core's C sources, copied next to the component (pm_pin/core/).
CORE_SOURCES = (
    "pmc.h",
    "pmc_internal.h",
    "pmc_linalg.h",
    "pmc_linalg.c",
    "pmc_kin.c",
    "pmc_solve.c",
    "pmc_blocks.c",
)
#: Solver settings of the component: |[c; e]| [m, rad] and Newton steps per solve.
SOLVE_TOL = 1e-12
MAX_ITER = 50
#: How far [mm or deg] the forward kinematics accepts joints outside their limits.
FK_LIMIT_MARGIN = 1e-3
#: Servo period and the longest base period of the generated INI [ns].
SERVO_PERIOD_NS = 1_000_000
BASE_PERIOD_NS = 50_000
#: Step generators' speed headroom over the joints' limits.
STEPGEN_HEADROOM = 1.25
_LETTERS = "XYZABC"
#: Error code of the generated kinematics: a joint outside its limits (1..5: enum pmc_status).
PMM_E_LIMIT = 6
_NAME_RE = re.compile(r"^[a-z][a-z0-9_]{0,30}$")


def component_name(machine: Machine) -> str:
    """Default component name: ``<machine name>_kins``, lower case, C identifier."""
    base = re.sub(r"[^a-z0-9_]", "_", machine.name.lower()).strip("_") or "machine"
    if not base[0].isalpha():
        base = "m_" + base
    return (base[:26] + "_kins").replace("__", "_")


def pin_prefix(name: str) -> str:
    """HAL prefix of a component's pins (halcompile writes '_' as '-')."""
    return name.replace("_", "-")


def _check_name(name: str) -> str:
    if not _NAME_RE.match(name):
        raise ValueError(
            f"component name {name!r} must be lower-case letters, digits and '_', "
            "starting with a letter (it names the .comp file, the module and its pins)"
        )
    return name


def _ini(x: float) -> str:
    """A number for the INI file: the shortest text that reads back exactly."""
    return repr(float(x))


def _c(x: float) -> str:
    return f"{float(x):.17g}"


def _carray(ctype: str, name: str, values: Sequence[float] | NDArray[np.generic]) -> str:
    """A static const C array (one element at least: C has no empty arrays)."""
    flat = [v for v in np.asarray(values).ravel().tolist()]
    n = max(len(flat), 1)
    text = [str(int(v)) for v in flat] if ctype == "int" else [_c(v) for v in flat]
    body = ", ".join(text) if text else "0"
    return f"static const {ctype} {name}[{n}] = {{{body}}};\n"


# ------------------------------------------------------------- units
def _machine_units(machine: Machine) -> FloatArray:
    """Per actuator: machine units (mm or deg) per SI unit (m or rad)."""
    return np.array([1e3 if u == "mm" else 180.0 / math.pi for u in machine.units()])


def _task_units(machine: Machine) -> FloatArray:
    return np.array([1e3 if u == "mm" else 180.0 / math.pi for u in machine.task_units()])


# ------------------------------------------------------------- C sources
def _blocks_source(name: str, plan: BlockPlan | None) -> list[str]:
    """The static pmc_blocks ``name`` of a plan (nothing where there is none)."""
    if plan is None:
        return []
    return [
        _carray("int", f"{name}_row", plan.row),
        _carray("int", f"{name}_col", plan.col),
        _carray("int", f"{name}_start", plan.start),
        f"static const pmc_blocks {name} = {{\n"
        f"    .task_joint = {plan.task_joint}, .task_kind = {plan.task_kind}, .n = {len(plan.row)},"
        f" .nblocks = {len(plan.start) - 1}, .sign = {plan.sign},\n"
        f"    .row = {name}_row, .col = {name}_col, .start = {name}_start,\n}};\n",
    ]


def model_header(machine: Machine, name: str) -> str:
    """``pmm_model.h``: the machine's pmc_model and task constants (static, exact).

    Macros and arrays (SI unless said): ``PMM_NQ``, ``PMM_NACT``, ``PMM_NTASK``;
    ``PMM_TASK_KIND`` (enum pmc_task_kind), ``PMM_TOOL_JOINT``, ``pmm_tool_frame`` (12);
    ``pmm_task_letter`` (index 0..5 of X Y Z A B C per task coordinate);
    ``pmm_rest_position`` [m] and ``pmm_rest_rotation`` (row-major), the pose of the
    coordinates outside the task; ``pmm_q_home`` (nq); per actuator ``pmm_act_q`` (its q
    index), ``pmm_act_unb`` (1: (cos, sin) pair), ``pmm_offset`` [m or rad],
    ``pmm_unit`` (mm or deg per m or rad), ``pmm_lower``, ``pmm_upper`` [mm or deg];
    ``pmm_ik_blocks`` / ``pmm_fk_blocks``, the block plans (:mod:`pm_pin.core.blocks`) of
    the tool task's IK system and of the FK system, where those split.
    """
    from pm_pin.core.chain import CoreChain

    cm = machine.cm
    a = CoreArrays.from_chain(cm)
    core = CoreChain.from_chain(cm)
    work_d, work_i = int(core._work.size), int(core._iwork.size)
    fid = int(cm.model.getFrameId(machine.tool_frame))
    frame = cm.model.frames[fid]
    has_pos = any(k in machine.task for k in "XYZ")
    has_rot = "A" in machine.task
    kind = {(True, False): 1, (False, True): 2, (True, True): 3}[(has_pos, has_rot)]
    p0, R0 = machine.frame_pose(cm.q_home)
    act_q = a.idx_q[a.actuated_joint]
    unb = (a.kind[a.actuated_joint] == 2).astype(int)
    unit = _machine_units(machine)
    ik_plan = block_plan(a, (int(frame.parentJoint), kind))
    fk_plan = block_plan(a, None)
    out = [
        f"/* pmm_model.h: the pmc_model of machine {machine.name!r}, generated by pm_pin\n"
        " * (pm-pin machine export linuxcnc); regenerate rather than edit. SI units (m, rad). */\n",
        '#ifndef PMM_MODEL_H\n#define PMM_MODEL_H\n\n#include "pmc.h"\n\n',
        f"#define PMM_NJOINTS {len(a.parent)}\n#define PMM_NQ {a.nq}\n#define PMM_NV {a.nv}\n",
        f"#define PMM_NACT {len(a.actuated_joint)}\n#define PMM_NTASK {len(machine.task)}\n",
        f"#define PMM_TASK_KIND {kind}\n#define PMM_TOOL_JOINT {int(frame.parentJoint)}\n",
        f"#define PMM_WORK_DOUBLES {work_d}\n#define PMM_WORK_INTS {work_i}\n",
        f"#define PMM_SOLVE_TOL {_c(SOLVE_TOL)}\n#define PMM_MAX_ITER {MAX_ITER}\n",
        f"#define PMM_FK_LIMIT_MARGIN {_c(FK_LIMIT_MARGIN)}\n\n",
        _carray("int", "pmm_parent", a.parent),
        _carray("int", "pmm_kind", a.kind),
        _carray("int", "pmm_idx_q", a.idx_q),
        _carray("int", "pmm_idx_v", a.idx_v),
        _carray("double", "pmm_placement", a.placement),
        _carray("double", "pmm_axis", a.axis),
        _carray("int", "pmm_closure_kind", a.closure_kind),
        _carray("int", "pmm_closure_joint", a.closure_joint),
        _carray("double", "pmm_closure_frame", a.closure_frame),
        _carray("int", "pmm_solver_rows", a.solver_rows),
        _carray("int", "pmm_actuated_joint", a.actuated_joint),
        _carray("int", "pmm_passive_v", a.passive_v),
        *_blocks_source("pmm_ik_blocks", ik_plan),
        *_blocks_source("pmm_fk_blocks", fk_plan),
        "\nstatic const pmc_model pmm_model = {\n"
        "    .njoints = PMM_NJOINTS, .nq = PMM_NQ, .nv = PMM_NV,\n"
        "    .parent = pmm_parent, .kind = pmm_kind, .idx_q = pmm_idx_q, .idx_v = pmm_idx_v,\n"
        "    .placement = pmm_placement, .axis = pmm_axis,\n"
        f"    .nclosures = {len(a.closure_kind)}, .closure_kind = pmm_closure_kind,\n"
        "    .closure_joint = pmm_closure_joint, .closure_frame = pmm_closure_frame,\n"
        f"    .nrows = {a.nrows}, .nsolver_rows = {len(a.solver_rows)},"
        " .solver_rows = pmm_solver_rows,\n"
        "    .nactuated = PMM_NACT, .actuated_joint = pmm_actuated_joint,\n"
        f"    .npassive = {len(a.passive_v)}, .passive_v = pmm_passive_v,\n",
        f"    .ik_blocks = {'&pmm_ik_blocks' if ik_plan else 'NULL'},"
        f" .fk_blocks = {'&pmm_fk_blocks' if fk_plan else 'NULL'},\n}};\n\n",
        _carray("double", "pmm_tool_frame", se3_row(frame.placement)),
        _carray("int", "pmm_task_letter", [_LETTERS.index(k) for k in machine.task]),
        _carray("double", "pmm_rest_position", p0),
        _carray("double", "pmm_rest_rotation", np.asarray(R0).ravel()),
        _carray("double", "pmm_q_home", cm.q_home),
        _carray("int", "pmm_act_q", act_q),
        _carray("int", "pmm_act_unb", unb),
        _carray("double", "pmm_offset", [x.offset for x in machine.actuators]),
        _carray("double", "pmm_unit", unit),
        _carray("double", "pmm_lower", machine.limits.lower * unit),
        _carray("double", "pmm_upper", machine.limits.upper * unit),
        "\n#endif\n",
    ]
    return "".join(out)


KINS_C = r"""/*
 * Machine kinematics on the pm_pin core (generated by pm_pin; regenerate rather than edit).
 * Plain C99, no LinuxCNC header: the component and the host harness compile this text.
 *
 * pose[6] = LinuxCNC's X Y Z [mm], A B C [deg], R = Rz(C) Ry(B) Rx(A) about the world axes;
 * joints = machine values [mm] (prismatic) or [deg] (revolute): URDF value + offset.
 * The state keeps the last IK and FK configurations (the warm starts); it must not be
 * shared by two threads at once.
 */
#include <math.h>
#include <string.h>

enum pmm_error {
    PMM_OK = 0,               /* 1..5: enum pmc_status of the core's solver              */
    PMM_E_LIMIT = 6           /* a joint outside its limits (pmm_state.limit_joint)      */
};

typedef struct pmm_state {
    double q_ik[PMM_NQ];      /* last IK solution (the IK's warm start)                  */
    double q_fk[PMM_NQ];      /* configuration of the last FK pose (the FK's warm start) */
    double q[PMM_NQ];         /* scratch solution                                        */
    double work[PMM_WORK_DOUBLES];
    int iwork[PMM_WORK_INTS];
    int mode_ik;              /* working mode at q_ik (the IK's report there), 0: unknown */
    int iterations;           /* Newton steps of the last call                           */
    int limit_joint;          /* PMM_E_LIMIT: the joint (0-based)                        */
} pmm_state;

static const double pmm_deg = 3.14159265358979323846 / 180.0;

static void pmm_init(pmm_state *s)
{
    memcpy(s->q_ik, pmm_q_home, sizeof s->q_ik);
    memcpy(s->q_fk, pmm_q_home, sizeof s->q_fk);
    s->mode_ik = 0;
    s->iterations = 0;
    s->limit_joint = -1;
}

/* R = Rz(c) Ry(b) Rx(a), row-major; angles [rad]. */
static void pmm_rpy_matrix(double a, double b, double c, double *R)
{
    double ca = cos(a), sa = sin(a), cb = cos(b), sb = sin(b), cc = cos(c), sc = sin(c);
    R[0] = cc * cb; R[1] = cc * sb * sa - sc * ca; R[2] = cc * sb * ca + sc * sa;
    R[3] = sc * cb; R[4] = sc * sb * sa + cc * ca; R[5] = sc * sb * ca - cc * sa;
    R[6] = -sb;     R[7] = cb * sa;                R[8] = cb * ca;
}

/* (a, b, c) [rad] of R = Rz(c) Ry(b) Rx(a), b in [-pi/2, pi/2] (Pinocchio's matrixToRpy). */
static void pmm_matrix_rpy(const double *R, double *abc)
{
    double m = sqrt(R[7] * R[7] + R[8] * R[8]);
    abc[1] = atan2(-R[6], m);
    if (fabs(fabs(abc[1]) - 0.5 * 3.14159265358979323846) < 0.001) {
        abc[0] = 0.0;
        abc[2] = -atan2(R[1], R[4]);
    } else {
        abc[2] = atan2(R[3], R[0]);
        abc[0] = atan2(R[7], R[8]);
    }
}

static double pmm_actuated_value(const double *q, int k)
{
    int i = pmm_act_q[k];
    return pmm_act_unb[k] ? atan2(q[i + 1], q[i]) : q[i];
}

static void pmm_options(pmc_options *opt)
{
    opt->tol = PMM_SOLVE_TOL;
    opt->max_iter = PMM_MAX_ITER;
    opt->keep_mode = 1;
    opt->rotation_tol = 0.0; /* the rotation is built here from A B C */
    opt->guess_mode = 0;
}

/* Machine values [mm or deg] of a configuration; PMM_E_LIMIT past a limit by > margin. */
static int pmm_joints_of(pmm_state *s, const double *q, double margin, double *joints)
{
    int k;
    for (k = 0; k < PMM_NACT; k++) {
        double v = (pmm_actuated_value(q, k) + pmm_offset[k]) * pmm_unit[k];
        if (!(v >= pmm_lower[k] - margin && v <= pmm_upper[k] + margin)) {
            s->limit_joint = k;
            return PMM_E_LIMIT;
        }
        joints[k] = v;
    }
    return PMM_OK;
}

/* Inverse kinematics: pose (LinuxCNC) -> joints. 0 or an enum pmm_error; joints and the
 * state untouched on failure. */
static int pmm_inverse(pmm_state *s, const double *pose, double *joints)
{
    pmc_task task;
    pmc_options opt;
    pmc_report rep;
    double out[PMM_NACT > 0 ? PMM_NACT : 1];
    int k, status;
    memset(&task, 0, sizeof task);
    task.kind = PMM_TASK_KIND;
    task.joint = PMM_TOOL_JOINT;
    memcpy(task.frame, pmm_tool_frame, sizeof task.frame);
    memcpy(task.position, pmm_rest_position, sizeof task.position);
    memcpy(task.rotation, pmm_rest_rotation, sizeof task.rotation);
    for (k = 0; k < PMM_NTASK; k++)
        if (pmm_task_letter[k] < 3)
            task.position[pmm_task_letter[k]] = pose[pmm_task_letter[k]] * 1e-3;
    if (PMM_TASK_KIND != PMC_TASK_POSITION)
        pmm_rpy_matrix(pose[3] * pmm_deg, pose[4] * pmm_deg, pose[5] * pmm_deg, task.rotation);
    pmm_options(&opt);
    memset(&rep, 0, sizeof rep);
    s->limit_joint = -1;
    opt.guess_mode = s->mode_ik; /* q_ik's mode, reported when it was solved */
    status = pmc_ik(&pmm_model, &task, s->q_ik, &opt, s->work, s->iwork, s->q, &rep);
    if (status != PMC_OK) { /* the last FK configuration: after joint moves, homing */
        opt.guess_mode = 0;
        status = pmc_ik(&pmm_model, &task, s->q_fk, &opt, s->work, s->iwork, s->q, &rep);
    }
    s->iterations = rep.iterations;
    if (status != PMC_OK)
        return status;
    status = pmm_joints_of(s, s->q, 0.0, out);
    if (status != PMM_OK)
        return status;
    memcpy(s->q_ik, s->q, sizeof s->q_ik);
    s->mode_ik = rep.mode;
    memcpy(joints, out, sizeof out);
    return PMM_OK;
}

/* Forward kinematics: joints -> pose (pose in: the previous pose, A and C unwrapped to
 * within 180 deg of it). 0 or an enum pmm_error; pose and the state untouched on failure. */
static int pmm_forward(pmm_state *s, const double *joints, double *pose)
{
    pmc_options opt;
    pmc_report rep;
    double qa[PMM_NACT > 0 ? PMM_NACT : 1], check[PMM_NACT > 0 ? PMM_NACT : 1];
    double oMi[12 * (PMM_TOOL_JOINT + 1)], oMf[12], abc[3];
    pmc_model tool_tree;
    int k, status;
    s->limit_joint = -1;
    for (k = 0; k < PMM_NACT; k++) {
        if (!(joints[k] >= pmm_lower[k] - PMM_FK_LIMIT_MARGIN
              && joints[k] <= pmm_upper[k] + PMM_FK_LIMIT_MARGIN)) {
            s->limit_joint = k;
            s->iterations = 0;
            return PMM_E_LIMIT;
        }
        qa[k] = joints[k] / pmm_unit[k] - pmm_offset[k];
    }
    pmm_options(&opt);
    memset(&rep, 0, sizeof rep);
    status = pmc_fk(&pmm_model, qa, s->q_fk, &opt, s->work, s->iwork, s->q, &rep);
    s->iterations = rep.iterations;
    if (status != PMC_OK)
        return status;
    status = pmm_joints_of(s, s->q, PMM_FK_LIMIT_MARGIN, check);
    if (status != PMM_OK)
        return status;
    /* the tool joint's placement needs the joints before it only (a parent's index is
     * below its child's): the tree FK of the model cut after the tool joint */
    tool_tree = pmm_model;
    tool_tree.njoints = PMM_TOOL_JOINT + 1;
    pmc_forward(&tool_tree, s->q, oMi);
    pmc_frame_placement(oMi, PMM_TOOL_JOINT, pmm_tool_frame, oMf);
    pmm_matrix_rpy(oMf, abc);
    memcpy(s->q_fk, s->q, sizeof s->q_fk);
    for (k = 0; k < 6; k++)
        if (k != 3 && k != 5)
            pose[k] = 0.0;
    if (PMM_TASK_KIND == PMC_TASK_POSITION) {
        pose[3] = pose[5] = 0.0;
    } else {
        pose[4] = abc[1] / pmm_deg;
        for (k = 0; k < 3; k += 2) {
            double v = abc[k] / pmm_deg, prev = pose[3 + k];
            if (isfinite(prev))
                v += 360.0 * floor((prev - v) / 360.0 + 0.5);
            pose[3 + k] = v;
        }
    }
    for (k = 0; k < PMM_NTASK; k++)
        if (pmm_task_letter[k] < 3)
            pose[pmm_task_letter[k]] = oMf[9 + pmm_task_letter[k]] * 1e3;
    return PMM_OK;
}
"""


_COMP_HEAD = r'''component @NAME@ "Kinematics of the pm_pin machine @MACHINE@ on the pm_pin C core";

description """
Generated by pm_pin (pm-pin machine export linuxcnc) from the machine file
@MACHINE@; regenerate rather than edit. Task: @TASK@ (X Y Z [mm], A B C [deg],
R = Rz(C) Ry(B) Rx(A)); joints 0..@LASTJ@: the actuators' machine values [mm or deg].
Inverse kinematics: the core's closed-loop IK of the tool frame from the last
solution; refuses poses it cannot solve or with joints outside their limits.
Forward kinematics: the core's FK from the last pose's configuration; an error
(never a wrong pose) when it cannot converge, changes assembly mode or a joint
is outside its limits. Build: halcompile --install @NAME@.comp (the core's
sources and pmm_model.h next to it).
""";

pin out s32 fk_iterations "Newton iterations of the last forward kinematics call";
pin out bit fk_failed "The last forward kinematics call failed";
pin out s32 fk_error "Code of the last forward kinematics call (0: success)";
pin out u32 fk_calls "Forward kinematics calls since loading";
pin out u32 fk_fail_count "Failed forward kinematics calls since loading (start-up included)";
pin out s32 ik_iterations "Newton iterations of the last inverse kinematics call";
pin out bit ik_failed "The last inverse kinematics call failed";
pin out s32 ik_error "Code of the last inverse kinematics call (0: success)";
pin out s32 ik_limit_joint "Joint (0-based) of the last limit refusal, -1: none";
pin out u32 ik_fail_count "Failed inverse kinematics calls since loading";
option singleton yes;
license "Dual BSD/GPL";
author "pm_pin (generated)";
;;

#include "rtapi_math.h"
#include "kinematics.h"
#include "pmm_model.h"
#include "pmc_linalg.c"
#include "pmc_kin.c"
#include "pmc_solve.c"
#include "pmc_blocks.c"
#include "pmm_kins.c"

static pmm_state pmm_s;
static int pmm_ready;

static void pmm_start(void)
{
    if (!pmm_ready) {
        pmm_init(&pmm_s);
        pmm_ready = 1;
    }
}

static void pmm_pose_in(const EmcPose *pos, double *pose)
{
    pose[0] = pos->tran.x;
    pose[1] = pos->tran.y;
    pose[2] = pos->tran.z;
    pose[3] = pos->a;
    pose[4] = pos->b;
    pose[5] = pos->c;
}

KINEMATICS_TYPE kinematicsType(void)
{
    return KINEMATICS_BOTH;
}

int kinematicsForward(const double *joints, EmcPose *pos,
                      const KINEMATICS_FORWARD_FLAGS *fflags,
                      KINEMATICS_INVERSE_FLAGS *iflags)
{
    struct __comp_state *__comp_inst = __comp_first_inst;
    double pose[6];
    int code;
    (void)fflags;
    (void)iflags;
    pmm_start();
    pmm_pose_in(pos, pose);
    code = pmm_forward(&pmm_s, joints, pose);
    if (__comp_inst) {
        fk_iterations = pmm_s.iterations;
        fk_failed = code != PMM_OK;
        fk_error = code;
        fk_calls = fk_calls + 1;
        if (code != PMM_OK)
            fk_fail_count = fk_fail_count + 1;
    }
    if (code != PMM_OK)
        return code; /* pos untouched: the feedback is marked invalid */
    pos->tran.x = pose[0];
    pos->tran.y = pose[1];
    pos->tran.z = pose[2];
    pos->a = pose[3];
    pos->b = pose[4];
    pos->c = pose[5];
    pos->u = 0.0;
    pos->v = 0.0;
    pos->w = 0.0;
    return 0;
}

int kinematicsInverse(const EmcPose *pos, double *joints,
                      const KINEMATICS_INVERSE_FLAGS *iflags,
                      KINEMATICS_FORWARD_FLAGS *fflags)
{
    struct __comp_state *__comp_inst = __comp_first_inst;
    double pose[6];
    int code;
    (void)iflags;
    (void)fflags;
    pmm_start();
    pmm_pose_in(pos, pose);
    code = pmm_inverse(&pmm_s, pose, joints);
    if (__comp_inst) {
        ik_iterations = pmm_s.iterations;
        ik_failed = code != PMM_OK;
        ik_error = code;
        if (code != PMM_OK) {
            ik_limit_joint = pmm_s.limit_joint;
            ik_fail_count = ik_fail_count + 1;
        }
    }
    return code; /* non-zero: LinuxCNC refuses the move */
}

KINS_NOT_SWITCHABLE
EXPORT_SYMBOL(kinematicsType);
EXPORT_SYMBOL(kinematicsForward);
EXPORT_SYMBOL(kinematicsInverse);
'''


def comp_source(machine: Machine, name: str) -> str:
    """The ``halcompile`` source of the kinematics component ``name`` (module docstring).

    Pins ``<name>.fk-iterations``, ``.fk-failed``, ``.fk-error``, ``.fk-calls``,
    ``.fk-fail-count``, ``.ik-iterations``, ``.ik-failed``, ``.ik-error``,
    ``.ik-limit-joint``, ``.ik-fail-count`` (with '_' written '-' in HAL).
    """
    _check_name(name)
    return (
        _COMP_HEAD.replace("@NAME@", name)
        .replace("@MACHINE@", machine.name)
        .replace("@TASK@", " ".join(machine.task))
        .replace("@LASTJ@", str(machine.n_actuated - 1))
    )


def kins_source() -> str:
    """``pmm_kins.c``: the machine-level IK / FK on the core (plain C99)."""
    return KINS_C


def stepgen_timing(machine: Machine) -> tuple[int, list[float]]:
    """The base thread's period [ns] and each joint's step generator speed limit
    [steps/s] (``STEPGEN_MAXVEL`` times ``SCALE``).

    A step and a space take one base period each. LinuxCNC's stepgen rounds its step
    length to the base period it knows, which is 50000 ns until its pulse function first
    runs: without a realtime kernel the servo thread can run first, and a shorter period
    then doubles the step length (50000 ns rounded up to two periods), halving the step
    rate. So the period is :data:`BASE_PERIOD_NS` wherever the fastest joint's own limit
    fits there with 5 % to spare (each generator limited to the lower of
    :data:`STEPGEN_HEADROOM` over its joint and 0.999 of that rate), and otherwise the
    longest whole microsecond giving every generator its full headroom at 2.2 periods a
    step (on such a machine a non-realtime start can print stepgen's "maximum velocity
    ... is too high"). ValueError below 5000 ns.
    """
    joint = [x.max_velocity * x.drive.scale for x in machine.actuators]
    headroom = [STEPGEN_HEADROOM * r for r in joint]
    f_default = 1e9 / (2 * BASE_PERIOD_NS)
    if 1.05 * max(joint) <= f_default:
        return BASE_PERIOD_NS, [min(r, 0.999 * f_default) for r in headroom]
    rate = max(headroom)
    base_ns = int(math.floor(1e9 / (2.2 * rate) / 1000.0) * 1000)
    if base_ns < 5000:
        raise ValueError(
            f"the fastest joint needs {rate:.0f} steps/s: a base period of {base_ns} ns, "
            "below 5000 ns (use fewer microsteps or a lower max_velocity)"
        )
    return base_ns, headroom


def core_sources() -> dict[str, str]:
    """The core's C sources by file name (pm_pin/core/)."""
    from pm_pin import core

    here = Path(core.__file__).parent
    return {n: (here / n).read_text() for n in CORE_SOURCES}


def harness_source(name: str) -> str:
    """A host C program of the generated kinematics (no LinuxCNC), for checks and timing.

    It reads commands from stdin, one a line, and prints one line each:
    ``i x y z a b c`` -> ``status j0 ... jn-1`` (IK); ``f j0 ... jn-1 x y z a b c`` (the
    joints, then the previous pose) -> ``status x y z a b c`` (FK); ``r`` resets the state
    to home; ``t N x y z a b c`` times N IK calls at that pose (warm: from its own
    solution) and N FK calls of its joints, and the bare tree FK (``pmc_forward``) of the
    same model, then N IK calls along a triangle wave of 0.01 mm (or deg) steps on every
    task coordinate (a servo loop's moving pose: Newton steps and both mode checks),
    printing ``status ik_us fk_us tree_us ik_moving_us`` (CPU time per call).
    """
    return (
        '#include "pmm_model.h"\n#include "pmc_linalg.c"\n#include "pmc_kin.c"\n'
        '#include "pmc_solve.c"\n#include "pmc_blocks.c"\n#include "pmm_kins.c"\n'
        + r"""
#include <stdio.h>
#include <time.h>

static double pmm_now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t); /* CPU time: fair on a loaded host */
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(void)
{
    static pmm_state s;
    char line[4096];
    int k;
    pmm_init(&s);
    while (fgets(line, sizeof line, stdin)) {
        double pose[6] = {0}, joints[PMM_NACT > 0 ? PMM_NACT : 1];
        int status, n = 0, used = 0, pos = 0;
        char *p = line + 1;
        if (line[0] == 'r') {
            pmm_init(&s);
            printf("0\n");
        } else if (line[0] == 'i') {
            for (k = 0; k < 6; k++, p += used)
                sscanf(p, "%lf%n", &pose[k], &used);
            status = pmm_inverse(&s, pose, joints);
            printf("%d", status);
            for (k = 0; k < PMM_NACT; k++)
                printf(" %.17g", status ? 0.0 : joints[k]);
            printf("\n");
        } else if (line[0] == 'f') {
            for (k = 0; k < PMM_NACT; k++, p += used)
                sscanf(p, "%lf%n", &joints[k], &used);
            for (k = 0; k < 6; k++, p += used)
                sscanf(p, "%lf%n", &pose[k], &used);
            status = pmm_forward(&s, joints, pose);
            printf("%d", status);
            for (k = 0; k < 6; k++)
                printf(" %.17g", pose[k]);
            printf("\n");
        } else if (line[0] == 't') {
            double t0, t_ik, t_fk, t_tree, t_move, out[6], oMi[12 * PMM_NJOINTS], sink = 0.0;
            sscanf(p, "%d%n", &n, &used);
            p += used;
            for (k = 0; k < 6; k++, p += used)
                sscanf(p, "%lf%n", &pose[k], &used);
            status = pmm_inverse(&s, pose, joints);
            t0 = pmm_now();
            for (k = 0; k < n; k++)
                status |= pmm_inverse(&s, pose, joints);
            t_ik = (pmm_now() - t0) / n;
            memcpy(out, pose, sizeof out);
            status |= pmm_forward(&s, joints, out);
            t0 = pmm_now();
            for (k = 0; k < n; k++)
                status |= pmm_forward(&s, joints, out);
            t_fk = (pmm_now() - t0) / n;
            t0 = pmm_now();
            for (k = 0; k < n; k++) {
                pmc_forward(&pmm_model, s.q_fk, oMi);
                sink += oMi[12 * PMM_NJOINTS - 1];
            }
            t_tree = (pmm_now() - t0) / n;
            memcpy(out, pose, sizeof out);
            t0 = pmm_now();
            for (k = 0; k < n; k++) { /* a triangle wave of 0.01 mm or deg steps */
                double d = 0.01 * (double)((k & 64) ? 64 - (k & 63) : (k & 63));
                for (pos = 0; pos < PMM_NTASK; pos++)
                    out[pmm_task_letter[pos]] = pose[pmm_task_letter[pos]] + d;
                status |= pmm_inverse(&s, out, joints);
            }
            t_move = (pmm_now() - t0) / n;
            printf("%d %.6g %.6g %.6g %.6g\n", status + (int)(sink * 0.0), 1e6 * t_ik,
                   1e6 * t_fk, 1e6 * t_tree, 1e6 * t_move);
        }
        fflush(stdout);
    }
    return 0;
}
"""
    )


# ------------------------------------------------------------- limits
def _ik_ok(machine: Machine, task_si: FloatArray, guess: FloatArray | None) -> FloatArray | None:
    try:
        q = machine.ik_q(task_si, guess)
        machine.check_limits(machine.from_joint(machine.cm.actuated(q)))
        return q
    except (ConvergenceError, JointLimitViolation):
        return None


def axis_box(
    machine: Machine, margin: float = 0.5, reach_mm: float = 500.0, reach_deg: float = 45.0
) -> tuple[FloatArray, FloatArray]:
    """A box of task coordinates [mm, deg] around home that the IK reaches within limits.

    Along each task coordinate alone, from home, the reach on each side (steps of 1/100
    of ``reach_mm`` or ``reach_deg``, walked until the IK or a joint limit refuses),
    times ``margin``; then the box shrinks (x 0.8) until every corner is reachable too.
    Not a workspace map: LinuxCNC's IK still refuses a pose inside it that fails.
    """
    units = _task_units(machine)
    home = machine.home_task * units
    lo, hi = home.copy(), home.copy()
    q_home = machine.cm.q_home
    for k, letter in enumerate(machine.task):
        span = reach_mm if letter in "XYZ" else reach_deg
        step = span / 100.0
        for sign, edge in ((-1.0, lo), (1.0, hi)):
            guess, reach = q_home, 0.0
            for n in range(1, 101):
                t = home.copy()
                t[k] += sign * n * step
                q = _ik_ok(machine, t / units, guess)
                if q is None:
                    break
                guess, reach = q, n * step
            edge[k] = home[k] + sign * margin * reach
    for _ in range(30):
        corners = [np.array(c) for c in itertools.product(*zip(lo, hi, strict=True))]
        if all(_ik_ok(machine, c / units, q_home) is not None for c in corners):
            break
        lo, hi = home + 0.8 * (lo - home), home + 0.8 * (hi - home)
    return lo, hi


def _rate_gain(machine: Machine, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """Per joint, the largest sum over task coordinates of |d joint / d task| on the box's
    corners and home [mm or deg per mm or deg] (finite differences of the IK)."""
    units, junits = _task_units(machine), _machine_units(machine)
    home = machine.home_task * units
    points = [home] + [np.array(c) for c in itertools.product(*zip(lo, hi, strict=True))]
    gain = np.zeros(machine.n_actuated)
    h = 1e-4
    for t in points:
        q0 = _ik_ok(machine, t / units, machine.cm.q_home)
        if q0 is None:
            continue
        row = np.zeros(machine.n_actuated)
        for k in range(len(t)):
            d = np.zeros(len(t))
            d[k] = h
            jp = machine.ik((t + d) / units, q0) * junits
            jm = machine.ik((t - d) / units, q0) * junits
            row += np.abs(jp - jm) / (2 * h)
        gain = np.maximum(gain, row)
    return gain


# ------------------------------------------------------------- INI, HAL, program
def _world_home(machine: Machine) -> FloatArray:
    """The home pose as LinuxCNC's X Y Z A B C [mm, deg] (0 for letters outside the task)."""
    pose = np.zeros(6)
    for k, letter in enumerate(machine.task):
        pose[_LETTERS.index(letter)] = machine.home_task[k] * _task_units(machine)[k]
    return pose


def ini_source(
    machine: Machine,
    name: str,
    box: tuple[FloatArray, FloatArray],
    display: str = "axis",
    kinematics: str | None = None,
) -> str:
    """The INI file text. ``kinematics``: ``[KINS] KINEMATICS`` (default ``name``)."""
    lo, hi = box
    junits = _machine_units(machine)
    n = machine.n_actuated
    vmax = machine.limits.max_velocity * junits
    amax = machine.limits.max_acceleration * junits
    gain = np.maximum(_rate_gain(machine, lo, hi), 1e-12)
    axis_v = float(np.min(vmax / gain))
    axis_a = float(np.min(amax / gain))
    linear = any(k in "XYZ" for k in machine.task)
    base_ns, step_rates = stepgen_timing(machine)
    out = [
        f"""# pm_pin: LinuxCNC 2.9 configuration of machine {machine.name!r}
# (pm-pin machine export linuxcnc); regenerate rather than edit.
# Task {" ".join(machine.task)}: X Y Z [mm], A B C [deg] about the world's X, Y, Z,
# R = Rz(C) Ry(B) Rx(A). Joints 0..{n - 1}: {", ".join(a.joint for a in machine.actuators)}.

[EMC]
VERSION = 1.1
MACHINE = pm_pin {machine.name}
DEBUG = 0

[DISPLAY]
DISPLAY = {display}
OPEN_FILE = {name}.ngc
POSITION_OFFSET = MACHINE
POSITION_FEEDBACK = ACTUAL
MAX_FEED_OVERRIDE = 1.0
CYCLE_TIME = 0.100

[TASK]
TASK = milltask
CYCLE_TIME = 0.010

[RS274NGC]
PARAMETER_FILE = {name}.var

[EMCMOT]
EMCMOT = motmod
COMM_TIMEOUT = 1.0
# [ns]: a step and a space of one base period each, at up to {max(step_rates):.0f} steps/s
# (the fastest step generator; pm_pin.export.linuxcnc_machine.stepgen_timing)
BASE_PERIOD = {base_ns}
SERVO_PERIOD = {SERVO_PERIOD_NS}

[EMCIO]
EMCIO = io
CYCLE_TIME = 0.100
TOOL_TABLE = {name}.tbl

[HAL]
HALFILE = {name}.hal

[KINS]
KINEMATICS = {kinematics or name}
JOINTS = {n}

[TRAJ]
COORDINATES = {" ".join(machine.task)}
# The machine's home pose, X Y Z [mm] A B C [deg]: where LinuxCNC starts the forward
# kinematics after homing (an iterative one such as genhexkins needs a start near it).
HOME = {" ".join(_ini(x) for x in _world_home(machine))}
LINEAR_UNITS = mm
ANGULAR_UNITS = degree
# Speeds of one coordinate at a time that keep every joint under its limits on the
# box (joint limit / largest summed joint rate per task unit).
DEFAULT_LINEAR_VELOCITY = {_ini(axis_v / 2)}
MAX_LINEAR_VELOCITY = {_ini(axis_v)}
DEFAULT_LINEAR_ACCELERATION = {_ini(axis_a)}
MAX_LINEAR_ACCELERATION = {_ini(axis_a)}
"""
    ]
    if not linear:
        out.append(f"DEFAULT_ANGULAR_VELOCITY = {_ini(axis_v / 2)}\n")
    for k, letter in enumerate(machine.task):
        out.append(
            f"""
[AXIS_{letter}]
# [{"mm" if letter in "XYZ" else "deg"}]: reachable within the joint limits (axis_box)
MIN_LIMIT = {_ini(lo[k])}
MAX_LIMIT = {_ini(hi[k])}
MAX_VELOCITY = {_ini(axis_v)}
MAX_ACCELERATION = {_ini(axis_a)}
"""
        )
    for i, a in enumerate(machine.actuators):
        u = junits[i]
        scale = a.drive.scale / u  # steps per mm or deg
        kind = "LINEAR" if a.kind == "prismatic" else "ANGULAR"
        out.append(
            f"""
[JOINT_{i}]
# {a.joint}: machine value [{machine.units()[i]}] (URDF value + {_ini(a.offset * u)})
TYPE = {kind}
MIN_LIMIT = {_ini(a.lower * u)}
MAX_LIMIT = {_ini(a.upper * u)}
MAX_VELOCITY = {_ini(a.max_velocity * u)}
MAX_ACCELERATION = {_ini(a.max_acceleration * u)}
STEPGEN_MAXVEL = {_ini(step_rates[i] / scale)}
STEPGEN_MAXACCEL = {_ini(STEPGEN_HEADROOM * a.max_acceleration * u)}
# [steps/{machine.units()[i]}] = full steps/rev x microsteps / lead
SCALE = {_ini(scale)}
FERROR = 1.0
MIN_FERROR = 0.25
# No switches: the machine is assumed at home when homed.
HOME = {_ini(a.home * u)}
HOME_OFFSET = {_ini(a.home * u)}
HOME_SEARCH_VEL = 0.0
HOME_LATCH_VEL = 0.0
HOME_USE_INDEX = NO
HOME_IGNORE_LIMITS = NO
HOME_SEQUENCE = 0
"""
        )
    return "".join(out)


def hal_source(
    machine: Machine, name: str, kinematics_setup: Sequence[str] = (), steppers: bool = True
) -> str:
    """The HAL file text: motion, the kinematics and one simulated stepper per joint.

    ``kinematics_setup``: HAL lines after loading the kinematics (e.g. another module's
    ``setp``). ``steppers=False``: each joint's command looped back as its feedback, no
    step generator (a kinematics check that a loaded, non-realtime host cannot upset).
    """
    n = machine.n_actuated
    out = [
        f"# pm_pin: HAL of machine {machine.name!r} (pm-pin machine export linuxcnc)\n",
        "loadrt [KINS]KINEMATICS\n",
        *(line + "\n" for line in kinematics_setup),
        "loadrt [EMCMOT]EMCMOT base_period_nsec=[EMCMOT]BASE_PERIOD "
        "servo_period_nsec=[EMCMOT]SERVO_PERIOD num_joints=[KINS]JOINTS\n",
    ]
    if not steppers:
        out.append(
            "addf motion-command-handler servo-thread\naddf motion-controller servo-thread\n"
        )
        for i in range(n):
            out.append(f"net j{i}-pos joint.{i}.motor-pos-cmd => joint.{i}.motor-pos-fb\n")
    else:
        out.append(
            f"loadrt stepgen step_type={','.join(['0'] * n)}\n\n"
            "addf stepgen.make-pulses base-thread\naddf stepgen.capture-position servo-thread\n"
            "addf motion-command-handler servo-thread\naddf motion-controller servo-thread\n"
            "addf stepgen.update-freq servo-thread\n"
        )
    for i in range(n if steppers else 0):
        out.append(
            f"""
# Joint {i} ({machine.actuators[i].joint}): loop closed on the step generator's count
setp stepgen.{i}.position-scale [JOINT_{i}]SCALE
setp stepgen.{i}.maxvel [JOINT_{i}]STEPGEN_MAXVEL
setp stepgen.{i}.maxaccel [JOINT_{i}]STEPGEN_MAXACCEL
net j{i}-pos-cmd joint.{i}.motor-pos-cmd => stepgen.{i}.position-cmd
net j{i}-pos-fb stepgen.{i}.position-fb => joint.{i}.motor-pos-fb
net j{i}-enable joint.{i}.amp-enable-out => stepgen.{i}.enable
net j{i}-step <= stepgen.{i}.step
net j{i}-dir <= stepgen.{i}.dir
"""
        )
    out.append(
        "\n# No E-stop chain and no tool changer: loop the I/O controller back.\n"
        "net estop-loop iocontrol.0.user-enable-out => iocontrol.0.emc-enable-in\n"
        "net tool-prep-loop iocontrol.0.tool-prepare => iocontrol.0.tool-prepared\n"
        "net tool-change-loop iocontrol.0.tool-change => iocontrol.0.tool-changed\n"
    )
    return "".join(out)


def program_lines(machine: Machine, box: tuple[FloatArray, FloatArray]) -> list[str]:
    """G0 moves to home, then to a few poses inside the box, then home ([mm, deg])."""
    lo, hi = box
    home = machine.home_task * _task_units(machine)
    fractions = ((0.5, 0.0), (-0.5, 0.3), (0.3, -0.6), (-0.4, -0.4), (0.7, 0.5))
    lines = []

    def move(t: FloatArray) -> str:
        return "G0 " + " ".join(f"{k}{v:.4f}" for k, v in zip(machine.task, t, strict=True))

    lines.append(move(home))
    for f0, f1 in fractions:
        t = home.copy()
        for k in range(len(t)):
            f = f0 if k % 2 == 0 else f1
            t[k] = home[k] + f * ((hi[k] - home[k]) if f >= 0 else (home[k] - lo[k]))
        lines.append(move(t))
    lines.append(move(home))
    return lines


def program_source(machine: Machine, box: tuple[FloatArray, FloatArray]) -> str:
    """A short G-code program of :func:`program_lines`."""
    return (
        f"(pm_pin: a few poses of machine {machine.name} inside its axis box)\nG21 G90 G94\n"
        + "\n".join(program_lines(machine, box))
        + "\nM2\n"
    )


def write_machine_linuxcnc(
    machine: Machine | str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    name: str | None = None,
    display: str = "axis",
    kinematics: str | None = None,
    kinematics_setup: Sequence[str] = (),
    box: tuple[FloatArray, FloatArray] | None = None,
    steppers: bool = True,
) -> list[Path]:
    """Write the LinuxCNC configuration of a machine into ``out_dir`` (module docstring).

    Files: ``<name>.comp``, ``pmm_model.h``, ``pmm_kins.c``, the core's sources,
    ``<name>.ini``, ``<name>.hal``, ``<name>.ngc``, ``<name>.tbl`` and (unless it exists)
    ``<name>.var``, all or none. To run::

        sudo halcompile --install DIR/<name>.comp
        linuxcnc DIR/<name>.ini

    Args:
        machine: A :class:`~pm_pin.machine.model.Machine` or a machine file.
        out_dir: Folder (created if missing).
        name: Component name (default :func:`component_name`).
        display: ``[DISPLAY] DISPLAY`` (a program started as ``prog -ini FILE``).
        kinematics: ``[KINS] KINEMATICS`` (default: the component; another module, e.g.
            ``lineardeltakins``, to compare with it on the same configuration).
        kinematics_setup: HAL lines after ``loadrt [KINS]KINEMATICS``.
        box: Axis limits [mm, deg] (default :func:`axis_box`).
        steppers: Simulated step generators (default), else joints looped back
            (:func:`hal_source`).

    Returns:
        The paths written.
    """
    m = machine if isinstance(machine, Machine) else Machine.load(machine)
    nm = _check_name(name or component_name(m))
    if not display or any(ch in display for ch in "\n\r"):
        raise ValueError(f"display must be one line naming a program, got {display!r}")
    b = axis_box(m) if box is None else box
    out = Path(out_dir)
    files = {
        out / f"{nm}.comp": comp_source(m, nm),
        out / "pmm_model.h": model_header(m, nm),
        out / "pmm_kins.c": kins_source(),
        out / f"{nm}.ini": ini_source(m, nm, b, display, kinematics),
        out / f"{nm}.hal": hal_source(m, nm, kinematics_setup, steppers),
        out / f"{nm}.ngc": program_source(m, b),
        out / f"{nm}.tbl": "; pm_pin: no tools\n",
    }
    files.update({out / k: v for k, v in core_sources().items()})
    var = out / f"{nm}.var"
    if not var.exists():
        files[var] = ""
    with OutputSet() as staged:
        for path, text in files.items():
            staged.add_text(path, text)
        return staged.commit()
