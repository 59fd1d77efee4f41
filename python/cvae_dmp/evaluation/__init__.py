"""The evaluation protocol of the paper (end, via-point and shape errors)."""

from cvae_dmp.evaluation.protocol import METRICS, evaluate, spread_ratio, write_report

__all__ = ["METRICS", "evaluate", "spread_ratio", "write_report"]
