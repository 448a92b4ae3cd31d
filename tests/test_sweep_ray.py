"""The sweep's Ray backend: the same results as the local backend, resume, a dead Ray worker,
and the command line without Ray. One local Ray for the whole module."""

from __future__ import annotations

import csv
import json
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from sweep_helpers import busy_worker

from pyoppt.cli import main
from pyoppt.lab.sweep import SweepInterrupted, sweep

ROOT = Path(__file__).resolve().parents[1]
TAG = str(ROOT / "problems" / "tag.toml")
FAST = ["problem.runs=2", "problem.steps=8", "solver.options.episodes=150"]
GRID = ["solver.options.ucb_c=5,10"]
CPU_TIMES = {"planning_cpu_s", "episodes_per_cpu_s"}


def rows(path: Path) -> list[dict]:
    with open(path / "results.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k not in CPU_TIMES} for r in csv.DictReader(f)]


@pytest.fixture(scope="module")
def ray_local():
    """A local Ray with two CPUs; the sweeps find it initialised and use it as it is."""
    import ray

    ray.init(num_cpus=2, include_dashboard=False, logging_level=logging.ERROR, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_ray_gives_the_local_backends_results(tmp_path, ray_local):
    local = sweep(TAG, GRID, seeds=2, out=tmp_path / "local", workers=2, sets=FAST)
    on_ray = sweep(TAG, GRID, seeds=2, out=tmp_path / "ray", workers=2, sets=FAST, backend="ray")
    assert on_ray == local == {"total": 4, "done": 4, "failed": 0, "running": 0, "skipped": 0}
    table = rows(tmp_path / "ray")
    assert len(table) == 8 and table == rows(tmp_path / "local")
    assert ray_local.is_initialized()  # a Ray the caller started is left running


def test_a_resumed_ray_sweep_skips_finished_combinations(tmp_path, ray_local):
    out = tmp_path / "s"
    seen: list[dict] = []
    sweep(TAG, GRID, seeds=1, out=out, workers=2, sets=FAST, backend="ray")
    first = rows(out)
    kept = (out / "runs" / "0000" / "episodes.jsonl").stat().st_mtime_ns
    (out / "runs" / "0001" / "status.json").unlink()  # as if killed mid-run
    counts = sweep(
        TAG, GRID, seeds=1, out=out, workers=2, sets=FAST, backend="ray", on_progress=seen.append
    )
    assert counts == {"total": 2, "done": 2, "failed": 0, "running": 0, "skipped": 1}
    assert seen[0]["done"] == 1 and seen[1]["running"] == 1
    assert (out / "runs" / "0000" / "episodes.jsonl").stat().st_mtime_ns == kept
    assert rows(out) == first


def _kill_first_busy_worker(runs: Path, killed: list, stop: threading.Event) -> None:
    """Kill the process of the first combination a few steps into its run."""
    deadline = time.monotonic() + 120
    while not stop.is_set() and time.monotonic() < deadline:
        st = busy_worker(runs)
        if st is not None:
            os.kill(st["pid"], signal.SIGKILL)
            killed.append(st["id"])
            return
        time.sleep(0.05)


def test_a_dead_ray_worker_interrupts_and_the_same_call_resumes(tmp_path, ray_local):
    slow = ["problem.runs=2", "problem.steps=20", "solver.options.episodes=1500"]
    reference = tmp_path / "ref"
    sweep(TAG, GRID, seeds=1, out=reference, workers=2, sets=slow)
    out = tmp_path / "killed"
    killed: list = []
    stop = threading.Event()
    killer = threading.Thread(target=_kill_first_busy_worker, args=(out / "runs", killed, stop))
    killer.start()
    try:
        with pytest.raises(
            SweepInterrupted, match="a Ray worker died.*Run the same command again to resume"
        ):
            sweep(TAG, GRID, seeds=1, out=out, workers=2, sets=slow, backend="ray")
    finally:
        stop.set()
        killer.join()
    assert killed, "no worker got going"
    st = json.loads((out / "runs" / killed[0] / "status.json").read_text())
    assert st["state"] == "running"  # left as it was: the next call reruns it
    counts = sweep(TAG, GRID, seeds=1, out=out, workers=2, sets=slow, backend="ray")
    assert counts["done"] == 2 and counts["failed"] == 0
    assert rows(out) == rows(reference)


def test_an_experiment_runs_on_ray_into_part_folders(tmp_path, ray_local):
    exp = tmp_path / "exp.toml"
    exp.write_text(f"""
[[part]]
name = "a"
file = {json.dumps(TAG)}
set = {json.dumps(FAST)}
[part.grid]
"solver.options.ucb_c" = [5]

[[part]]
name = "b"
file = {json.dumps(TAG)}
seeds = 2
set = {json.dumps(FAST)}
""")
    out = tmp_path / "s"
    assert (
        main(
            [
                "sweep",
                "--experiment",
                str(exp),
                "--out",
                str(out),
                "--backend",
                "ray",
                "--workers",
                "2",
                "--quiet",
            ]
        )
        == 0
    )
    table = rows(out)
    assert [(r["part"], r["combination"], r["seed"]) for r in table[::2]] == [
        ("a", "0000", "1"),
        ("b", "0000", "1"),
        ("b", "0001", "2"),
    ]
    assert all(
        (out / "runs" / p / c / "problem.toml").exists()
        for p, c in (("a", "0000"), ("b", "0000"), ("b", "0001"))
    )


def _no_ray_env(tmp_path: Path) -> dict:
    """An environment where ``import ray`` fails, as without the extra."""
    site = tmp_path / "no_ray"
    (site / "ray").mkdir(parents=True)
    (site / "ray" / "__init__.py").write_text("raise ImportError(\"No module named 'ray'\")\n")
    return dict(os.environ, PYTHONPATH=str(site))


def test_without_ray_the_ray_backend_says_what_to_install(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "pyoppt.cli",
            "sweep",
            TAG,
            "--grid",
            GRID[0],
            "--out",
            str(tmp_path / "s"),
            "--backend",
            "ray",
        ],
        env=_no_ray_env(tmp_path),
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2, r.stderr
    assert "pip install 'pyoppt[ray]'" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "s").exists()


def test_a_mistyped_backend_or_a_stray_address_is_a_usage_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["sweep", TAG, "--grid", GRID[0], "--out", str(tmp_path / "s"), "--backend", "rey"])
    assert exit_.value.code == 2 and 'did you mean "ray"' in capsys.readouterr().err
    assert (
        main(["sweep", TAG, "--grid", GRID[0], "--out", str(tmp_path / "s"), "--address", "auto"])
        == 2
    )
    assert "--address is for the ray backend" in capsys.readouterr().err
