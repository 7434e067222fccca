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


def test_status_on_stderr_results_on_stdout(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    """size --plot and workspace --plot report their files the same way: on stderr."""
    for argv in (
        ["size", "--json", "--plot", str(tmp_path / "size.png")],
        ["workspace", "--resolution-deg", "6", "--json", "--plot", str(tmp_path / "ws.png")],
    ):
        code, out, err = run(capsys, *argv)
        assert code == 0, err
        json.loads(out)  # stdout holds only the result
        assert f"pm-pin {argv[0]}: wrote {argv[-1]}" in err


def test_no_command_prints_a_status_line_on_stdout() -> None:
    import pm_pin.cli

    folder = Path(pm_pin.cli.__file__).parent
    for path in folder.glob("*.py"):
        text = path.read_text(encoding="utf-8")
        for needle in ('print(f"wrote', 'print(f"created folder', "print(f'wrote"):
            assert needle not in text, f"{path.name}: use _common.wrote / status (stderr)"


def test_the_sizing_legend_covers_no_curve() -> None:
    """The left panel's legend lies outside the torque-speed axes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from pm_pin import Mechanism
    from pm_pin.drive.sizing import sizing_figure
    from pm_pin.machine.sizing import size_drive

    fig = sizing_figure(size_drive(Mechanism(), paper_motion("xyz", samples=101)))

    renderer = FigureCanvasAgg(fig).get_renderer()
    ax = fig.axes[0]
    box, legend = ax.get_window_extent(renderer), ax.get_legend().get_window_extent(renderer)
    assert legend.y1 <= box.y0 or legend.x0 >= box.x1, (legend, box)


def test_the_pose_plan_report_reads_as_words() -> None:
    from pm_pin.calibration.planning import PosePlan

    plan = PosePlan(
        angles=np.zeros((4, 3)),
        joints=np.zeros((4, 3)),
        log_det=1.0,
        random_log_det=0.5,
        factor=1.2,
        std_plan=np.array([0.3, 0.948, 0.5]),
        std_random=np.array([0.4, 0.95, 0.7]),
        parameters=("a", "rod1", "c"),
        candidates=100,
    )
    text = plan.report()
    assert "tolerances against" not in text
    assert "(rod1) stays uncertain to 0.948 x its tolerance" in text
    assert "0.95 x with random ones (1 = no better than before measuring)" in text
