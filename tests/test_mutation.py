"""The mutation list stays usable, and a few of its mutants are killed (a smoke run).

The full run (``tools/mutate.py``, about half an hour) is a scheduled job, ``.ci/mutation``;
here every snippet must still match its file exactly once (an edit that changes one
makes the mutant stale: update it in ``tools/mutants.toml``), and five mutants from
different modules are applied to a copy of the source tree and run against the test that
must kill them.
"""

from __future__ import annotations

import importlib.util
import shutil
import sys
from pathlib import Path
from types import ModuleType

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _tool() -> ModuleType:
    spec = importlib.util.spec_from_file_location("pm_pin_mutate", ROOT / "tools" / "mutate.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while being built
    spec.loader.exec_module(module)
    return module


MUTATE = _tool()
LIST = MUTATE.load_mutants()
EQUIVALENT = MUTATE.load_equivalent()

#: The modules the list must cover (issues 18 and 27), with at least this many mutants each.
MODULES = {
    "psus/closed_form": 20,
    "psus/model": 8,
    "psus/dynamics": 10,
    "drive": 40,
    "machine": 10,
    "psus/workspace": 15,
    "psus/params": 8,
    "psus/mobility": 5,
    "trajectory": 8,
    "core/psus": 25,
    "export/linuxcnc": 8,
    "cli": 8,
    # issue 27: every package (at least 10, or one per 50 lines)
    "planning": 40,
    "validate": 10,
    "chain": 80,
    "calibration": 48,
    "study": 58,
    "machine/file": 40,
    "machine/engines": 20,
    "machine/workspace": 12,
    "machine/orientations": 7,
    "core/grid": 10,
    "planning/machine_topp": 10,
    # issue 27: the any-machine code of issue 24 (tools/mutants/machine.toml)
    "machine/protocol": 10,
    "machine/moves": 10,
    "planning/limits": 20,
    # the compiled chain core (tools/mutants/core.toml; its C is rebuilt per mutant)
    "core/kin": 30,
    "core/solve": 18,
    "core/linalg": 10,
    "core/chain": 22,
    "drive/axis_sizing": 17,
    "planning/limits/rail_friction": 10,
    "planning/paper_plan": 12,
    "export/linuxcnc_machine": 22,
    "core/blocks": 18,
}


def test_every_snippet_matches_exactly_once() -> None:
    problems = MUTATE.check_list(LIST, EQUIVALENT)
    assert not problems, "\n".join(problems)


def test_the_list_covers_every_module() -> None:
    assert len(LIST.mutants) >= 350
    counts = {name: 0 for name in MODULES}
    for m in LIST.mutants:
        counts[m.module] = counts.get(m.module, 0) + 1
    for name, least in MODULES.items():
        assert counts[name] >= least, f"{name}: {counts[name]} mutants, want {least}"
    # the C kernel (LinuxCNC component, servo loop, batch IK, dynamics) is mutated in its
    # source, which the binding rebuilds where it differs from the build
    assert sum(m.file == "core/pmc_psus.c" for m in LIST.mutants) >= 20


def test_equivalent_mutants_say_why() -> None:
    ids = {m.id for m in LIST.mutants}
    assert EQUIVALENT, "tests/EQUIVALENT_MUTANTS.md lists no mutant"
    for mid, reason in EQUIVALENT.items():
        assert mid in ids
        assert len(reason) > 40, f"{mid}: say why it cannot change behaviour"


SMOKE = [
    ("screw-reflected-pi", "tests/test_drive.py::test_screw_inertia_is_a_solid_cylinder"),
    (
        "stepgen-gap-from-first-step",
        "tests/test_drive.py::test_direction_change_gap_and_its_limit",
    ),
    ("cf-fk-all-no-dedup", "tests/test_closed_form.py::test_fk_all_reports_merged_modes_once"),
    (
        "c-fk-angles-not-unwrapped",
        "tests/test_linuxcnc.py::test_c_fk_keeps_whole_turns_of_the_guess",
    ),
    # a mutant of the chain core's C: killed only if the copy's extension is rebuilt from it
    (
        "kin-point-closure-sign",
        "tests/test_core_oracles.py::test_four_bar_residuals_are_its_hand_geometry",
    ),
]


@pytest.mark.parametrize(("mutant_id", "test"), SMOKE, ids=[m for m, _ in SMOKE])
@pytest.mark.slow
def test_chosen_mutants_are_killed(mutant_id: str, test: str) -> None:
    mutant = next(m for m in LIST.mutants if m.id == mutant_id)
    if ("linuxcnc" in test or MUTATE.builds_extension(mutant.file)) and shutil.which("gcc") is None:
        pytest.skip("the C mutant needs gcc to compile its harness or the compiled core")
    status, _, detail = MUTATE.run_tests([test], mutant, timeout=300.0)
    assert status == "failed", f"{mutant_id} against {test}: {status} {detail}"
    assert test.split("::")[1] in detail
