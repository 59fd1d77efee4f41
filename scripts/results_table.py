"""Write the README's results table and the report tables of docs/results.md from results/.

The README table lies between the markers ``<!-- results-table:start -->`` and
``<!-- results-table:end -->``; its rows are the CVAE-DMP rows of ``results/<name>.json``
(the ``cvae-dmp evaluate --json`` layout) for each data set of :data:`DATASETS`. In
docs/results.md, ``results/<name>.md`` (every method; and ``scaling``) is copied between
``<!-- report:<name>:start -->`` and ``<!-- report:<name>:end -->``, and the tables of
the bench reports of :data:`BENCHES` likewise. So neither can drift from the reports.
``--check`` only compares and exits with status 1 where a file differs.

Usage: ``python scripts/results_table.py [--check]`` from the repository root.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
MARKER = "<!-- {}:start -->", "<!-- {}:end -->"

#: Report file stem and its label in the table, in table order.
DATASETS: tuple[tuple[str, str], ...] = (
    ("builtin", "built-in digits"),
    ("smnist", "MNIST strokes"),
    ("smnist_all", "MNIST strokes, 0-9"),
    ("author", "authors' one demo"),
)

#: Bench reports (``benches/results/<name>.md``, without their title) copied into
#: docs/results.md between ``<!-- bench:<name>:start -->`` and its end marker.
BENCHES: tuple[str, ...] = ("finetune_recovery", "spread_ratio")

#: Column header and metric key (with its format), in table order.
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("end error", "end_error", ".1e"),
    ("end error, tuned", "end_error_tuned", ".1e"),
    ("via error mean", "via_error", ".5f"),
    ("median", "via_error_median", ".5f"),
    ("p95", "via_error_p95", ".5f"),
    ("max", "via_error_max", ".5f"),
    ("missed", "via_missed", "d"),
    ("not converged", "unconverged", "d"),
    ("shape error mean", "shape_error", ".4f"),
    ("p95", "shape_error_p95", ".4f"),
    ("max", "shape_error_max", ".4f"),
    ("fine-tune s / traj", "finetune_s", ".3f"),
    ("spread ratio", "spread_ratio", ".2f"),
)


def table(results: Path) -> str:
    """The Markdown table and the training times of the reports in ``results``.

    Parameters
    ----------
    results : Path
        The folder of ``<name>.json`` reports.

    Returns
    -------
    str
        Lines ending in a newline.
    """
    lines = [
        "| data | task | " + " | ".join(c[0] for c in COLUMNS) + " |",
        "|---" * (len(COLUMNS) + 2) + "|",
    ]
    times = []
    for stem, label in DATASETS:
        report = json.loads((results / f"{stem}.json").read_text())
        for task, metrics in report["tasks"].items():
            cells = [format(metrics[key], spec) for _, key, spec in COLUMNS]
            lines.append(f"| {label} | {task} | " + " | ".join(cells) + " |")
        times.append(f"{label} {report['train_s']:.1f} s")
    lines += ["", "Training: " + ", ".join(times) + "."]
    return "\n".join(lines) + "\n"


def _replace(text: str, name: str, content: str) -> str:
    """``text`` with ``content`` between the start and end markers of ``name``."""
    start, end = (m.format(name) for m in MARKER)
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    return f"{head}{start}\n{content}{end}{tail}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare only; 1 if one differs")
    args = parser.parse_args(argv)
    results = ROOT / "results"
    readme, docs = ROOT / "README.md", ROOT / "docs" / "results.md"
    wanted = {readme: _replace(readme.read_text(), "results-table", table(results))}
    text = docs.read_text()
    for stem in (*(stem for stem, _ in DATASETS), "scaling"):
        text = _replace(text, f"report:{stem}", (results / f"{stem}.md").read_text())
    for stem in BENCHES:
        bench = (ROOT / "benches" / "results" / f"{stem}.md").read_text()
        text = _replace(text, f"bench:{stem}", bench.split("\n", 2)[2])
    wanted[docs] = text
    differ = [path for path, content in wanted.items() if path.read_text() != content]
    if args.check:
        for path in differ:
            print(f"{path.name}: its tables differ from results/", file=sys.stderr)
        return 1 if differ else 0
    for path in differ:
        path.write_text(wanted[path])
    return 0


if __name__ == "__main__":
    sys.exit(main())
