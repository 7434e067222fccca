"""The study's small rules, each at its boundary and against a hand calculation.

Objectives and constraints (signs, relative violations, NaN), the samplers
(seeds, the unit cube to the design ranges, grid levels, the base row), the
spec's checks and its hash, the variables' units, the task's defaults and
units, the results store's bookkeeping (duplicates, resume, atomic parts), the
run counts. Cheap: no design is evaluated unless said.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from study_helpers import small_spec

from pm_pin.study.objectives import Constraint, Objective
from pm_pin.study.sampler import SamplerSpec, sample, unit_to_values
from pm_pin.study.spec import InvalidStudySpec, StudySpec
from pm_pin.study.variables import Categorical, Continuous


# ---------------------------------------------------------------- objectives, constraints
def test_objective_signs() -> None:
    assert Objective("gci", "maximize").sign == 1.0
    assert Objective("peak_force_N", "minimize").sign == -1.0


def test_constraint_violations_are_relative_to_the_bound() -> None:
    assert Constraint("peak_force_N", max=10.0).violation(12.0) == pytest.approx(0.2)
    assert Constraint("peak_force_N", max=10.0).violation(10.0) == 0.0
    assert Constraint("gci", min=4.0).violation(3.0) == pytest.approx(0.25)
    assert Constraint("gci", min=4.0).violation(4.0) == 0.0
    assert Constraint("gci", min=4.0, max=5.0).violation(6.0) == pytest.approx(0.2)
    assert Constraint("sizing_passed", equals=True).violation(False) == 1.0
    # a metric that could not be computed is never feasible
    assert Constraint("gci", min=4.0).violation(math.nan) == math.inf
    assert Constraint("gci", max=4.0).violation(None) == math.inf


# ---------------------------------------------------------------- samplers
X = Continuous("L", None, "percent", "percent", -40.0, 20.0, None, "L")
MOTOR = Categorical("motor", ("nema17-17hs19-2004s1", "nema23-23cs22c-400z"), "motor")


def test_unit_cube_to_design_values() -> None:
    out = unit_to_values((X, MOTOR), np.array([0.25, 0.75]))
    assert out == {"L_percent": -40.0 + 0.25 * 60.0, "motor": "nema23-23cs22c-400z"}
    assert unit_to_values((X, MOTOR), np.array([0.0, 0.49]))["motor"] == "nema17-17hs19-2004s1"
    assert unit_to_values((X, MOTOR), np.array([1.0, 1.0]))["motor"] == "nema23-23cs22c-400z"


def test_a_one_level_grid_takes_the_middle() -> None:
    cands = sample(SamplerSpec("grid", levels=1, include_base=False), (X,), {"L_percent": 0.0})
    assert [c.values for c in cands] == [{"L_percent": -10.0}]
    assert not any(c.is_base for c in cands)  # no base row asked for, none marked


@pytest.mark.parametrize("kind", ["lhs", "sobol"])
def test_sequences_follow_their_seed(kind: str) -> None:
    def values(seed: int) -> list[float]:
        s = SamplerSpec(kind, candidates=8, seed=seed, include_base=False)
        return [c.values["L_percent"] for c in sample(s, (X,), {})]

    assert values(5) == values(5)
    assert values(5) != values(6) and values(0) != values(6)
    assert len(values(5)) == 8 and all(-40.0 <= v <= 20.0 for v in values(5))


def test_a_range_must_not_be_empty() -> None:
    variables = small_spec()["variables"]
    variables[1]["range_percent"] = [5.0, 5.0]
    with pytest.raises(InvalidStudySpec) as info:
        StudySpec.from_dict(small_spec(variables=variables))
    assert info.value.key == "variables[1].range_percent" and "below high 5" in info.value.reason


def test_optimiser_defaults() -> None:
    nsga = StudySpec.from_dict(small_spec(sampler={"kind": "nsga2", "trials": 10})).sampler
    assert (nsga.population, nsga.seed, nsga.include_base) == (20, 0, True)
    tpe = StudySpec.from_dict(small_spec(sampler={"kind": "tpe", "trials": 10})).sampler
    assert tpe.batch == 8
