"""``pyoppt plot``: a sweep folder read back, the 95% intervals, the grouped numbers, figures,
plugins' figures, and the command's errors (fake sweep folders written here)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import pytest
import tomli_w

from pyoppt import hookimpl
from pyoppt.cli import main
from pyoppt.contracts.registry import PluginManager
from pyoppt.lab.plots import (
    PlotReport,
    SweepFolderError,
    SweepResults,
    map_cells,
    mean_interval,
    mean_summary,
    measure_map,
    parse_value,
    plot_sweep,
    rate_summary,
    summary_tables,
    t_quantile,
    wilson_interval,
)

PNG = b"\x89PNG\r\n\x1a\n"


# Statistics against hand-computed values ---------------------------------------------------------
def test_wilson_interval_by_hand():
    # 3 of 4, z = 1.959964: z^2 = 3.841459, 1 + z^2/n = 1.960365,
    # centre = (0.75 + 0.480182) / 1.960365 = 0.627528,
    # half = z / 1.960365 * sqrt(0.75 * 0.25 / 4 + 3.841459 / 64) = 0.326886.
    lo, hi = wilson_interval(3, 4)
    assert lo == pytest.approx(0.300642, abs=1e-5) and hi == pytest.approx(0.954414, abs=1e-5)
    # 8 of 10: the textbook (0.490, 0.943).
    assert wilson_interval(8, 10) == pytest.approx((0.490162, 0.943318), abs=1e-5)
    # 0 of 5: lower bound 0, upper z^2 / (n + z^2) = 3.841459 / 8.841459.
    lo, hi = wilson_interval(0, 5)
    assert lo == 0.0 and hi == pytest.approx(3.841459 / 8.841459, abs=1e-6)
    lo, hi = wilson_interval(5, 5)
    assert hi == 1.0 and lo == pytest.approx(5 / 8.841459, abs=1e-6)
    with pytest.raises(ValueError):
        wilson_interval(1, 0)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_t_quantiles_match_the_tables():
    for df, t in (
        (1, 12.7062),
        (2, 4.3027),
        (3, 3.1824),
        (4, 2.7764),
        (9, 2.2622),
        (29, 2.0452),
        (120, 1.9799),
    ):
        assert t_quantile(df) == pytest.approx(t, abs=1e-4)
    assert t_quantile(10**6) == pytest.approx(1.959966, abs=1e-5)
    assert t_quantile(4, 0.90) == pytest.approx(2.1318, abs=1e-4)


def test_mean_interval_by_hand():
    # 1, 2, 3, 4: mean 2.5, s^2 = 5/3, s = 1.290994, t(3) = 3.182446, half = 2.054260.
    mean, lo, hi = mean_interval([1, 2, 3, 4])
    assert mean == 2.5
    assert (lo, hi) == pytest.approx((2.5 - 2.054260, 2.5 + 2.054260), abs=1e-5)
    m, lo, hi = mean_interval([7.0])
    assert m == 7.0 and math.isnan(lo) and math.isnan(hi)
    assert mean_summary([7.0]) == {"n": 1, "mean": 7.0, "ci_low": None, "ci_high": None}
    assert mean_summary([]) == {"n": 0, "mean": None, "ci_low": None, "ci_high": None}
    assert rate_summary([])["rate"] is None
    assert rate_summary([True, None, False])["n"] == 2  # None: the measure does not apply
    s = rate_summary([True, False, True, True])
    assert (s["n"], s["count"], s["rate"]) == (4, 3, 0.75)


def test_parse_value_restores_types():
    assert parse_value("") is None
    assert parse_value("True") is True and parse_value("false") is False
    assert parse_value("12") == 12 and isinstance(parse_value("12"), int)
    assert parse_value("-6.5") == -6.5
    assert parse_value("[0.9, -0.1]") == [0.9, -0.1]
    assert parse_value('{"a": 1}') == {"a": 1}
    assert parse_value('"movo_distance"') == "movo_distance"
    assert parse_value("b.toml") == "b.toml"
    assert parse_value("[not json") == "[not json"


# A fake sweep ----------------------------------------------------------------------------------
GRID = [["solver.options.ucb_c", ["5", "10"]], ["extends", ["a.toml", "b.toml"]]]
# (ucb_c, extends) -> episodes (success, discounted return); seed 1 only.
EPISODES = {
    ("5", "a.toml"): [(True, 1.0), (False, 2.0)],
    ("5", "b.toml"): [(True, 3.0), (True, 4.0)],
    ("10", "a.toml"): [(False, -1.0), (False, -3.0), (True, 5.0)],
    ("10", "b.toml"): None,  # failed
}
HEADER = [
    "combination",
    "seed",
    "status",
    "solver.options.ucb_c",
    "extends",
    "run",
    "episode",
    "discounted_return",
    "return",
    "steps",
    "success",
    "terminated",
    "start_state",
    "error",
]


def _problem(name: str, ucb: str) -> dict:
    return {
        "problem": {"name": name, "discount": 0.95},
        "solver": {"plugin": "abt", "options": {"ucb_c": float(ucb)}},
        "planning": {"transition": {"plugin": "fake_transition", "options": {}}},
    }


def make_sweep(root: Path, parts: bool = False) -> Path:
    """A sweep folder like ``pyoppt sweep`` writes (optionally with a part column and
    ``runs/<part>/<id>/`` folders): sweep.json, results.csv, each combination's problem.toml."""
    root.mkdir(parents=True, exist_ok=True)
    spec = {"file": "/x/fake.toml", "grid": GRID, "seeds": 1, "base_seed": 1, "sets": []}
    if parts:  # the layout of an experiment: parts with their grids, every combination
        spec = {
            "format": 1,
            "spec": {"parts": []},
            "experiment": {"file": "/x/exp.toml"},
            "parts": [{"name": n, "grid": dict(GRID), "folder": f"runs/{n}"} for n in ("p1", "p2")],
            "combinations": [
                {"part": n, "id": f"{i:04d}", "folder": f"runs/{n}/{i:04d}"}
                for n in ("p1", "p2")
                for i in range(len(EPISODES))
            ],
        }
    (root / "sweep.json").write_text(json.dumps(spec))
    header = (["part"] if parts else []) + HEADER
    rows = []
    for part in ["p1", "p2"] if parts else [None]:
        for i, ((ucb, ext), eps) in enumerate(EPISODES.items()):
            cid = f"{i:04d}"
            folder = root / "runs" / part / cid if part else root / "runs" / cid
            folder.mkdir(parents=True)
            (folder / "problem.toml").write_text(tomli_w.dumps(_problem(f"{part}-{cid}", ucb)))
            base = {"combination": cid, "seed": 1, "solver.options.ucb_c": ucb, "extends": ext}
            if part:
                base["part"] = part
            if eps is None:
                rows.append({**base, "status": "failed", "error": "boom"})
                continue
            for e, (succ, ret) in enumerate(eps):
                rows.append(
                    {
                        **base,
                        "status": "done",
                        "run": "fake-s1",
                        "episode": e,
                        "discounted_return": ret,
                        "return": ret,
                        "steps": 3 + e,
                        "success": succ,
                        "terminated": succ,
                        "start_state": json.dumps([e, 0.5]),
                    }
                )
    with open(root / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=header)
        w.writeheader()
        w.writerows(rows)
    return root


