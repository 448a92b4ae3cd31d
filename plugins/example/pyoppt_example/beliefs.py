"""Tiger's recorded beliefs against the Bayes posterior, from a run's ``steps.jsonl``.

    python -m pyoppt_example.beliefs RUN_FOLDER

For every episode that listened first, the belief its second step was planned from gives the
probability of the side heard; where the first two listens agreed, the third step's belief
gives it after two. Their means are set beside the exact posteriors (0.85 and 0.970 at the
shipped accuracy).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def bayes(listens: int, accuracy: float = 0.85) -> float:
    """P(the side heard) after ``listens`` agreeing listens from the uniform prior."""
    a, b = accuracy**listens, (1 - accuracy) ** listens
    return a / (a + b)


def heard_side_beliefs(steps: list[dict]) -> dict[int, list[float]]:
    """{1: [...], 2: [...]}: the belief in the side heard after one listen, and after two
    agreeing ones, one value per episode (the recorded ``belief_mean`` of tiger_side is
    P(right))."""
    by = {(s["run"], s["episode"], s["step"]): s for s in steps}
    out: dict[int, list[float]] = {1: [], 2: []}
    for (run, ep, t), s in by.items():
        if t not in (1, 2):
            continue
        first = [by.get((run, ep, k)) for k in range(t)]
        if any(f is None or f["action"] != "listen" for f in first):
            continue
        heard = {f["observation"][0] for f in first}
        if len(heard) != 1:
            continue
        p_right = s["belief_mean"][0]
        out[t].append(p_right if heard == {1} else 1.0 - p_right)
    return out


def report(run: Path, accuracy: float = 0.85) -> str:
    steps = [json.loads(line) for line in (run / "steps.jsonl").read_text().splitlines()]
    beliefs = heard_side_beliefs(steps)
    lines = ["| listens | episodes | mean belief in the side heard | Bayes |", "|---|---|---|---|"]
    for k, values in beliefs.items():
        mean = sum(values) / len(values) if values else float("nan")
        lines.append(f"| {k} | {len(values)} | {mean:.4f} | {bayes(k, accuracy):.4f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    print(report(Path(args[0])))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
