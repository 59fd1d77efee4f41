"""The evaluation protocol and its report files."""

from __future__ import annotations

import json

import numpy as np
from cvae_dmp import CVAEDMP, Dataset
from cvae_dmp.evaluation import METRICS, evaluate, write_report
from cvae_dmp.model import ModelConfig


def test_evaluate_trains_and_reports(tmp_path) -> None:
    data = Dataset.builtin(digits=("1", "7"), n_per_task=6)
    model = CVAEDMP(ModelConfig(epochs=15, augment_per_demo=8, finetune_steps=40))
    report = evaluate(model, data, n_goals=4)
    assert set(report) == {"train", "1", "7"}
    assert report["train"]["train_s"] > 0
    for task in ("1", "7"):
        row = report[task]
        assert set(row) == {*METRICS, "unconverged"}
        assert all(np.isfinite(v) for v in row.values())
        assert row["end_error"] < 1e-9
        assert row["via_error"] < 0.2
        for name in ("via_error", "shape_error"):
            ordered = [row[f"{name}_median"], row[f"{name}_p95"], row[f"{name}_max"]]
            assert np.all(np.diff(ordered) >= -1e-12) and row[name] <= ordered[-1] + 1e-12
        assert isinstance(row["via_missed"], int) and 0 <= row["via_missed"] <= 4
        assert isinstance(row["unconverged"], int) and 0 <= row["unconverged"] <= 4
    again = evaluate(model, ["7"], n_goals=4)
    assert set(again) == {"7"} and np.isnan(again["7"]["spread_ratio"])
    json_path, md_path = write_report(report, tmp_path / "table")
    assert json.loads(json_path.read_text()) == report
    text = md_path.read_text()
    assert "| 7 |" in text and "Training:" in text and "not converged" in text
