"""Fuzz the problem-file reader: mutate the shipped problems and sort what `pyoppt check` does.

    python tools/fuzz_problems.py --cases 500 --seed 1 [--timeout 20] [--keep DIR]

Each case takes one of ``problems/*.toml``, resolves its ``extends`` to an absolute path (so
the copy reads its base), applies one to three random mutations (:func:`mutate`: a value
replaced by a hostile one, a key misspelt, a line dropped or doubled, a table header bent,
bytes inserted) and runs ``pyoppt check`` on it in a subprocess with a time limit. The outcome
is one of: exit 0 (accepted), exit 2 with a clean message, a traceback, another exit status, or
a hang. The table it prints is the one in ``docs/reliability.md``; ``--keep`` keeps the files
of every case that was neither accepted nor cleanly refused, to replay them.
"""

from __future__ import annotations

import argparse
import random
import re
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Values a user, a script or an attacker might put where a value goes.
HOSTILE = [
    '""',
    '"x"',
    "0",
    "-1",
    "1e308",
    "-1e308",
    "inf",
    "-inf",
    "nan",
    "true",
    "false",
    "[]",
    "{}",
    "[1, 2]",
    '["a"]',
    "{ a = 1 }",
    "1979-05-27",
    "07:32:00",
    '"\\u0000"',
    '"../../etc/passwd"',
    '"/dev/zero"',
    '"this:x.urdf"',
    '"os:system"',
    "9" * 40,
    "[" * 40 + "]" * 40,
    '"' + "x" * 10_000 + '"',
    "0.0",
    "1.5",
    "-0.0",
]
_VALUE = re.compile(r"^(\s*[A-Za-z0-9_.\"'-]+\s*=\s*)(.+?)(\s*(#.*)?)$")
_KEY = re.compile(r"^(\s*)([A-Za-z_][A-Za-z0-9_]*)(\s*=)")
_HEADER = re.compile(r"^(\s*\[+)([^\]]+)(\]+)")


def mutate(text: str, rand: random.Random) -> str:
    """One random mutation of a TOML text."""
    lines = text.splitlines()
    if not lines:
        return text + "\n"
    i = rand.randrange(len(lines))
    line = lines[i]
    kind = rand.randrange(7)
    if kind == 0 and (m := _VALUE.match(line)):  # a hostile value
        lines[i] = m.group(1) + rand.choice(HOSTILE) + m.group(3)
    elif kind == 1 and (m := _KEY.match(line)):  # a misspelt key
        key = m.group(2)
        j = rand.randrange(len(key))
        key = key[:j] + rand.choice("abcdefghijklmnopqrstuvwxyz_") + key[j + 1 :]
        lines[i] = m.group(1) + key + line[m.end(2) :]
    elif kind == 2:  # a line dropped
        del lines[i]
    elif kind == 3:  # a line doubled
        lines.insert(i, line)
    elif kind == 4 and (m := _HEADER.match(line)):  # a table header bent
        name = rand.choice(
            [
                m.group(2) + ".x",
                m.group(2).split(".")[0],
                "planning.solver",
                "changes",
                "world.bodies.robot.options",
                m.group(2) * 2,
            ]
        )
        lines[i] = m.group(1) + name + m.group(3)
    elif kind == 5:  # bytes inserted
        junk = rand.choice(["\0", "\ufeff", "=", "[", '"', "\\", "#", "\t", " = ="])
        j = rand.randrange(len(line) + 1)
        lines[i] = line[:j] + junk + line[j:]
    else:  # a key set again elsewhere, with a hostile value
        lines.append(f"{rand.choice(['x', 'steps', 'seed', 'name'])} = {rand.choice(HOSTILE)}")
    return "\n".join(lines) + "\n"


def case_text(source: Path, rand: random.Random) -> str:
    text = source.read_text(encoding="utf-8")
    # the copy lives elsewhere: its base is the shipped file's
    text = re.sub(
        r'^extends\s*=\s*"([^"]+)"',
        lambda m: f'extends = "{(source.parent / m.group(1)).as_posix()}"',
        text,
        flags=re.M,
    )
    for _ in range(rand.randint(1, 3)):
        text = mutate(text, rand)
    return text


def outcome(path: Path, timeout: float) -> str:
    try:
        r = subprocess.run(
            [sys.executable, "-m", "pyoppt.cli", "check", str(path)],
            capture_output=True,
            text=True,
            timeout=timeout,
            cwd=ROOT,
        )
    except subprocess.TimeoutExpired:
        return "hang"
    if "Traceback (most recent call last)" in r.stderr + r.stdout:
        return "traceback"
    if r.returncode == 0:
        return "accepted (exit 0)"
    if r.returncode == 2:
        return "exit 2 with a clean message"
    return f"exit {r.returncode}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=20.0, help="seconds per case")
    ap.add_argument("--keep", type=Path, help="keep the files of unclean cases here")
    args = ap.parse_args()
    sources = sorted((ROOT / "problems").glob("*.toml"))
    rand = random.Random(args.seed)
    counts: Counter[str] = Counter()
    with tempfile.TemporaryDirectory() as tmp:
        for n in range(args.cases):
            source = rand.choice(sources)
            path = Path(tmp) / f"case{n:04d}_{source.name}"
            path.write_text(case_text(source, rand), encoding="utf-8", errors="surrogatepass")
            result = outcome(path, args.timeout)
            counts[result] += 1
            if args.keep and result not in ("accepted (exit 0)", "exit 2 with a clean message"):
                args.keep.mkdir(parents=True, exist_ok=True)
                (args.keep / path.name).write_bytes(path.read_bytes())
            if (n + 1) % 50 == 0:
                print(f"{n + 1} cases: {dict(counts)}", file=sys.stderr, flush=True)
    print(f"{args.cases} mutated problem files (seed {args.seed}), `pyoppt check` on each:")
    print("| outcome | count |\n|---|---|")
    for name in ("exit 2 with a clean message", "accepted (exit 0)", "traceback", "hang"):
        print(f"| {name} | {counts.pop(name, 0)} |")
    for name, count in sorted(counts.items()):
        print(f"| {name} | {count} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
