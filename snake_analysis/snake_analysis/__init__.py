"""Offline analysis of trial bags: the paper's metrics, statistics and figures."""

from __future__ import annotations

import importlib
from typing import Any

# Resolved on first use (PEP 562): `snake --help` imports snake_analysis.commands, which must not pull
# in matplotlib, scipy and statsmodels just to describe its options.
_EXPORTS = {
    "GroupSummary": "snake_analysis.report",
    "Report": "snake_analysis.report",
    "ReportError": "snake_analysis.report",
    "analyze_folder": "snake_analysis.report",
    "TrialAnalysis": "snake_analysis.trial",
    "TrialError": "snake_analysis.trial",
    "TrialMetrics": "snake_analysis.trial",
    "analyze_trial": "snake_analysis.trial",
    "load_trial": "snake_analysis.trial",
}

__all__ = [
    "GroupSummary",
    "Report",
    "ReportError",
    "TrialAnalysis",
    "TrialError",
    "TrialMetrics",
    "analyze_folder",
    "analyze_trial",
    "load_trial",
]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'snake_analysis' has no attribute {name!r}")
