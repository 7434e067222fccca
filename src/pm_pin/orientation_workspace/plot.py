"""Plots of the workspace: polar tilt map coloured by cause, torsion range per azimuth."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from pm_pin._io import write_png
from pm_pin.orientation_workspace.maps import MapDigest, WorkspaceMap, _reasons
from pm_pin.orientation_workspace.protocol import BOX_EDGE, reason_of_label
from pm_pin.orientation_workspace.summary import WorkspaceSummary

if TYPE_CHECKING:  # pragma: no cover
    import os


FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int8]


def _grid_tilt_boundary(wm: MapDigest) -> tuple[FloatArray, IntArray]:
    """Per azimuth, the last reachable grid tilt from tilt 0 at zero torsion, and the cause."""
    bad = wm.reason0 != 0
    first = np.where(bad.any(axis=1), np.argmax(bad, axis=1), wm.tilt.size)
    lim = np.where(first > 0, wm.tilt[np.maximum(first - 1, 0)], 0.0)
    cause = np.where(
        first < wm.tilt.size,
        wm.reason0[np.arange(wm.azimuth.size), np.minimum(first, wm.tilt.size - 1)],
        0,
    ).astype(np.int8)
    return lim, cause


def plot_workspace(
    summary_or_map: WorkspaceSummary | WorkspaceMap | MapDigest, path: str | os.PathLike[str]
) -> None:
    """Write a PNG: polar tilt map at zero torsion coloured by cond(J), causes marked,
    and the torsion range against tilt.

    Args:
        summary_or_map: A :class:`WorkspaceSummary` (refined boundary and torsion
            limits drawn), or a bare :class:`WorkspaceMap` or
            :class:`~pm_pin.orientation_workspace.maps.MapDigest` (grid boundary only). A
            summary read back from JSON has lost its data: pass the object
            :func:`workspace_summary` returned.
        path: The PNG file, written atomically.

    Causes are named and coloured as the evaluator that made the map says (its
    ``reasons`` and ``cause_colors``; grey for a code without a colour).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    summary: WorkspaceSummary | None = None
    if isinstance(summary_or_map, WorkspaceMap):
        wm = summary_or_map.digest()
    elif isinstance(summary_or_map, MapDigest):
        wm = summary_or_map
    elif isinstance(summary_or_map, WorkspaceSummary) and hasattr(summary_or_map, "digest"):
        wm, summary = summary_or_map.digest, summary_or_map
    else:
        raise TypeError(
            "plot_workspace needs the WorkspaceSummary returned by workspace_summary, "
            "a WorkspaceMap or a MapDigest (a summary loaded from JSON has no map data)"
        )
    reasons = _reasons(wm.reasons)
    colors = wm.colors
    fig = Figure(figsize=(13.0, 6.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 2, 1, projection="polar")
    tilt_deg = np.degrees(wm.tilt)
    az = wm.azimuth
    az_edges = np.append(az, az[0] + 2.0 * math.pi) - 0.5 * (az[1] - az[0] if az.size > 1 else 0)
    t_edges = np.concatenate([[tilt_deg[0]], 0.5 * (tilt_deg[1:] + tilt_deg[:-1]), [tilt_deg[-1]]])
    kappa = np.ma.masked_invalid(wm.kappa0.astype(float))
    finite = kappa.compressed()
    if finite.size:
        norm = LogNorm(vmin=max(1.0, float(finite.min())), vmax=max(float(finite.max()), 1.01))
        mesh = ax.pcolormesh(az_edges, t_edges, kappa.T, cmap="viridis", norm=norm, shading="flat")
        fig.colorbar(mesh, ax=ax, pad=0.1, label="condition number of J (log scale)")
    if summary is not None:
        b_az = summary.boundary_azimuth
        b_lim, b_reason = summary.boundary.limit, summary.boundary.reason
        title_t = f"tilt cone {summary['tilt_cone_deg']:.2f} deg ({summary['tilt_cone_cause']})"
    else:
        b_az = az
        b_lim, b_reason = _grid_tilt_boundary(wm)
        title_t = "tilt boundary (grid)"
    handles = []
    for code in np.unique(b_reason):
        sel = b_reason == code
        reason = reasons(int(code))
        color = colors.get(int(reason), "gray")
        label = BOX_EDGE if int(reason) == 0 else str(reason.label)  # type: ignore[attr-defined]
        ax.scatter(b_az[sel], np.degrees(b_lim[sel]), s=6, color=color, zorder=3)
        handles.append(Line2D([], [], marker="o", ls="", color=color, label=label))
    if summary is not None:
        circle = np.linspace(0.0, 2.0 * math.pi, 361)
        ax.plot(circle, np.full(circle.size, summary["tilt_cone_deg"]), "w--", lw=1.2)
        handles.append(Line2D([], [], ls="--", color="gray", label="tilt cone"))
    r_max = float(np.degrees(np.max(b_lim))) + 10.0 if np.size(b_lim) else float(tilt_deg[-1])
    ax.set_ylim(0.0, min(float(tilt_deg[-1]), r_max))
    ax.set_title(f"Tilt map at zero torsion [deg]\n{title_t}", fontsize=10)
    ax.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(-0.25, 1.12),
        fontsize=8,
        title="limiting cause",
        title_fontsize=8,
    )

    ax2 = fig.add_subplot(1, 2, 2)
    lo, hi = wm.torsion_lo, wm.torsion_hi
    with np.errstate(all="ignore"), _quiet_nan():
        lo_all, hi_all = np.nanmax(lo, axis=0), np.nanmin(hi, axis=0)
        lo_any, hi_any = np.nanmin(lo, axis=0), np.nanmax(hi, axis=0)
    dead = np.all(np.isnan(lo), axis=0)
    lo_all[dead | (np.any(np.isnan(lo), axis=0))] = np.nan
    hi_all[dead | (np.any(np.isnan(hi), axis=0))] = np.nan
    ax2.fill_between(
        tilt_deg,
        np.degrees(lo_any),
        np.degrees(hi_any),
        color="tab:blue",
        alpha=0.2,
        label="in some azimuth",
    )
    ax2.fill_between(
        tilt_deg,
        np.degrees(lo_all),
        np.degrees(hi_all),
        color="tab:blue",
        alpha=0.5,
        label="in every azimuth",
    )
    if summary is not None:
        (t_lo, t_hi) = summary["torsion_range_deg"]
        (c_lo, c_hi) = summary["torsion_limit_causes"]
        for val, cause in ((t_lo, c_lo), (t_hi, c_hi)):
            code = 0 if cause == BOX_EDGE else int(reason_of_label(reasons, cause))
            color = colors.get(code, "gray")
            ax2.plot([0.0], [val], "o", color=color, ms=7, zorder=4)
            ax2.annotate(
                f"{val:.2f} deg: {cause}",
                (0.0, val),
                xytext=(8, 0),
                textcoords="offset points",
                va="center",
                fontsize=8,
            )
        ax2.set_title(
            f"Torsion range (grid; refined at zero tilt: [{t_lo:.2f}, {t_hi:.2f}] deg)", fontsize=10
        )
    else:
        ax2.set_title("Torsion range (grid)", fontsize=10)
    ax2.set_xlabel("tilt [deg]")
    ax2.set_ylabel("torsion [deg]")
    ax2.set_xlim(float(tilt_deg[0]), float(tilt_deg[-1]))
    ax2.grid(True, alpha=0.3)
    ax2.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    write_png(fig, path, dpi=None)


class _quiet_nan:
    """Silence numpy's "All-NaN slice" RuntimeWarning inside a ``with`` block."""

    def __enter__(self) -> None:
        import warnings

        self._cm = warnings.catch_warnings()
        self._cm.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *exc: object) -> None:
        self._cm.__exit__(*exc)
