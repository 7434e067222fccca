"""Small study specs shared by the study tests (cheap workspace settings: ~0.1 s a design)."""

from __future__ import annotations

import copy
from collections.abc import Iterator
from typing import Any

#: Workspace settings that make one evaluation ~0.1 s (a coarse map and loose bisections).
FAST_WORKSPACE = {
    "resolution_deg": 6.0,
    "ray_step_deg": 1.0,
    "ray_tol_deg": 0.01,
    "azimuth_tol_deg": 0.05,
}

_SMALL: dict[str, Any] = {
    "study": {"name": "small", "metrics": ["torsion_range_deg", "tilt_cone_cause", "peak_force_N"]},
    "variables": [
        {"field": "d_angles", "name": "rail_twist", "mode": "offset", "range_deg": [-8.4, 8.4]},
        # down to -40 %: the shortest rods cannot reach their rails (does_not_assemble)
        {"field": "L", "range_percent": [-40.0, 20.0]},
        {"field": "motor", "choices": ["nema17-17hs19-2004s1", "nema23-23cs22c-400z"]},
    ],
    "task": {"trajectories": ["paper-x", "paper-xyz"], "samples": 41, "workspace": FAST_WORKSPACE},
    "objectives": [{"metric": "tilt_cone_deg"}, {"metric": "gci"}],
    "constraints": [{"metric": "sizing_passed", "equals": True}],
    "sampler": {"kind": "sobol", "candidates": 49, "seed": 3},
}


def small_spec(**sections: Any) -> dict[str, Any]:
    """The small study (50 candidates with the base), with whole sections replaced."""
    out = copy.deepcopy(_SMALL)
    out.update(copy.deepcopy(sections))
    return out


def local_dask_client(n_workers: int = 2) -> Iterator[Any]:
    """A Dask client of a local cluster of ``n_workers`` single-threaded worker processes
    (each under its nanny), closed (cluster too) when the generator resumes: the body of
    the Dask tests' fixtures."""
    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(
        n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=":0"
    )
    client = Client(cluster)
    yield client
    client.close()
    cluster.close()
