"""What the command line says: status on stderr and results on stdout, messages that
name what the user gave, warnings and progress as one line each."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pm_pin.cli import main
from pm_pin.trajectory import paper_motion


def run(capsys, *argv: str) -> tuple[int, str, str]:  # type: ignore[no-untyped-def]
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_size_says_which_current_setting_gives_the_torque(capsys) -> None:  # type: ignore[no-untyped-def]
    code, out, _ = run(capsys, "size", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["current_setting"] == "peak" and data["phase_current_peak_A"] == 2.0
    assert "as the driver's peak current" in data["available_torque_from"]
    _code, out, _ = run(capsys, "size")
    assert "set as the driver's peak current" in out


def test_an_estimated_rate_warns_in_one_line(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    traj = paper_motion("xyz", samples=101, profile="smooth")
    path = tmp_path / "angles.csv"
    data = np.hstack([traj.t[:, None], np.degrees(traj.euler_xyz)])
    np.savetxt(path, data, delimiter=",", header="t_s,alpha_deg,beta_deg,gamma_deg", comments="")
    code, out, err = run(capsys, "size", "--trajectory", str(path))
    assert code == 0 and "PASS" in out
    assert err.startswith("pm-pin size: warning: trajectory 'angles'") and err.count("\n") == 1
    code, _out, err = run(
        capsys, "size", "--trajectory", str(path), "--max-rate-error-percent", "1"
    )
    assert code == 2 and "--max-rate-error-percent" in err and err.count("\n") == 1
