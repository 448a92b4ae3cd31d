"""The study's experiment files: what they run covers what the issue asks, and they are the
sweeps their archives hold, so the same command resumes an archive restored from them."""

from __future__ import annotations

import json

import pytest
from wall_helpers import ROOT, STUDY

EXPERIMENTS = STUDY / "experiments"


@pytest.mark.parametrize(
    "experiment,archive",
    [
        ("wall_behaviour", "fourth_sweep"),
        ("wall_cost", "wall_cost"),
        ("fixed_budget", "fixed_budget"),
        ("cpu_budget", "cpu_budget"),
        ("wait_cost", "wait_cost"),
    ],
)
def test_the_experiment_files_are_the_sweeps_of_their_archives(experiment, archive, monkeypatch):
    # Sweeps keep paths relative to the folder they were started in, the repository's root;
    # the experiment files moved, the problem files they name did not.
    from pyoppt.lab.experiments import load_experiment
    from pyoppt.lab.sweep import portable

    monkeypatch.chdir(ROOT)
    study = load_experiment(EXPERIMENTS / f"{experiment}.toml")
    about = json.loads((STUDY / "data" / archive / "sweep.json").read_text())
    assert portable(json.loads(json.dumps(study.spec())), ROOT) == about["spec"]
    assert about["experiment"]["file"] == f"studies/wall_behaviour/experiments/{experiment}.toml"
    assert (ROOT / about["experiment"]["file"]).is_file()


def test_the_wall_study_covers_every_cell_as_the_issue_asks():
    # Issue 4: every start cell, both objects, at least 10 episodes; the three key cells at
    # least 30 per object; the two ablations at the key cells with the tube, 30 each.
    from pyoppt.lab.experiments import load_experiment
    from pyoppt_movo import markov_chain as mc

    study = load_experiment(EXPERIMENTS / "wall_behaviour.toml")
    episodes: dict[tuple, int] = {}
    seeds: dict[tuple, list[int]] = {}
    for part in study.parts:
        runs = int(next(s.split("=")[1] for s in part.sets if s.startswith("problem.runs=")))
        for c in part.combinations():
            values = dict(c.values)
            x, y = json.loads(values["planning.initial_belief.options.object_xy"])
            p = float(values.get("model.grasp_probability", 0.8))
            key = (
                part.file.rsplit("/", 1)[-1],
                tuple(s for s in part.sets if not s.startswith("problem.runs")),
                p,
                mc.cell_of(x, y),
            )
            episodes[key] = episodes.get(key, 0) + runs
            seeds.setdefault(key, []).append(c.seed)
    # no two parts run the same seed at the same start cell: the episodes would repeat
    assert all(len(set(v)) == len(v) for v in seeds.values())
    main = {k[2:]: n for k, n in episodes.items() if k[:2] == ("movo_2arm.toml", ())}
    cells = {(r, c) for r in range(mc.N) for c in range(mc.N)}
    for p in (0.8, 0.5):
        assert {cell for q, cell in main if q == p} == cells
        assert min(n for (q, _), n in main.items() if q == p) >= 10
    key_cells = {mc.cell_of(0.90, y) for y in (0.06, -0.10, -0.26)}
    assert key_cells == {(2, 4), (2, 2), (2, 0)}
    assert all(main[(p, cell)] >= 30 for p in (0.8, 0.5) for cell in key_cells)
    for ablation in ("movo_2arm_nowall.toml", "movo_2arm_distance.toml"):
        counts = {k[3]: n for k, n in episodes.items() if k[0] == ablation and k[2] == 0.8}
        assert set(counts) == key_cells and min(counts.values()) >= 30
        assert counts[(2, 4)] == main[(0.8, (2, 4))] == 90  # claim 5: the edge, 90 each
    # claim 3: the centre column with the tube, 170 episodes for the pushes into column 3
    assert sum(n for (q, (_, col)), n in main.items() if q == 0.8 and col == 2) == 170
