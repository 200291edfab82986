"""Offline analysis of trial bags: the paper's metrics, statistics and figures."""
