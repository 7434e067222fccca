"""Headless LinuxCNC driver for any machine: MDI moves, joint commands read from HAL after each.

The ``[DISPLAY] DISPLAY`` program of a headless run of a configuration from
:mod:`pm_pin.export.linuxcnc_machine`. It runs under Debian's ``/usr/bin/python3``
(standard library and LinuxCNC's ``linuxcnc`` and ``hal`` modules only; never pm_pin).

Environment: ``PM_PIN_LCNC_PLAN`` (JSON: ``{"timeout_s": 20, "joints": 3, "mdi": ["G0 X1",
...]}``) and ``PM_PIN_LCNC_RESULT`` (the JSON written). It resets E-stop, turns the
machine on, homes every joint, then sends each line in MDI mode, waits until motion is
idle and in position, and records ``joint.N.motor-pos-cmd`` and ``joint.N.motor-pos-fb``
(HAL, [mm or deg]: the command and the feedback, a step generator's count), the
commanded task position (X Y Z [mm], A B C [deg]) and the error messages; and
the task position after homing (``homed_task``: the forward kinematics of the home joints).
"""

from __future__ import annotations

import json
import os
import sys
import time
import traceback
from typing import Any


def main() -> int:
    """Run the plan; 0 when every step ran (refused moves are recorded, not fatal)."""
    here = os.path.dirname(os.path.abspath(__file__))  # pm_pin's linuxcnc.py is not theirs
    sys.path[:] = [p for p in sys.path if os.path.abspath(p or os.curdir) != here]
    import hal
    import linuxcnc as lc

    with open(os.environ["PM_PIN_LCNC_PLAN"]) as fh:
        plan = json.load(fh)
    result: dict[str, Any] = {"ok": False, "moves": []}
    timeout = float(plan.get("timeout_s", 20.0))
    n = int(plan["joints"])
    st, cmd, err = lc.stat(), lc.command(), lc.error_channel()
    halcomp = hal.component(f"pm-pin-mdriver-{os.getpid()}")  # hal.get_value() needs one
    halcomp.ready()
    errors: list[str] = []

    def drain() -> list[str]:
        new = []
        while True:
            e = err.poll()
            if not e:
                return new
            new.append(str(e[1]))
            errors.append(str(e[1]))

    def wait(what: str, pred: Any) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            st.poll()
            if pred(st):
                return
            time.sleep(0.02)
        raise TimeoutError(f"waiting for {what}; errors: {errors}")

    def mode(m: int) -> None:
        cmd.mode(m)
        cmd.wait_complete(timeout)
        wait(f"mode {m}", lambda s: s.task_mode == m)

    try:
        wait("LinuxCNC status", lambda s: True)
        cmd.state(lc.STATE_ESTOP_RESET)
        cmd.wait_complete(timeout)
        cmd.state(lc.STATE_ON)
        cmd.wait_complete(timeout)
        wait("machine on", lambda s: s.task_state == lc.STATE_ON)
        mode(lc.MODE_MANUAL)
        cmd.teleop_enable(0)
        cmd.wait_complete(timeout)
        cmd.home(-1)
        cmd.wait_complete(timeout)
        wait("all joints homed", lambda s: all(s.homed[:n]))
        time.sleep(0.05)
        st.poll()
        result["homed_task"] = list(st.position[:6])  # the forward kinematics at home
        mode(lc.MODE_MDI)
        for line in plan["mdi"]:
            drain()
            cmd.mdi(line)
            cmd.wait_complete(timeout)
            wait(line, lambda s: s.interp_state == lc.INTERP_IDLE and s.queue == 0 and s.inpos)
            time.sleep(0.05)
            st.poll()
            result["moves"].append(
                {
                    "mdi": line,
                    "motor_pos_cmd": [hal.get_value(f"joint.{i}.motor-pos-cmd") for i in range(n)],
                    "motor_pos_fb": [hal.get_value(f"joint.{i}.motor-pos-fb") for i in range(n)],
                    "joint_cmd": list(st.joint_position[:n]),
                    "task_cmd": list(st.position[:6]),
                    "errors": drain(),
                }
            )
        result["errors"] = errors
        cmd.state(lc.STATE_OFF)
        cmd.wait_complete(timeout)
        result["ok"] = True
        return 0
    except Exception:
        result["fatal"] = traceback.format_exc()
        return 1
    finally:
        with open(os.environ["PM_PIN_LCNC_RESULT"], "w") as fh:
            json.dump(result, fh, indent=1)


if __name__ == "__main__":
    sys.exit(main())
