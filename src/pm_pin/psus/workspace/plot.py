"""Plots of the workspace: :mod:`pm_pin.orientation_workspace.plot`, re-exported, and the
paper's colour per cause (:data:`~pm_pin.psus.workspace.limits.CAUSE_COLORS`)."""

from pm_pin.orientation_workspace.plot import plot_workspace
from pm_pin.psus.workspace.limits import CAUSE_COLORS

__all__ = ["CAUSE_COLORS", "plot_workspace"]