def test_results_are_read_back_with_types(tmp_path):
    res = SweepResults.load(make_sweep(tmp_path / "s"))
    assert res.grid_keys == ["solver.options.ucb_c", "extends"]
    assert len(res.rows) == 8 and len(res.done) == 7
    first = res.done[0]
    assert first["combination"] == "0000" and first["seed"] == 1 and first["success"] is True
    assert first["start_state"] == [0, 0.5] and first["error"] is None
    assert first["solver.options.ucb_c"] == 5 and res.label(0, "solver.options.ucb_c") == "5"
    assert res.problem("0002")["solver"]["options"]["ucb_c"] == 10.0
    assert res.problem_of(res.done[-1])["problem"]["name"] == "None-0002"
    assert res.problem("0002") is res.problem("0002")  # cached
    assert res.problem("0099") is None
    assert res.combinations() == [(None, "0000"), (None, "0001"), (None, "0002"), (None, "0003")]


def test_grid_keys_without_sweep_json_come_from_the_header(tmp_path):
    root = make_sweep(tmp_path / "s")
    (root / "sweep.json").unlink()
    assert SweepResults.load(root).grid_keys == ["solver.options.ucb_c", "extends"]


def _group(tables, part, keys, group):
    for p, k, groups in tables:
        if p == part and k == keys:
            for g in groups:
                if g["group"] == group:
                    return g
    raise AssertionError(f"no group {group} in {keys}")


