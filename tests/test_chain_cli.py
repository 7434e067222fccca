"""``pm-pin chain verify|fk|ik|view``: outputs, exit status, one-line errors."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pytest

from pm_pin.cli import main

DATA = Path(__file__).resolve().parent / "data"
OWN = DATA / "own"
EPR = DATA / "example_parallel_robots"
_spec = importlib.util.spec_from_file_location("own_generate", OWN / "generate.py")
assert _spec is not None and _spec.loader is not None
GEN = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(GEN)


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(["chain", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def _files(folder: Path, yml: str = "robot.yaml") -> list[str]:
    return [str(folder / "robot.urdf"), str(folder / yml)]


def test_verify_prints_the_mobility_table(capsys) -> None:
    code, out, err = run(capsys, "verify", *_files(EPR / "wl16_like"))
    assert code == 0, err
    assert "DOF by Jacobian rank        12" in out
    assert "  of which idle             6" in out
    assert out.rstrip().endswith("verified")


def test_verify_json_and_a_chain_that_moves_with_its_actuators_locked(capsys) -> None:
    code, out, _ = run(capsys, "verify", *_files(EPR / "disney_like"), "--json")
    report = json.loads(out)
    assert code == 1 and report["verified"] is False
    assert (report["jacobian_dof"], report["uncontrolled_dof"], report["idle_dof"]) == (9, 1, 2)
    assert report["home_source"].startswith("assembled from neutral")


def test_fk_of_the_four_bar_matches_the_loop_equation(capsys) -> None:
    theta = math.radians(100.0)
    code, out, _ = run(
        capsys,
        "fk",
        *_files(OWN / "four_bar"),
        "--values",
        "100",
        "--json",
        "--frame",
        "coupler_tip",
    )
    assert code == 0
    res = json.loads(out)
    assert res["actuated_values_si"] == pytest.approx([theta])
    phi, _ = GEN.four_bar_angles(theta)
    a, b = GEN.FOUR_BAR["a"], GEN.FOUR_BAR["b"]
    tip = [a * math.cos(theta) + b * math.cos(phi), a * math.sin(theta) + b * math.sin(phi)]
    assert res["pose"]["position_m"][:2] == pytest.approx(tip, abs=1e-10)
    assert res["closure_residual"] < 1e-12


def test_ik_of_the_stewart_platform_gives_the_leg_lengths(capsys) -> None:
    code, out, _ = run(
        capsys,
        "ik",
        *_files(OWN / "stewart"),
        "--frame",
        "platform_centre",
        "--position-mm",
        "10",
        "-5",
        "310",
        "--rpy-deg",
        "2",
        "-1",
        "3",
        "--json",
    )
    assert code == 0
    s = np.array(json.loads(out)["actuated_values_si"])
    import pinocchio as pin

    R = pin.rpy.rpyToMatrix(*np.radians([2.0, -1.0, 3.0]))
    B, P = GEN.stewart_points()
    home = np.linalg.norm(P + np.array([0, 0, GEN.STEWART["height"]]) - B, axis=1)
    legs = np.linalg.norm(np.array([0.010, -0.005, 0.310]) + P @ R.T - B, axis=1) - home
    assert np.allclose(s, legs, atol=1e-10)


def test_text_outputs_carry_units(capsys) -> None:
    code, out, _ = run(capsys, "fk", *_files(OWN / "stewart"), "--values", *["5"] * 6)
    assert code == 0 and out.count(" mm") == 6
    code, out, _ = run(
        capsys, "fk", *_files(OWN / "agile_eye"), "--values", "5", "-5", "3", "--relative"
    )
    assert code == 0 and out.count(" deg") == 3


@pytest.mark.parametrize(
    ("argv", "code", "match"),
    [
        (
            [
                "ik",
                *_files(OWN / "four_bar"),
                "--frame",
                "coupler_tip",
                "--position-mm",
                "5000",
                "0",
                "0",
            ],
            1,
            "no solution",
        ),
        (
            ["fk", *_files(OWN / "stewart"), "--values", "500", "-200", "0", "0", "0", "0"],
            1,
            "no solution",
        ),
        (["verify", str(OWN / "four_bar/robot.urdf"), "/nonexistent.yaml"], 2, "cannot read"),
        (["fk", *_files(OWN / "four_bar"), "--values", "1", "2"], 2, "takes 1 numbers"),
        (["fk", *_files(OWN / "four_bar"), "--values", "nan"], 2, "finite"),
        (
            ["ik", *_files(OWN / "four_bar"), "--frame", "nope", "--position-mm", "0", "0", "0"],
            2,
            "not a frame",
        ),
        (["ik", *_files(OWN / "four_bar"), "--frame", "pin"], 2, "--position-mm, --rpy-deg"),
        (["verify", *_files(EPR / "kangaroo_like")], 2, "as points ('3d') every loop closes"),
        (["view", *_files(EPR / "cassie_like"), "--html", "/tmp/never.html"], 2, "--no-meshes"),
        (
            ["view", *_files(OWN / "four_bar"), "--amplitude-mm", "-1", "--html", "/tmp/x.html"],
            2,
            "--amplitude-mm",
        ),
    ],
)
def test_errors_exit_with_one_line(capsys, argv: list[str], code: int, match: str) -> None:
    got, _, err = run(capsys, *argv)
    assert got == code
    assert match in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_view_writes_one_html_file(tmp_path: Path, capsys) -> None:
    out_file = tmp_path / "cassie.html"
    code, out, err = run(
        capsys,
        "view",
        *_files(EPR / "cassie_like"),
        "--no-meshes",
        "--sweep",
        "--html",
        str(out_file),
    )
    assert code == 0 and str(out_file) in err and "wrote" not in out
    html = out_file.read_text(encoding="utf-8")
    assert "MeshCat.Viewer" in html and "pm_pin: onshape" in html
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cassie.html"]


def test_fk_relative_says_its_output_is_absolute(capsys) -> None:
    """--relative takes offsets from home; the output names both, and which is which."""
    files = [str(EPR / "5bar_linkage" / f) for f in ("robot.urdf", "robot.yaml")]
    code, out, _ = run(capsys, "fk", *files, "--values", "10", "-5", "--relative", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["actuated_values_are"] == "absolute"
    offsets = np.degrees(data["actuated_offsets_from_home_si"])
    np.testing.assert_allclose(offsets, [10.0, -5.0], atol=1e-9)
    assert not np.allclose(np.degrees(data["actuated_values_si"]), offsets)
    code, out, _ = run(capsys, "fk", *files, "--values", "10", "-5", "--relative")
    assert code == 0 and "absolute" in out and "from home" in out
    row = next(line for line in out.splitlines() if line.strip().startswith("mot1"))
    assert row.split()[2] == "10.000000"  # absolute, then the offset given
