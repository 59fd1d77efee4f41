"""The evaluation protocol of the paper (end, via-point and shape errors), its baselines
and figures."""

from cvae_dmp.evaluation.baselines import BASELINES, Baseline, make_baselines
from cvae_dmp.evaluation.protocol import (
    METRICS,
    ProtocolCase,
    evaluate,
    evaluate_baseline,
    markdown,
    protocol_cases,
    protocol_via_points,
    spread_ratio,
    task_anchor,
    task_names,
    write_report,
)

__all__ = [
    "BASELINES",
    "METRICS",
    "Baseline",
    "ProtocolCase",
    "evaluate",
    "evaluate_baseline",
    "make_baselines",
    "markdown",
    "protocol_cases",
    "protocol_via_points",
    "spread_ratio",
    "task_anchor",
    "task_names",
    "write_report",
]
