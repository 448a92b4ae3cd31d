"""Copy a sweep folder without its step records, and with each distinct resolved problem file
once: what ``pyoppt plot`` draws from and ``tools/restore_sweep.py`` resumes from.

    python tools/archive_sweep.py runs/wall_behaviour studies/wall_behaviour/data/sweep
    pyoppt plot studies/wall_behaviour/data/sweep

The archive (``docs/sweeps.md``, "Archiving a sweep")::

    ARCHIVE/
      sweep.json              the sweep's, each combination's "problem" naming its file below
      results.csv
      problems/<hash>.toml    each distinct resolved problem file once; <hash> is the first 12
                              hex digits of the SHA-256 of its text
      runs/[<part>/]<id>/     status.json, episodes.jsonl, summary.json, versions.json, as the
                              sweep wrote them; steps.jsonl only for the episodes --steps names

``--steps key_cells/0024:2`` (repeatable) keeps the step records of episode 2 of that
combination (about a megabyte for a MOVO episode with saved particles), so that a playback
figure redraws from the archive: ``pyoppt playback ARCHIVE/runs/key_cells/0024 --episode 2``.

No archived file names the machine it was made on: every ``ROOT/`` in the text of a copied
file is cut, for ROOT the folder the sweep was started in (sweep.json's ``started_in``, which
the archive leaves out), the current folder and each ``--root``, so the paths a sweep keeps are
relative to the checkout it ran in, as sweep.json's own are.

The source may be an archive itself, of this layout or the earlier one (a ``problem.toml`` in
every combination's folder): archiving it again gives this layout, and archiving an archive of
this layout gives the same files.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

#: The files of a combination's folder an archive keeps (its problem file goes to problems/).
KEEP = ("status.json", "episodes.jsonl", "summary.json", "versions.json")
#: The folder of an archive that holds its distinct problem files.
PROBLEMS = "problems"


def portable(text: str, roots: list[str]) -> str:
    """``text`` with every ``ROOT/`` of ``roots`` cut (the longest first)."""
    for root in sorted(
        {r.rstrip("/") for r in roots if r and r.rstrip("/")}, key=len, reverse=True
    ):
        text = text.replace(root + "/", "")
    return text


def _read(path: Path) -> str:
    return path.read_bytes().decode("utf-8")  # as written: line ends too (results.csv's \r\n)


def _write(path: Path, text: str) -> None:
    path.write_bytes(text.encode("utf-8"))


def problem_text(src: Path, combo: dict) -> str | None:
    """The resolved problem file of one combination of sweep (or archive) ``src``: the file its
    sweep.json entry names, else ``problem.toml`` in its folder; None when there is none."""
    for rel in (combo.get("problem"), f"{combo['folder']}/problem.toml"):
        if isinstance(rel, str) and (src / rel).is_file():
            return _read(src / rel)
    return None


def _kept_steps(folder: Path, episodes: set[int]) -> str:
    # read_jsonl skips a last line cut short by a kill; whole lines are copied as written
    lines = _read(folder / "steps.jsonl").splitlines(keepends=True)
    kept = [
        line
        for line in lines
        if line.endswith("\n") and json.loads(line).get("episode") in episodes
    ]
    found = {json.loads(line)["episode"] for line in kept}
    if found != episodes:
        raise SystemExit(
            f"{folder / 'steps.jsonl'}: no step records of episode(s) "
            f"{', '.join(map(str, sorted(episodes - found)))}"
        )
    return "".join(kept)


def archive(
    src: Path,
    dst: Path,
    steps: dict[str, set[int]] | None = None,
    roots: list[str] | tuple[str, ...] = (),
) -> tuple[int, int]:
    """Archive sweep ``src`` into the new folder ``dst``; returns (combinations with a
    problem file, distinct problem files). ``steps`` maps a combination's folder under
    ``runs/`` (``key_cells/0024``) to the episodes whose step records are kept too; ``roots``
    are cut from paths besides the sweep's own folder and the current one."""
    steps = steps or {}
    if not (src / "sweep.json").is_file():
        raise SystemExit(f"{src}: not a sweep folder (no sweep.json)")
    for combo in steps:
        if not (src / "runs" / combo / "steps.jsonl").is_file():
            raise SystemExit(f"{src / 'runs' / combo}: no steps.jsonl to keep")
    if dst.exists() and (not dst.is_dir() or any(dst.iterdir())):
        raise SystemExit(f"{dst}: archive into a new or empty folder")
    about = json.loads((src / "sweep.json").read_text(encoding="utf-8"))
    cut = [about.get("started_in") or "", str(Path.cwd().resolve()), *roots]
    about.pop("started_in", None)
    dst.mkdir(parents=True, exist_ok=True)
    if (src / "results.csv").is_file():
        _write(dst / "results.csv", portable(_read(src / "results.csv"), cut))
    distinct: set[str] = set()
    with_problem = 0
    for combo in about["combinations"]:
        text = problem_text(src, combo)
        if text is None:
            combo["problem"] = None
        else:
            text = portable(text, cut)
            rel = f"{PROBLEMS}/{hashlib.sha256(text.encode('utf-8')).hexdigest()[:12]}.toml"
            if rel not in distinct:
                (dst / PROBLEMS).mkdir(exist_ok=True)
                _write(dst / rel, text)
                distinct.add(rel)
            combo["problem"] = rel
            with_problem += 1
        folder, out = src / combo["folder"], dst / combo["folder"]
        for name in KEEP:
            if (folder / name).is_file():
                out.mkdir(parents=True, exist_ok=True)
                _write(out / name, portable(_read(folder / name), cut))
        keep = steps.get(Path(combo["folder"]).relative_to("runs").as_posix())
        if keep:
            out.mkdir(parents=True, exist_ok=True)
            _write(out / "steps.jsonl", portable(_kept_steps(folder, keep), cut))
    about = json.loads(portable(json.dumps(about), cut))
    (dst / "sweep.json").write_text(json.dumps(about, indent=2) + "\n", encoding="utf-8")
    return with_problem, len(distinct)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("src", type=Path, help="the sweep folder (or an archive)")
    ap.add_argument("dst", type=Path, help="where the archive goes (a new or empty folder)")
    ap.add_argument(
        "--steps",
        action="append",
        default=[],
        metavar="COMBINATION:EPISODE",
        help="also keep one episode's step records, e.g. key_cells/0024:2",
    )
    ap.add_argument(
        "--root",
        action="append",
        default=[],
        metavar="FOLDER",
        help="also cut FOLDER/ from the paths the records hold (repeatable)",
    )
    args = ap.parse_args()
    steps: dict[str, set[int]] = {}
    for spec in args.steps:
        combo, sep, episode = spec.rpartition(":")
        if not sep or not episode.isdigit():
            ap.error(f"--steps {spec}: expected COMBINATION:EPISODE, e.g. key_cells/0024:2")
        steps.setdefault(combo.strip("/"), set()).add(int(episode))
    if args.src.resolve() == args.dst.resolve():
        ap.error("archive into another folder than the sweep")
    n, distinct = archive(args.src, args.dst, steps, args.root)
    print(f"{n} combinations, {distinct} distinct problem files, archived in {args.dst}")


if __name__ == "__main__":
    main()
