"""Sweeps: grid parsing, results equal to single runs, resume, a killed worker, failures."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from sweep_helpers import TIGER, busy_worker, example_env, sigint_blocked

from pyoppt.contracts.errors import ProblemFileError
from pyoppt.lab.sweep import combinations, parse_grid, split_values, sweep
from pyoppt.running.recording import read_jsonl

ROOT = Path(__file__).resolve().parents[1]
TAG = str(ROOT / "problems" / "tag.toml")
FAST = ["problem.runs=2", "problem.steps=8", "solver.options.episodes=150"]
TIMING = {"planning_cpu_s", "run"}
# The sweeps that are stopped or lose a worker run the Tiger: a few seconds of work per
# combination at these settings, long enough to stop in the middle of its first ones.
SLOW_TIGER = ["problem.runs=12", "solver.options.episodes=5000"]


def rows(path: Path) -> list[dict]:
    with open(path / "results.csv", newline="") as f:
        return [{k: v for k, v in r.items() if k not in TIMING} for r in csv.DictReader(f)]


def test_portable_paths_change_only_paths_under_the_folder(tmp_path):
    from pyoppt.lab.sweep import portable

    root = str(tmp_path.resolve())
    assert portable(
        [f"{root}/p/a.toml", f"extends={root}/b.toml", f'["{root}/c.toml"]'], tmp_path
    ) == ["p/a.toml", "extends=b.toml", '["c.toml"]']
    # Elsewhere the same letters are left alone: /mnt/<root>/x is another file.
    assert portable({"f": f"/mnt{root}/x.toml", "n": 3}, tmp_path) == {
        "f": f"/mnt{root}/x.toml",
        "n": 3,
    }


def test_grid_values_split_outside_brackets():
    assert split_values("[0.9,0.06],[1.0,-0.1]") == ["[0.9,0.06]", "[1.0,-0.1]"]
    assert split_values('"a,b",c') == ['"a,b"', "c"]
    grid = parse_grid(["solver.options.ucb_c=5,10", "extends=a.toml,b.toml"])
    combos = combinations(grid, seeds=3, base_seed=7)
    assert len(combos) == 12 and combos[0].seed == 7 and combos[2].seed == 9
    assert combos[3].overrides() == ["solver.options.ucb_c=5", "extends=b.toml"]
    with pytest.raises(ProblemFileError, match="expected KEY=V1,V2"):
        parse_grid(["solver.options.ucb_c"])


def test_sweep_rows_equal_the_runs_they_stand_for(tmp_path):
    from pyoppt.problem.config import load_problem
    from pyoppt.running.runner import run

    counts = sweep(
        TAG, ["solver.options.ucb_c=5,10"], seeds=2, out=tmp_path / "s", workers=2, sets=FAST
    )
    assert counts == {"total": 4, "done": 4, "failed": 0, "running": 0, "skipped": 0}
    table = rows(tmp_path / "s")
    assert len(table) == 8 and {r["solver.options.ucb_c"] for r in table} == {"5", "10"}
    # The combination (ucb_c = 10, second seed) run on its own gives the same episodes.
    run(load_problem(TAG, FAST + ["solver.options.ucb_c=10"]), seed=2, out=tmp_path / "alone")
    alone = [e["discounted_return"] for e in read_jsonl(tmp_path / "alone" / "episodes.jsonl")]
    mine = [
        float(r["discounted_return"])
        for r in table
        if r["solver.options.ucb_c"] == "10" and r["seed"] == "2"
    ]
    assert mine == alone


def test_a_second_call_resumes_and_redoes_only_unfinished(tmp_path):
    out = tmp_path / "s"
    sweep(TAG, ["solver.options.ucb_c=5,10"], seeds=1, out=out, sets=FAST)
    first = rows(out)
    kept = (out / "runs" / "0000" / "episodes.jsonl").stat().st_mtime_ns
    (out / "runs" / "0001" / "status.json").unlink()  # as if killed mid-run
    counts = sweep(TAG, ["solver.options.ucb_c=5,10"], seeds=1, out=out, sets=FAST)
    assert counts["skipped"] == 1 and counts["done"] == 2
    assert (out / "runs" / "0000" / "episodes.jsonl").stat().st_mtime_ns == kept
    assert rows(out) == first


def test_a_different_sweep_in_the_same_folder_is_refused(tmp_path):
    sweep(TAG, ["solver.options.ucb_c=5"], seeds=1, out=tmp_path / "s", sets=FAST)
    with pytest.raises(ProblemFileError, match="holds a different sweep"):
        sweep(TAG, ["solver.options.ucb_c=6"], seeds=1, out=tmp_path / "s", sets=FAST)


def test_a_bad_grid_value_fails_before_anything_runs(tmp_path):
    with pytest.raises(ProblemFileError, match="did you mean"):
        sweep(TAG, ["solver.options.ucb=5,10"], seeds=1, out=tmp_path / "s", sets=FAST)
    assert not (tmp_path / "s" / "runs").exists()


CRASHY = '''
from pyoppt import hookimpl
from pyoppt.contracts.components import Options
from pyoppt_classic.tag import TagReward
from pydantic import Field


class CrashyOptions(TagReward.Options):
    fail: bool = Field(False, description="raise at the third step")


class CrashyReward(TagReward):
    """Tag's reward that raises on demand, for testing failure handling."""

    name = "crashy_reward"
    Options = CrashyOptions

    def reward(self, state, action, next_state, info):
        if self.options.fail and self.context.role == "execution":
            self.calls = getattr(self, "calls", 0) + 1
            if self.calls == 3:
                raise RuntimeError("crashy reward gave up")
        return super().reward(state, action, next_state, info)


