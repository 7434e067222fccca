"""The package's layout: imports run one way, the generic engine knows no mechanism,
round one's module paths still import.

Every ``import`` statement of every module is read from its source (module
level, inside functions and under ``TYPE_CHECKING`` alike), so a late or
type-only import cannot hide a dependency that runs the wrong way.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "pm_pin"

#: Layer of each part of the package: a module may import only from lower layers
#: or from its own subpackage. Peers on one layer (chain and orientation_workspace, psus and drive)
#: may not import each other.
LAYERS = {
    "": 0,  # the package itself: __version__ and lazy names (it imports only _compat)
    "__version__": 0,
    "_io": 0,
    "_progress": 0,
    "_compat": 0,
    "errors": 0,
    "palette": 0,
    "rotations": 0,
    "validate": 1,
    "trajectory": 2,
    "core": 2,
    "chain": 3,
    "orientation_workspace": 3,  # the orientation searches over any evaluator
    "psus": 4,
    "drive": 4,
    "machine": 5,
    "planning": 6,
    "calibration": 6,
    "export": 7,
    "study": 8,
    "reproduce": 9,
    "cli": 10,
    "__main__": 11,
}


def _part(module: str) -> str:
    """``pm_pin.chain.model`` -> ``chain``; ``pm_pin.cli`` -> ``cli``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _imports() -> dict[str, set[str]]:
    """Module name -> the pm_pin modules it imports (any statement, any place)."""
    out: dict[str, set[str]] = {}
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC.parent).with_suffix("")
        name = ".".join(rel.parts).removesuffix(".__init__")
        tree = ast.parse(path.read_text(encoding="utf-8"))
        found: set[str] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                found |= {a.name for a in node.names if a.name.startswith("pm_pin")}
            elif isinstance(node, ast.ImportFrom) and node.module:
                if node.level:
                    raise AssertionError(f"{name}: relative import of {node.module}")
                if node.module == "pm_pin":
                    found |= {f"pm_pin.{a.name}" for a in node.names}
                elif node.module.startswith("pm_pin."):
                    found.add(node.module)
        out[name] = found
    return out


IMPORTS = _imports()


def test_every_part_has_a_layer() -> None:
    parts = {_part(m) for m in IMPORTS} - {""}
    assert parts <= set(LAYERS), f"modules with no layer: {sorted(parts - set(LAYERS))}"


@pytest.mark.parametrize("module", sorted(m for m in IMPORTS if m != "pm_pin"))
def test_imports_run_one_way(module: str) -> None:
    mine = _part(module)
    for dep in IMPORTS[module]:
        theirs = _part(dep)
        if theirs == mine:
            continue
        assert LAYERS[theirs] < LAYERS[mine], (
            f"{module} imports {dep}: layer {theirs!r} ({LAYERS[theirs]}) is not below "
            f"{mine!r} ({LAYERS[mine]})"
        )


def test_no_import_cycle_inside_a_subpackage() -> None:
    graph = {m: {d for d in deps if d in IMPORTS and d != m} for m, deps in IMPORTS.items()}
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for d in graph[m]:
            if d == "pm_pin" or (d.startswith(m + ".") and m.count(".") == 1):
                continue  # a package importing its own modules in __init__
            if state.get(d) == 1:
                raise AssertionError("import cycle: " + " -> ".join([*path, m, d]))
            if d not in state:
                visit(d, [*path, m])
        state[m] = 2

    for m in graph:
        if m not in state and m != "pm_pin":
            visit(m, [])


def _mech_uses(module: str, except_property: bool = False) -> list[str]:
    """``"line: .attr"`` of every ``.mech`` attribute and every attribute of a ``mech``
    name in ``module``'s source (``except_property``: not inside a property named
    ``mech``, the one accessor a design study keeps)."""
    path = SRC.parent.joinpath(*module.split(".")).with_suffix(".py")
    if not path.exists():
        path = path.with_suffix("") / "__init__.py"
    tree = ast.parse(path.read_text(encoding="utf-8"))
    kept = {
        id(n)
        for f in ast.walk(tree)
        if except_property and isinstance(f, ast.FunctionDef) and f.name == "mech"
        and any(isinstance(d, ast.Name) and d.id == "property" for d in f.decorator_list)
        for n in ast.walk(f)
    }  # fmt: skip
    return [
        f"{node.lineno}: .{node.attr}"
        for node in ast.walk(tree)
        if id(node) not in kept
        and isinstance(node, ast.Attribute)
        and (node.attr == "mech" or (isinstance(node.value, ast.Name) and node.value.id == "mech"))
    ]


#: The parts above ``chain`` that reach the paper's closed form only through an engine
#: (:mod:`pm_pin.machine.engines`: ``as_engine``, ``PaperEngine``), and the modules there
#: exempt: ``machine.engines`` *is* the paper's implementation of the protocol (the slice
#: maps of ``machine.workspace`` classify the paper's poses through
#: ``PaperEngine.classify_orientations``, the orientation searches through
#: ``PaperEngine.orientation_evaluator``).
THROUGH_THE_ENGINE = ("planning", "machine", "drive")
ENGINE_EXEMPT = {"pm_pin.machine.engines"}
#: Single modules of other parts that take the paper's mechanism the same way.
ALSO_THROUGH_THE_ENGINE = {"pm_pin.export.gcode"}