def test_grouped_numbers(tmp_path):
    res = SweepResults.load(make_sweep(tmp_path / "s"))
    tables = summary_tables(res)
    assert [k for _, k, _ in tables] == [
        ("solver.options.ucb_c",),
        ("extends",),
        ("solver.options.ucb_c", "extends"),
    ]
    g = _group(tables, None, ("solver.options.ucb_c",), "solver.options.ucb_c=5")
    # returns 1, 2, 3, 4; successes 3 of 4: the hand-computed intervals above.
    assert (g["n"], g["successes"], g["success_rate"], g["failed"]) == (4, 3, 0.75, 0)
    assert (g["success_ci_low"], g["success_ci_high"]) == pytest.approx(
        (0.300642, 0.954414), abs=1e-5
    )
    assert g["mean_return"] == 2.5
    assert (g["return_ci_low"], g["return_ci_high"]) == pytest.approx(
        (0.445740, 4.554260), abs=1e-5
    )
    g = _group(tables, None, ("solver.options.ucb_c",), "solver.options.ucb_c=10")
    assert (g["n"], g["successes"], g["failed"]) == (3, 1, 1)
    assert g["mean_return"] == pytest.approx(1 / 3)
    g = _group(tables, None, ("extends",), "extends=b.toml")
    assert (g["n"], g["successes"], g["mean_return"], g["failed"]) == (2, 2, 3.5, 1)
    g = _group(
        tables, None, ("solver.options.ucb_c", "extends"), "solver.options.ucb_c=10, extends=b.toml"
    )
    assert (g["n"], g["success_rate"], g["mean_return"], g["failed"]) == (0, None, None, 1)


def test_plot_writes_tables_and_figures(tmp_path):
    root = make_sweep(tmp_path / "s")
    report = plot_sweep(root, hook=PluginManager(load_entry_points=False).hook)
    out = root / "figures"
    names = sorted(p.name for p in report.files)
    assert names == [
        "by_extends.png",
        "by_solver.options.ucb_c.png",
        "by_solver.options.ucb_c__extends.png",
        "map_solver.options.ucb_c__extends.png",
        "summary.csv",
        "summary.md",
    ]
    assert report.errors == []
    for p in report.files:
        assert p.parent == out and p.stat().st_size > 0
        if p.suffix == ".png":
            assert p.read_bytes()[:8] == PNG
    with open(out / "summary.csv", newline="") as f:
        lines = list(csv.DictReader(f))
    ucb5 = next(r for r in lines if r["group"] == "solver.options.ucb_c=5")
    assert (ucb5["n"], ucb5["successes"], float(ucb5["success_rate"])) == ("4", "3", 0.75)
    assert float(ucb5["return_ci_high"]) == pytest.approx(4.554260, abs=1e-5)
    md = (out / "summary.md").read_text()
    assert "| solver.options.ucb_c=5 | 4 | 3 | 0.750 [0.301, 0.954] | 2.50 [0.45, 4.55] | 0 |" in md