@hookimpl
def pyoppt_register_components():
    return [CrashyReward]
'''


def plugin_site(tmp_path: Path) -> dict:
    site = tmp_path / "site"
    (site / "crashy-0.1.dist-info").mkdir(parents=True)
    (site / "crashy_plugin.py").write_text(CRASHY)
    (site / "crashy-0.1.dist-info" / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: crashy\nVersion: 0.1\n"
    )
    (site / "crashy-0.1.dist-info" / "entry_points.txt").write_text(
        "[pyoppt]\ncrashy = crashy_plugin\n"
    )
    return dict(os.environ, PYTHONPATH=str(site))


def cli(args, env, **kw):
    return subprocess.run(
        [sys.executable, "-m", "pyoppt.cli", *args],
        env=env,
        cwd=ROOT,
        capture_output=True,
        text=True,
        **kw,
    )


def test_a_failing_combination_is_recorded_and_the_rest_go_on(tmp_path):
    env = plugin_site(tmp_path)
    out = tmp_path / "s"
    args = [
        "sweep",
        TAG,
        "--grid",
        "execution.reward.options.fail=false,true",
        "--seeds",
        "2",
        "--out",
        str(out),
        "--workers",
        "2",
        "--quiet",
        "--set",
        "execution.reward.plugin=crashy_reward",
    ] + [x for s in FAST for x in ("--set", s)]
    r = cli(args, env)
    assert r.returncode == 1 and "2 failed" in r.stdout
    table = rows(out)
    failed = [t for t in table if t["status"] == "failed"]
    assert len(failed) == 2 and all("crashy reward gave up" in t["error"] for t in failed)
    assert all("episode 0, step 2" in t["error"] for t in failed)
    assert len([t for t in table if t["status"] == "done"]) == 4  # 2 combinations x 2 episodes


def test_progress_into_a_log_file_is_a_line_per_finished_combination(tmp_path, capsys):
    from rich.console import Console

    from pyoppt.cli import PlainProgress, main

    # With a clock that ticks 10 minutes a combination: counts, elapsed and the time left.
    lines, now = [], [0.0]
    console = Console(file=None, force_terminal=False, width=200)
    console.print = lambda text, **kw: lines.append(text)  # type: ignore[method-assign]
    plain = PlainProgress(console, clock=lambda: now[0])
    plain.update({"total": 10, "done": 4, "failed": 0, "running": 0, "skipped": 4})
    for done, minutes in ((4, 1), (5, 10), (5, 15), (6, 20)):  # (5, 15): a running count
        now[0] = minutes * 60.0
        plain.update({"total": 10, "done": done, "failed": 0, "running": 2, "skipped": 4})
    assert lines == [
        "combinations 4/10: 4 finished by an earlier call",
        "combinations 5/10: done 5, running 2, failed 0; 10 min elapsed, about 50 min left",
        "combinations 6/10: done 6, running 2, failed 0; 20 min elapsed, about 40 min left",
    ]
    # The command, its output captured (not a terminal), prints those lines as it goes.
    assert (
        main(
            ["sweep", TAG, "--grid", "solver.options.ucb_c=5,10", "--out", str(tmp_path / "s")]
            + [x for s in FAST for x in ("--set", s)]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "combinations 1/2: done 1, running " in out and "left" in out.split("\n")[0]
    assert "combinations 2/2: done 2, running 0, failed 0" in out
    assert "2 of 2 combinations done" in out


def test_results_grow_as_the_sweep_goes(tmp_path):
    # `pyoppt plot` can draw a sweep in progress: results.csv is rewritten as each combination
    # finishes, with the combinations not finished yet as "running" or "missing" rows.
    seen = []

    def progress(counts):
        if counts["done"] == 1 and not seen:
            seen.append(rows(tmp_path / "s"))

    sweep(
        TAG,
        ["solver.options.ucb_c=5,10"],
        seeds=1,
        out=tmp_path / "s",
        workers=1,
        sets=FAST,
        on_progress=progress,
    )
    partial = seen[0]
    assert [r["status"] for r in partial[:2]] == ["done", "done"]
    assert partial[2]["status"] in ("running", "missing") and len(partial) == 3
    final = rows(tmp_path / "s")
    assert [{k: r[k] for k in final[0]} for r in partial[:2]] == final[:2]  # + an error column


def busy_worker_of(proc: subprocess.Popen, runs: Path) -> dict:
    """The status of a combination of the sweep ``proc`` a few steps into its run; fails at
    once, with the sweep's own message, if the sweep ends before."""
    deadline = time.monotonic() + 120
    while proc.poll() is None and time.monotonic() < deadline:
        busy = busy_worker(runs)
        if busy is not None:
            return busy
        time.sleep(0.05)
    if proc.poll() is None:
        proc.kill()
    pytest.fail(
        f"no worker got going (the sweep's exit status {proc.wait()}):\n"
        f"{proc.stderr.read() if proc.stderr else ''}"
    )


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_killing_a_worker_then_rerunning_gives_the_uninterrupted_results(tmp_path):
    env = example_env(tmp_path)

    def args(out):
        return [
            "sweep",
            TIGER,
            "--grid",
            "solver.options.ucb_c=50,100",
            "--seeds",
            "2",
            "--out",
            str(out),
            "--workers",
            "2",
            "--quiet",
        ] + [x for s in SLOW_TIGER for x in ("--set", s)]

    reference = tmp_path / "ref"
    assert cli(args(reference), env).returncode == 0
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        [sys.executable, "-m", "pyoppt.cli", *args(out)],
        env=env,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    victim = busy_worker_of(proc, out / "runs")["pid"]
    os.kill(victim, signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1 and "Run the same command again to resume" in err
    assert cli(args(out), env).returncode == 0
    assert rows(out) == rows(reference)


# Experiment files: several parts in one sweep -------------------------------------------------
def _experiment(tmp_path: Path, parts: str) -> Path:
    """An experiment file in its own folder, beside a thin problem file that extends Tag."""
    (tmp_path / "problems").mkdir(exist_ok=True)
    (tmp_path / "problems" / "fast_tag.toml").write_text(
        f"extends = {json.dumps(TAG)}\n[problem]\nruns = 2\nsteps = 8\n"
        f"[solver.options]\nepisodes = 150\n"
    )
    (tmp_path / "exp").mkdir(exist_ok=True)
    path = tmp_path / "exp" / "experiment.toml"
    path.write_text('[experiment]\nname = "two_parts"\ndescription = "a test"\n' + parts)
    return path


def test_an_experiment_of_two_parts_runs_as_one_sweep(tmp_path):
    from pyoppt.lab.experiments import run_experiment

    tag_from_exp = os.path.relpath(TAG, tmp_path / "exp")
    exp = _experiment(
        tmp_path,
        f"""
[[part]]
name = "ucb"
file = "../problems/fast_tag.toml"
seeds = 2
set = ["problem.runs=1"]
[part.grid]
"solver.options.ucb_c" = [5, 10.5]

[[part]]
name = "depth"
file = "../problems/fast_tag.toml"
seed = 3
[part.grid]
solver.options.max_depth = [3, 6]
extends = [{json.dumps(tag_from_exp)}]
""",
    )
    out = tmp_path / "s"
    counts = run_experiment(exp, out, workers=2)
    assert counts == {"total": 6, "done": 6, "failed": 0, "running": 0, "skipped": 0}
    with open(out / "results.csv", newline="") as f:
        reader = csv.DictReader(f)
        table, fields = list(reader), reader.fieldnames
    assert fields[:7] == [
        "part",
        "combination",
        "seed",
        "status",
        "solver.options.ucb_c",
        "solver.options.max_depth",
        "extends",
    ]
    ucb = [r for r in table if r["part"] == "ucb"]
    depth = [r for r in table if r["part"] == "depth"]
    assert len(ucb) == 4 and len(depth) == 4  # 2 x 2 seeds x 1 episode; 2 x 1 seed x 2 episodes
    assert {r["solver.options.ucb_c"] for r in ucb} == {"5", "10.5"}
    assert {r["seed"] for r in depth} == {"3"}
    assert {r["solver.options.ucb_c"] for r in depth} == {""}
    # sweep.json leads from each combination to its folder and resolved problem file.
    about = json.loads((out / "sweep.json").read_text())
    assert about["experiment"]["name"] == "two_parts"
    assert [(c["part"], c["id"]) for c in about["combinations"]] == [
        ("ucb", "0000"),
        ("ucb", "0001"),
        ("ucb", "0002"),
        ("ucb", "0003"),
        ("depth", "0000"),
        ("depth", "0001"),
    ]
    for c in about["combinations"]:
        assert c["folder"] == f"runs/{c['part']}/{c['id']}"
        assert "max_depth = " in (out / c["problem"]).read_text() or c["part"] == "ucb"
    # The experiment resumes as one sweep.
    again = run_experiment(exp, out)
    assert again["skipped"] == 6 and again["done"] == 6


def test_a_sweep_resumes_from_another_checkout_of_the_same_tree(tmp_path, monkeypatch):
    # sweep.json keeps paths relative to the folder the sweep started in, so that a sweep run
    # from one checkout (a pinned worktree, say) resumes from another.
    from pyoppt.lab.experiments import run_experiment

    parts = (
        '[[part]]\nname = "one"\nfile = "../problems/fast_tag.toml"\nseeds = 2\n'
        '[part.grid]\n"solver.options.ucb_c" = [5]\n'
    )
    first, second = tmp_path / "first", tmp_path / "second"
    for checkout in (first, second):
        checkout.mkdir()
        _experiment(checkout, parts)
    out = tmp_path / "s"
    monkeypatch.chdir(first)
    run_experiment("exp/experiment.toml", out)
    written = (out / "sweep.json").read_text()
    kept = json.loads(written)
    assert kept.pop("started_in") == str(first.resolve())
    assert str(first) not in json.dumps(kept) and '"problems/fast_tag.toml"' in written
    # From another folder of the same checkout: the same files, so the same sweep.
    monkeypatch.chdir(first / "exp")
    assert run_experiment("experiment.toml", out)["skipped"] == 2
    monkeypatch.chdir(first)
    assert run_experiment("exp/experiment.toml", out)["skipped"] == 2
    written = (out / "sweep.json").read_text()
    (out / "runs" / "one" / "0001" / "status.json").unlink()  # as if killed mid-run
    monkeypatch.chdir(second)
    again = run_experiment("exp/experiment.toml", out)
    assert again["skipped"] == 1 and again["done"] == 2
    # A sweep.json of an earlier version, with absolute paths, resumes from its own checkout.
    about = json.loads(written)
    del about["started_in"]
    about["spec"] = json.loads(
        json.dumps(about["spec"]).replace('"problems/', json.dumps(str(second))[:-1] + "/problems/")
    )
    assert str(second) in json.dumps(about["spec"])
    (out / "sweep.json").write_text(json.dumps(about))
    assert run_experiment("exp/experiment.toml", out)["skipped"] == 2
    # From the first checkout, the old absolute paths name another tree: refused, saying why.
    (out / "sweep.json").write_text(json.dumps(about))
    monkeypatch.chdir(first)
    with pytest.raises(ProblemFileError, match="relative to the folder the sweep was started"):
        run_experiment("exp/experiment.toml", out)


def test_an_experiment_grows_by_new_parts_and_keeps_what_it_ran(tmp_path):
    from pyoppt.lab.experiments import run_experiment

    one = (
        '[[part]]\nname = "one"\nfile = "../problems/fast_tag.toml"\n'
        '[part.grid]\n"solver.options.ucb_c" = [5]\n'
    )
    two = one.replace('"one"', '"two"').replace("[5]", "[6]")
    exp = _experiment(tmp_path, one)
    out = tmp_path / "s"
    run_experiment(exp, out)
    kept = (out / "runs" / "one" / "0000" / "episodes.jsonl").stat().st_mtime_ns
    exp.write_text(exp.read_text() + two)  # a part added: the sweep goes on
    counts = run_experiment(exp, out)
    assert counts == {"total": 2, "done": 2, "failed": 0, "running": 0, "skipped": 1}
    assert (out / "runs" / "one" / "0000" / "episodes.jsonl").stat().st_mtime_ns == kept
    assert {r["part"] for r in rows(out)} == {"one", "two"}
    # A part that changed is another sweep.
    exp.write_text(exp.read_text().replace("[6]", "[7]").replace("[5]", "[4]"))
    with pytest.raises(ProblemFileError, match="holds a different sweep"):
        run_experiment(exp, out)


def test_a_problem_file_edited_between_two_calls_is_refused_naming_the_key(tmp_path, capsys):
    from pyoppt.cli import main

    exp = _experiment(
        tmp_path,
        '[[part]]\nname = "one"\nfile = "../problems/fast_tag.toml"\n'
        '[part.grid]\n"solver.options.ucb_c" = [5, 6]\n',
    )
    out = tmp_path / "s"
    assert main(["sweep", "--experiment", str(exp), "--out", str(out), "--quiet"]) == 0
    problem = tmp_path / "problems" / "fast_tag.toml"
    text = problem.read_text()
    problem.write_text(text.replace("episodes = 150", "episodes = 151"))
    (out / "runs" / "one" / "0001" / "status.json").unlink()  # one left to resume
    assert main(["sweep", "--experiment", str(exp), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "runs/one/0000/problem.toml" in err
    assert "solver.options.episodes: 150 in the finished run, 151 now" in err
    assert "Traceback" not in err and not (out / "runs" / "one" / "0001" / "status.json").exists()
    problem.write_text(text)  # restored: the sweep resumes
    assert main(["sweep", "--experiment", str(exp), "--out", str(out), "--quiet"]) == 0


def test_a_bad_key_in_a_part_names_the_experiment_file_the_part_and_the_key(tmp_path, capsys):
    from pyoppt.cli import main

    exp = _experiment(
        tmp_path,
        """
[[part]]
name = "map"
file = "../problems/fast_tag.toml"
[part.grid]
"solver.options.ucb_c" = [5]

[[part]]
name = "key_cells"
file = "../problems/fast_tag.toml"
sedes = 3
[part.grid]
"solver.options.ucb" = [5, 10]
""",
    )
    lines = exp.read_text().splitlines()

    def at(text: str) -> str:
        return f"{exp}:{next(i for i, s in enumerate(lines, 1) if s.startswith(text))}"

    out = tmp_path / "s"
    assert main(["sweep", "--experiment", str(exp), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert (
        f'{at("sedes")}: part "key_cells" sedes: unknown key "sedes"; did you mean "seeds"?'
    ) in err
    assert (
        f'{at(chr(34) + "solver.options.ucb" + chr(34))}: part "key_cells" grid '
        f'"solver.options.ucb": unknown option "ucb"; did you mean "ucb_c"?'
    ) in err
    assert "2 problems" in err and not out.exists()


@pytest.fixture
def ctrl_c_raises():
    """Python's own Ctrl-C handler in this process for the test, as in a terminal, even when the
    tests run with SIGINT ignored (a background job, ``(trap '' INT; pytest) &``: Python then
    leaves it ignored, and so would every child). Children started meanwhile take Ctrl-C as
    from a terminal (a handler, unlike an ignored signal, is reset by exec). Put back after."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


@pytest.mark.parametrize("how", ["SIGTERM to the sweep", "Ctrl-C", "SIGTERM to a Ray sweep"])
def test_stopping_the_sweep_stops_its_workers_and_the_same_command_resumes_it(
    tmp_path, how, ctrl_c_raises
):
    # Before, SIGTERM left the workers running on as orphans, and Ctrl-C let the pool run
    # every queued combination before the command returned; on Ray, SIGTERM met Ray's own
    # handler (sys.exit) and the command said nothing.
    if "Ray" in how:
        pytest.importorskip("ray")
    env = example_env(tmp_path)

    def args(out):
        return [
            "sweep",
            TIGER,
            "--grid",
            "solver.options.ucb_c=50,100,150",
            "--seeds",
            "2",
            "--out",
            str(out),
            "--workers",
            "2",
        ] + [x for s in SLOW_TIGER for x in ("--set", s)]

    out = tmp_path / "stopped"
    backend = ["--backend", "ray"] if "Ray" in how else []
    # Its own session, as a command started from a terminal is its own process group.
    proc = subprocess.Popen(
        [sys.executable, "-m", "pyoppt.cli", *args(out), *backend],
        env=env,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    busy_worker_of(proc, out / "runs")
    if how == "Ctrl-C":
        os.killpg(proc.pid, signal.SIGINT)  # a terminal sends it to the whole group
    else:
        proc.send_signal(signal.SIGTERM)  # to the sweep alone
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130
    assert "interrupted:" in err and "the same command resumes the sweep" in err
    assert "Traceback" not in err
    # The stop met running work (a combination takes about a second here, and the busy one had
    # most of it left), which stays "running" for the resume; the queued combinations did not
    # run, and no worker is left running.
    states = [json.loads(f.read_text()) for f in (out / "runs").rglob("status.json")]
    assert any(st["state"] == "running" for st in states)
    assert sum(st["state"] == "done" for st in states) < 6
    # Gone within 0.5 s of the command's end (5 s on Ray: its forced cancel takes a moment).
    deadline = time.monotonic() + (0.5 if not backend else 5.0)
    while any(alive(st["pid"]) for st in states) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [st["pid"] for st in states if alive(st["pid"])]
    reference = tmp_path / "ref"
    assert cli(args(reference) + ["--quiet"], env).returncode == 0
    assert cli(args(out) + ["--quiet"], env).returncode == 0
    assert rows(out) == rows(reference)


def test_local_workers_start_with_ctrl_c_held_back_for_the_parent():
    # A Ctrl-C reaches the whole process group: a worker still starting up (before its
    # initializer ignores SIGINT) would die of it with a traceback. Workers start with SIGINT
    # blocked, and the parent's mask is as it was.
    from pyoppt.lab.backends import LocalBackend

    seen: list[bool] = []
    LocalBackend(2).run(sigint_blocked, [(0,), (1,), (2,)], lambda n: None, seen.append)
    assert seen == [True, True, True]
    assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, [])


def test_a_second_ctrl_c_during_the_stop_does_not_cut_it_short(ctrl_c_raises):
    # The stop ends the workers; a Ctrl-C in the middle of it must not leave one running.
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    from pyoppt.lab.backends import _stop, _worker_start

    pool = ProcessPoolExecutor(
        1, mp_context=get_context("spawn"), initializer=_worker_start, initargs=(os.getpid(),)
    )
    pool.submit(time.sleep, 60)
    deadline = time.monotonic() + 60
    while not pool._processes and time.monotonic() < deadline:
        time.sleep(0.05)
    procs = list(pool._processes.values())
    assert procs
    sent: list[int] = []
    for proc in procs:
        terminate = proc.terminate

        def ctrl_c_then(terminate=terminate):
            if not sent:  # once, from the stop (the pool's own thread terminates again later)
                sent.append(1)
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)  # the handler runs at the next bytecode of the main thread
            terminate()

        proc.terminate = ctrl_c_then
    try:
        _stop(pool)
    except KeyboardInterrupt:
        pytest.fail("the second Ctrl-C cut the stop short")
    # The pool's own thread may reap a worker at the same time, so is_alive() can lag a moment.
    deadline = time.monotonic() + 10
    while any(proc.is_alive() for proc in procs) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert sent and not any(proc.is_alive() for proc in procs)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
