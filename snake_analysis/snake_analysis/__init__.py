"""Offline analysis of trial bags: the paper's metrics, statistics and figures."""

from __future__ import annotations

from snake_analysis.report import GroupSummary, Report, ReportError, analyze_folder
from snake_analysis.trial import TrialAnalysis, TrialError, TrialMetrics, analyze_trial, load_trial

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