def test_maps_of_a_measure_over_two_grid_keys(tmp_path):
    res = SweepResults.load(make_sweep(tmp_path / "s"))
    xs, ys, cells = map_cells(res, "extends", "solver.options.ucb_c", "success")
    assert (xs, ys) == (["a.toml", "b.toml"], ["5", "10"])
    # the same numbers as the grouping of both keys: (10, a) 1 of 3, (10, b) failed, no cell
    assert (cells[("10", "a.toml")]["count"], cells[("10", "a.toml")]["n"]) == (1, 3)
    assert cells[("10", "a.toml")]["ci_low"] == pytest.approx(wilson_interval(1, 3)[0])
    assert ("10", "b.toml") not in cells
    _, _, means = map_cells(res, "extends", "solver.options.ucb_c", "discounted_return")
    assert means[("5", "b.toml")]["mean"] == 3.5 and means[("5", "b.toml")]["n"] == 2
    # any per-episode measure: a function of the typed row
    _, _, long = map_cells(res, "extends", "solver.options.ucb_c", lambda r: r["steps"] > 3)
    assert (long[("10", "a.toml")]["count"], long[("10", "a.toml")]["n"]) == (2, 3)
    path = measure_map(
        res, "extends", "solver.options.ucb_c", tmp_path / "m.png", measures=("success", "steps")
    )
    assert path.read_bytes()[:8] == PNG
    assert measure_map(res, "extends", "no.such.key", tmp_path / "n.png") is None


def test_an_archive_names_each_problem_file_once(tmp_path):
    # An archive keeps each distinct problem file once, under problems/, and sweep.json says
    # which one each combination ran: the reader follows it.
    root = make_sweep(tmp_path / "s", parts=True)
    spec = json.loads((root / "sweep.json").read_text())
    (root / "problems").mkdir()
    shared = root / "problems" / "abc.toml"
    shared.write_text(tomli_w.dumps({"problem": {"name": "shared"}}))
    for c in spec["combinations"]:
        c["problem"] = "problems/abc.toml"
        (root / c["folder"] / "problem.toml").unlink()
    (root / "sweep.json").write_text(json.dumps(spec))
    res = SweepResults.load(root)
    assert res.problem_file("0001", "p2") == shared
    assert res.problem("0001", "p2")["problem"]["name"] == "shared"
    assert res.problem("0001", "p2") is res.problem("0002", "p1")  # one file, read once
    # a combination whose folder is gone (an archive keeps only what is not empty)
    for c in spec["combinations"]:
        if not any((root / c["folder"]).iterdir()):
            (root / c["folder"]).rmdir()
    assert SweepResults.load(root).problem("0003", "p1")["problem"]["name"] == "shared"


def test_parts_layout(tmp_path):
    root = make_sweep(tmp_path / "s", parts=True)
    res = SweepResults.load(root)
    assert res.has_parts and res.grid_keys == ["solver.options.ucb_c", "extends"]
    assert res.combination_folder("0001", "p2") == root / "runs" / "p2" / "0001"
    assert res.problem("0001", "p2")["problem"]["name"] == "p2-0001"
    assert res.problem_of(res.done[-1])["problem"]["name"] == "p2-0002"
    tables = summary_tables(res)
    assert [(p, k) for p, k, _ in tables] == [
        ("p1", ("solver.options.ucb_c",)),
        ("p1", ("extends",)),
        ("p1", ("solver.options.ucb_c", "extends")),
        ("p2", ("solver.options.ucb_c",)),
        ("p2", ("extends",)),
        ("p2", ("solver.options.ucb_c", "extends")),
        (None, ("part",)),
    ]
    g = _group(tables, "p2", ("solver.options.ucb_c",), "solver.options.ucb_c=5")
    assert (g["n"], g["successes"]) == (4, 3)
    g = _group(tables, None, ("part",), "part=p1")
    assert (g["n"], g["successes"], g["failed"]) == (7, 4, 1)
    report = plot_sweep(root, tmp_path / "fig", hook=PluginManager(load_entry_points=False).hook)
    assert (tmp_path / "fig" / "p1__by_extends.png").exists()
    assert (tmp_path / "fig" / "by_part.png").exists() and len(report.files) == 11
    assert (tmp_path / "fig" / "p2__map_solver.options.ucb_c__extends.png").exists()
    # The folder sweep.json lists comes first; without the listing, runs/<part>/<id>/.
    spec = json.loads((root / "sweep.json").read_text())
    (root / "moved").mkdir()
    (root / "moved" / "problem.toml").write_text(tomli_w.dumps({"problem": {"name": "moved"}}))
    spec["combinations"][0]["folder"] = "moved"
    (root / "sweep.json").write_text(json.dumps(spec))
    assert SweepResults.load(root).problem("0000", "p1")["problem"]["name"] == "moved"
    del spec["combinations"]
    (root / "sweep.json").write_text(json.dumps(spec))
    assert SweepResults.load(root).problem("0003", "p1")["problem"]["name"] == "p1-0003"
    (root / "results.csv").unlink()
    with pytest.raises(SweepFolderError, match="pyoppt sweep --experiment /x/exp.toml --out"):
        SweepResults.load(root)