def test_planning_machine_and_drive_reach_the_paper_only_through_its_engine() -> None:
    """planning/*, machine/* (but engines.py) and drive/* import nothing
    of ``pm_pin.psus``, not even for type hints (issue 24: "no module above chain calls the
    paper's classes except through the protocol"). Their entry points still take the
    paper's ``Mechanism`` and wrap it (``as_engine``).

    Above ``chain``, these still use the paper's classes by design:

    - the paper's own exports: ``export/linuxcnc.py`` (its C kinematics module and HAL
      files from ``MechanismParams``), ``export/mjcf.py`` and ``export/mujoco_engine.py``
      (its MJCF), ``export/linuxcnc_driver.py`` (drives that configuration; it imports
      nothing of pm_pin itself);
    - ``calibration/*``: fits ``MechanismParams`` to measurements;
    - ``study/*``: design studies vary ``MechanismParams`` and build each candidate, then
      evaluate it through its engine (the next test);
    - ``reproduce.py``: the paper's figures and tables from its mechanism;
    - ``cli/*``: builds the paper's ``Mechanism`` from the flags and hands it over.
    """
    checked = [
        m
        for m in IMPORTS
        if (_part(m) in THROUGH_THE_ENGINE or m in ALSO_THROUGH_THE_ENGINE)
        and m not in ENGINE_EXEMPT
        and m != "pm_pin"
    ]
    assert len(checked) > 20, checked  # the three parts were found
    bad = {m: sorted(d for d in IMPORTS[m] if _part(d) == "psus") for m in checked}
    bad = {m: d for m, d in bad.items() if d}
    assert not bad, f"import pm_pin.psus (reach it through machine.engines.as_engine): {bad}"
    # nor call the Mechanism they were handed, or the one an engine holds (eng.mech)
    calls = {m: hits for m in checked if (hits := _mech_uses(m))}
    assert not calls, f"the paper's Mechanism used directly (go through its engine): {calls}"


def test_a_design_study_builds_the_paper_and_evaluates_it_through_its_engine() -> None:
    """study/* varies the paper's parameters, so it imports the parameter record
    (``psus.params``), the class it builds a candidate with (``psus.mechanism``) and the
    paper's limit settings and cause codes as data (``psus.workspace``), and nothing else
    of ``pm_pin.psus``; it evaluates a candidate only through its engine (the
    orientation searches on ``PaperEngine.orientation_evaluator``, sizing on the
    engine): no ``.mech`` attribute and no call on a ``mech`` name, but in the one
    accessor kept for metrics written against round two (``EvalContext.mech``, a
    property)."""
    allowed = {"pm_pin.psus.params", "pm_pin.psus.mechanism", "pm_pin.psus.workspace"}
    study = [m for m in IMPORTS if _part(m) == "study"]
    assert len(study) >= 8, study
    bad = {m: sorted(d for d in IMPORTS[m] if _part(d) == "psus" and d not in allowed)
           for m in study}  # fmt: skip
    assert not {m: d for m, d in bad.items() if d}, bad
    for m in study:
        hits = _mech_uses(m, except_property=True)
        assert not hits, f"{m}: the paper's Mechanism used directly at lines {hits}"


@pytest.mark.integration
def test_the_chain_engine_loads_nothing_of_the_mechanism() -> None:
    code = (
        "import sys, pm_pin.chain, pm_pin.chain.mobility, pm_pin.chain.dynamics\n"
        "print(sorted(m for m in sys.modules if m.startswith('pm_pin')))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    loaded = eval(out)  # a printed list of module names
    assert loaded, "nothing was imported"
    # core: the compiled kinematics the chain's FK and IK run on (below chain, generic)
    allowed = ("", "chain", "core", "errors", "rotations", "validate", "_io", "_compat")
    assert all(_part(m) in allowed for m in loaded), loaded


@pytest.mark.parametrize(
    ("old", "name"),
    [
        ("pm_pin.mobility", "verify"),
        ("pm_pin.workspace", "workspace_summary"),
        ("pm_pin.sizing", "size_drive"),
        ("pm_pin.trajectory", "paper_motion"),
        ("pm_pin.drive", "Drive"),
        ("pm_pin.model", "ClosedChainModel"),
        ("pm_pin.dynamics", "RailFriction"),
        ("pm_pin.description", "urdf_string"),
        ("pm_pin.linuxcnc", "write_linuxcnc_config"),
        ("pm_pin.mjcf", "write_mjcf"),
    ],
)
@pytest.mark.integration
def test_round_one_paths_still_import(old: str, name: str) -> None:
    code = f"from {old} import {name}; print({name}.__module__)"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.strip()
    assert out.startswith("pm_pin."), out


def test_documented_top_level_names() -> None:
    import pm_pin

    mech = pm_pin.Mechanism()
    assert mech.ik(pm_pin.rotation_xyz(0.0, 0.0, 0.0)).shape == (3,)
    for name in pm_pin.__all__:
        assert getattr(pm_pin, name) is not None
