"""The workspace in a few numbers: :mod:`pm_pin.orientation_workspace.summary`, re-exported
(``workspace_summary(Mechanism(...))`` runs the paper's
:class:`~pm_pin.psus.workspace.LimitEvaluator`)."""

from pm_pin.orientation_workspace.summary import WorkspaceSummary, workspace_summary

__all__ = ["WorkspaceSummary", "workspace_summary"]