def test_a_sweep_with_one_grid_point_gets_one_group(tmp_path):
    root = make_sweep(tmp_path / "s")
    with open(root / "results.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["combination"] == "0001"]
    with open(root / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    tables = summary_tables(SweepResults.load(root))
    assert len(tables) == 1 and tables[0][1] == ()
    g = tables[0][2][0]
    assert (g["group"], g["n"], g["successes"], g["mean_return"]) == ("all", 2, 2, 3.5)


# Plugins' figures --------------------------------------------------------------------------------
class Drawer:
    def __init__(self):
        self.seen = None

    @hookimpl
    def pyoppt_sweep_figures(self, results, out_dir):
        self.seen = (len(results.done), out_dir)
        path = out_dir / "mine.txt"
        path.write_text("x")
        return [path]


class NotMine:
    @hookimpl
    def pyoppt_sweep_figures(self, results, out_dir):
        return None


class Broken:
    @hookimpl
    def pyoppt_sweep_figures(self, results, out_dir):
        raise RuntimeError("no ink")


def test_plugins_add_figures_and_a_broken_one_is_reported(tmp_path):
    root = make_sweep(tmp_path / "s")
    manager = PluginManager(load_entry_points=False)
    drawer = Drawer()
    for plugin in (drawer, Broken(), NotMine()):
        manager.register_module(plugin)
    report = plot_sweep(root, tmp_path / "out", hook=manager.hook)
    assert isinstance(report, PlotReport)
    assert drawer.seen == (7, tmp_path / "out")
    assert tmp_path / "out" / "mine.txt" in report.files
    assert len(report.errors) == 1 and "RuntimeError: no ink" in report.errors[0]


# The command -----------------------------------------------------------------------------------
def test_cli_plot_lists_files(tmp_path, capsys):
    root = make_sweep(tmp_path / "s")
    assert main(["plot", str(root), "--out", str(tmp_path / "f")]) == 0
    out = capsys.readouterr().out
    assert str(tmp_path / "f" / "summary.csv") in out and "by_extends.png" in out


def test_cli_errors_exit_2_without_traceback(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "nothing")]) == 2
    err = capsys.readouterr().err
    assert "no sweep folder" in err and "Traceback" not in err

    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    (unfinished / "sweep.json").write_text(
        json.dumps(
            {"file": "/x/fake.toml", "grid": GRID, "seeds": 2, "base_seed": 1, "sets": ["a=1"]}
        )
    )
    assert main(["plot", str(unfinished)]) == 2
    err = capsys.readouterr().err
    assert "has no results.csv" in err and "Traceback" not in err
    assert (
        "pyoppt sweep /x/fake.toml --grid solver.options.ucb_c=5,10 --grid "
        "extends=a.toml,b.toml --seeds 2 --seed 1 --set a=1 --out"
    ) in err

    failed = make_sweep(tmp_path / "failed")
    with open(failed / "results.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["status"] == "failed"]
    with open(failed / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    assert main(["plot", str(failed)]) == 2
    err = capsys.readouterr().err
    assert "no finished episodes" in err and "first error: boom" in err
    assert "Traceback" not in err and not (failed / "figures").exists()

    good = make_sweep(tmp_path / "good")
    (tmp_path / "a_file").write_text("")
    assert main(["plot", str(good), "--out", str(tmp_path / "a_file")]) == 2
    err = capsys.readouterr().err
    assert "cannot write the figures into" in err and "Traceback" not in err

    with pytest.raises(SweepFolderError, match="is not a sweep folder"):
        plot_sweep(tmp_path)  # a folder with neither results.csv, sweep.json nor runs/
