"""The paper's robot experiment: a model of handwritten digits reaches and pushes, one run.

It trains the model of ``cvae-dmp demo`` (the built-in digits 1, 2, 3 and 7, model seed 0)
unless ``--model`` is given, and runs ``cvae-dmp robot --method handwriting
handwriting-auto`` on reach and push, ours and panda-gym's, on the same held-out seeds. It
writes ``<out>/handwriting.json`` (per env the ``cvae-dmp robot`` JSON of both methods),
``<out>/handwriting.md`` (the table of docs/robot.md) and the executed paths of each env in
``--figures``.

    python scripts/handwriting_robot.py --episodes 200 100
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from cvae_dmp._files import write_atomically
from cvae_dmp.model import CVAEDMP
from cvae_dmp.robot.runner import HANDWRITING_METHODS, handwriting_model, run_methods

ENVS = ("reach", "push", "panda-reach", "panda-push")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--episodes",
        type=int,
        nargs=2,
        default=(200, 100),
        metavar=("OURS", "PANDA"),
        help="held-out seeds per env, from --seed (ours, panda-gym)",
    )
    parser.add_argument("--seed", type=int, default=0, help="the first evaluated seed")
    parser.add_argument("--model", help="a handwriting model (default: trained here)")
    parser.add_argument("--workers", type=int, help="worker processes (default: the cores)")
    parser.add_argument("--out", default="results/robot")
    parser.add_argument("--figures", default="docs/figures/robot/handwriting")
    args = parser.parse_args()
    begin = time.perf_counter()
    model = CVAEDMP.load(args.model) if args.model else handwriting_model(progress=True)
    train_s = time.perf_counter() - begin
    results = {}
    for env in ENVS:
        episodes = args.episodes[env.startswith("panda")]
        results[env] = run_methods(
            env,
            list(HANDWRITING_METHODS),
            episodes,
            args.seed,
            model,
            Path(args.figures) / env,
            progress=True,
            workers=args.workers,
        )
        print(env, {m: round(r["success_rate"], 3) for m, r in results[env].items()})
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    text = json.dumps({"train_s": train_s, "envs": results}, indent=2) + "\n"
    write_atomically(out / "handwriting.json", lambda stream: stream.write(text.encode()))
    table = _table(results, args)
    write_atomically(out / "handwriting.md", lambda stream: stream.write(table.encode()))
    print(table)


def _table(results: dict, args: argparse.Namespace) -> str:
    """The markdown table of the results: success, steps, the digits chosen, planning time."""
    lines = [
        f"Success rate (mean steps) from seed {args.seed} on ({args.episodes[0]} seeds ours, "
        f"{args.episodes[1]} panda-gym), a model of handwritten digits and no robot "
        "demonstration. Made by `python scripts/handwriting_robot.py`.",
        "",
        "| env | the paper's digit | its success | the digit chosen per scene: success "
        "| digits chosen (episodes) | planning ms / episode: the paper's, chosen |",
        "|---|---|---|---|---|---|",
    ]
    for env, methods in results.items():
        paper, chosen = methods["handwriting"], methods["handwriting-auto"]
        (digit,) = paper["handwriting_tasks"]
        counts = ", ".join(f"{d}: {n}" for d, n in chosen["handwriting_tasks"].items())
        lines.append(
            f"| {env} | {digit} | {100 * paper['success_rate']:.1f}% ({paper['mean_steps']:.1f}) "
            f"| {100 * chosen['success_rate']:.1f}% ({chosen['mean_steps']:.1f}) | {counts} "
            f"| {paper['plan_ms']:.0f}, {chosen['plan_ms']:.0f} |"
        )
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
