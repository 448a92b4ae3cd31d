"""Problem files: the bad-file corpus (every message located) and the good paths."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest
from conftest import GridBelief, GridObservation, GridTransition, NoisyObservation, TagDistance

from pyoppt.contracts.errors import ProblemFileError
from pyoppt.problem.config import (
    LoadedProblem,
    component_options_schema,
    key_lines,
    load_problem,
    problem_schema,
)

BAD = Path(__file__).parent / "bad_problems"
EXPECTED = tomllib.loads((BAD / "expected.toml").read_text())

BASE = """\
[problem]
name = "grid"
discount = 0.95
steps = 50

[solver.options]
episodes = 100

[model]
map = "5_5"

[planning.transition]
plugin = "grid_transition"
options = { noise = 0.1, start = [2, 3] }

[planning.observation]
plugin = "grid_observation"
[planning.observation.options]
half_efficiency_distance = 5.0

[planning.reward]
plugin = "grid_reward"
[planning.terminal]
plugin = "grid_terminal"
[planning.initial_belief]
plugin = "grid_belief"
"""


def write(dir: Path, name: str, text: str) -> Path:
    path = dir / name
    path.write_text(text)
    return path


@pytest.fixture
def base(tmp_path: Path) -> Path:
    return write(tmp_path, "base.toml", BASE)


def child(tmp_path: Path, text: str) -> Path:
    return write(tmp_path, "child.toml", 'extends = "base.toml"\n' + text)


# ------------------------------------------------------------------ the corpus of bad files


@pytest.mark.parametrize("case", sorted(EXPECTED))
def test_bad_problem(case, registry, monkeypatch):
    spec = EXPECTED[case]
    monkeypatch.chdir(BAD)  # so the messages name files as a user in this directory sees them
    with pytest.raises(ProblemFileError) as info:
        load_problem(spec.get("file", f"{case}.toml"), spec.get("set", []), registry)
    rendered = [str(p) for p in info.value.problems]
    for fragment in spec["expect"]:
        assert any(fragment in line for line in rendered), f"{fragment!r} not in {rendered}"
    assert len(rendered) == spec["count"], rendered
    assert str(info.value).startswith(f"{spec['count']} problem")


def test_every_bad_file_is_a_case():
    used = {EXPECTED[c].get("file", f"{c}.toml") for c in EXPECTED} | {"extends_cycle_b.toml"}
    files = {p.name for p in BAD.glob("*.toml") if not p.name.startswith("_")} - {"expected.toml"}
    assert files <= used


def test_missing_main_file(tmp_path, registry):
    with pytest.raises(ProblemFileError) as info:
        load_problem(tmp_path / "nope.toml", registry=registry)
    (p,) = info.value.problems
    assert p.message == f"no such file: {tmp_path / 'nope.toml'}"


def test_problems_carry_where_and_key(registry, monkeypatch):
    monkeypatch.chdir(BAD)
    with pytest.raises(ProblemFileError) as info:
        load_problem("discount_range.toml", registry=registry)
    (p,) = info.value.problems
    assert (p.where, p.key) == ("discount_range.toml:4", "problem.discount")


# ------------------------------------------------------------------ good paths


def test_loads_base(base, registry):
    lp = load_problem(base, registry=registry)
    assert isinstance(lp, LoadedProblem)
    problem = lp.problem
    assert (problem.name, problem.steps, problem.runs, problem.seed) == ("grid", 50, 1, 0)
    assert lp.solver_class.name == "abt" and lp.solver_options.episodes == 100
    assert lp.classes["planning"]["transition"] is GridTransition
    assert "heuristic" not in lp.classes["planning"]
    assert lp.options["planning"]["transition"].start == (2, 3)
    assert lp.output.save_particles is False and lp.output.max_saved_particles == 200
    assert lp.world is None and lp.sources == [base]
    assert lp.data["solver"]["plugin"] == "abt"


def test_extends_overrides(base, tmp_path, registry):
    path = child(tmp_path, "[problem]\nsteps = 10\n[planning.transition.options]\nnoise = 0.2\n")
    lp = load_problem(path, registry=registry)
    assert lp.problem.steps == 10 and lp.problem.discount == 0.95
    opts = lp.options["planning"]["transition"]
    assert (opts.noise, opts.start) == (0.2, (2, 3))  # tables merge key by key
    assert lp.sources == [path, base]
    assert "extends" not in lp.data


def test_arrays_replace(base, tmp_path, registry):
    lp = load_problem(
        child(tmp_path, "[planning.transition.options]\nstart = [4, 4]\n"), registry=registry
    )
    assert lp.options["planning"]["transition"].start == (4, 4)


def test_extends_chain(base, tmp_path, registry):
    write(tmp_path, "middle.toml", 'extends = "base.toml"\n[problem]\nsteps = 7\nruns = 3\n')
    path = write(tmp_path, "top.toml", 'extends = "middle.toml"\n[problem]\nruns = 4\n')
    lp = load_problem(path, registry=registry)
    assert (lp.problem.steps, lp.problem.runs) == (7, 4)
    assert [p.name for p in lp.sources] == ["top.toml", "middle.toml", "base.toml"]


def test_a_childs_changes_replace_the_bases_whole(tmp_path):
    # Arrays are values: a child that lists one change has that change only (docs/problem_files.md)
    base_file = Path(__file__).resolve().parents[1] / "problems" / "rocksample_7_8_changes.toml"
    assert [c.step for c in load_problem(base_file).changes] == [3, 5, 9, 12, 18]
    child_file = tmp_path / "child.toml"
    child_file.write_text(
        f'extends = "{base_file.as_posix()}"\n[[changes]]\nstep = 20\n'
        "add_obstacles = [[6, 6, 6, 6]]\n"
    )
    assert [c.step for c in load_problem(child_file).changes] == [20]


def test_plugin_swap_drops_base_options(base, tmp_path, registry):
    # half_efficiency_distance belonged to grid_observation: noisy_observation must not see it.
    lp = load_problem(
        child(tmp_path, '[planning.observation]\nplugin = "noisy_observation"\n'), registry=registry
    )
    assert lp.classes["planning"]["observation"] is NoisyObservation
    assert lp.data["planning"]["observation"]["options"] == {}


def test_plugin_swap_with_options_keeps_only_the_childs(base, tmp_path, registry):
    path = child(
        tmp_path,
        '[planning.observation]\nplugin = "noisy_observation"\noptions = { sigma = 0.5 }\n',
    )
    lp = load_problem(path, registry=registry)
    assert lp.data["planning"]["observation"]["options"] == {"sigma": 0.5}


def test_same_plugin_keeps_base_options(base, tmp_path, registry):
    lp = load_problem(
        child(tmp_path, '[planning.observation]\nplugin = "grid_observation"\n'), registry=registry
    )
    assert lp.options["planning"]["observation"].half_efficiency_distance == 5.0


def test_model_merges_where_declared(base, tmp_path, registry):
    path = child(
        tmp_path,
        '[planning.initial_belief.options]\nmap = "own"\n'
        '[planning.observation]\nplugin = "noisy_observation"\n',
    )
    lp = load_problem(path, registry=registry)
    assert lp.model == {"map": "5_5"}
    assert lp.options["planning"]["transition"].map == "5_5"
    assert lp.options["planning"]["initial_belief"].map == "own"  # its own setting wins
    assert "map" not in lp.data["planning"]["observation"]["options"]  # noisy has no map
    assert "map" not in lp.data["planning"]["reward"]["options"]
    assert lp.data["execution"]["transition"]["options"]["map"] == "5_5"


def test_model_reaches_the_solver(base, tmp_path, registry):
    lp = load_problem(child(tmp_path, "[model]\nucb_c = 0.5\n"), registry=registry)
    assert lp.solver_options.ucb_c == 0.5


def test_execution_defaults_to_planning(base, registry):
    lp = load_problem(base, registry=registry)
    for kind in ("transition", "observation", "reward", "terminal", "initial_belief"):
        assert lp.classes["execution"][kind] is lp.classes["planning"][kind]
        assert lp.options["execution"][kind] == lp.options["planning"][kind]
        assert lp.data["execution"][kind] == lp.data["planning"][kind]
    assert "heuristic" not in lp.classes["execution"]


def test_execution_partial_options(base, tmp_path, registry):
    lp = load_problem(
        child(tmp_path, "[execution.transition.options]\nnoise = 0.3\n"), registry=registry
    )
    ex, plan = lp.options["execution"]["transition"], lp.options["planning"]["transition"]
    assert (ex.noise, ex.start, ex.map) == (0.3, (2, 3), "5_5")
    assert plan.noise == 0.1


def test_execution_other_plugin_starts_fresh(base, tmp_path, registry):
    path = child(tmp_path, '[execution.observation]\nplugin = "noisy_observation"\n')
    lp = load_problem(path, registry=registry)
    assert lp.classes["execution"]["observation"] is NoisyObservation
    assert lp.classes["planning"]["observation"] is GridObservation
    assert lp.data["execution"]["observation"]["options"] == {}


def test_heuristic_is_planning_only(base, tmp_path, registry):
    lp = load_problem(
        child(tmp_path, '[planning.heuristic]\nplugin = "grid_distance"\n'), registry=registry
    )
    assert "heuristic" in lp.classes["planning"] and "heuristic" not in lp.classes["execution"]


@pytest.mark.parametrize(
    "arg, key, value",
    [
        ("problem.steps=12", ("problem", "steps"), 12),
        ("problem.discount=0.5", ("problem", "discount"), 0.5),
        ('problem.name="a-b"', ("problem", "name"), "a-b"),
        ("problem.name=plain", ("problem", "name"), "plain"),
        (
            "planning.transition.options.start=[5,6]",
            ("planning", "transition", "options", "start"),
            [5, 6],
        ),
        ("output.save_particles=true", ("output", "save_particles"), True),
        ("solver.options.episodes = 7", ("solver", "options", "episodes"), 7),
    ],
)
def test_set_values(base, registry, arg, key, value):
    data = load_problem(base, [arg], registry).data
    for part in key:
        data = data[part]
    assert data == value


def test_set_bare_word_plugin_swaps(base, tmp_path, registry):
    path = child(
        tmp_path, '[planning.heuristic]\nplugin = "grid_distance"\noptions = { scale = 2.0 }\n'
    )
    lp = load_problem(path, ["planning.heuristic.plugin=tag_distance"], registry)
    assert lp.classes["planning"]["heuristic"] is TagDistance
    assert lp.data["planning"]["heuristic"]["options"] == {}


def test_set_extends_is_relative_to_the_main_file(base, tmp_path, registry):
    write(tmp_path, "other.toml", BASE.replace("steps = 50", "steps = 3"))
    path = child(tmp_path, "")
    lp = load_problem(path, ["extends=other.toml"], registry)
    assert lp.problem.steps == 3 and lp.sources[1].name == "other.toml"


def test_to_toml_round_trips(base, tmp_path, registry):
    path = child(
        tmp_path,
        "[execution.transition.options]\nnoise = 0.3\n"
        "[world.bodies.cup]\ncylinder = { radius = 0.03, height = 0.1 }\n",
    )
    lp = load_problem(path, ["problem.runs=3"], registry)
    text = lp.to_toml()
    assert text.startswith("# Resolved problem file") and "--set problem.runs=3" in text
    again = load_problem(write(tmp_path, "resolved.toml", text), registry=registry)
    assert again.data == lp.data
    assert again.options == lp.options
    assert again.world == {"bodies": {"cup": {"cylinder": {"radius": 0.03, "height": 0.1}}}}


def test_world_table_is_validated_with_lines(base, tmp_path, registry):
    path = child(tmp_path, "[world.bodies.cup]\ncylindr = { radius = 0.03, height = 0.1 }\n")
    with pytest.raises(ProblemFileError) as err:
        load_problem(path, registry=registry)
    text = str(err.value)
    assert "world.bodies.cup.cylindr" in text and f"{path.name}:" in text


def test_problem_defaults_are_written_out(base, registry):
    lp = load_problem(base, registry=registry)
    assert lp.data["problem"] == {
        "name": "grid",
        "description": "",
        "discount": 0.95,
        "steps": 50,
        "runs": 1,
        "seed": 0,
    }


# ------------------------------------------------------------------ line scanner and schema


def test_key_lines():
    text = '''\
top = 1
[a]
b.c = 2              # dotted key
"q.k" = 'x'
s = """
[not_a_table]
fake = 1
"""
arr = [
  1,
  { x = 2 },
]
inline = { p = 1, r = { s = 2 } }
[[items]]
n = 1
[[items]]
n = 2
'''
    lines = key_lines(text)
    assert lines[("top",)] == 1 and lines[("a",)] == 2
    assert lines[("a", "b", "c")] == 3 and lines[("a", "q.k")] == 4
    assert ("not_a_table",) not in lines and ("a", "fake") not in lines
    assert lines[("a", "arr")] == 9 and lines[("a", "arr", 1)] == 11
    assert lines[("a", "arr", 1, "x")] == 11
    assert lines[("a", "inline", "r", "s")] == 13
    assert lines[("items", 1, "n")] == 17


def test_schemas():
    schema = problem_schema()
    assert {"problem", "planning", "solver", "model", "output"} <= set(schema["properties"])
    assert "pyoppt plugins --schema" in schema["description"]
    assert "half_efficiency_distance" in component_options_schema(GridObservation)["properties"]
    assert component_options_schema(GridBelief)["properties"]["particles"]["minimum"] == 1


def test_key_lines_follow_sub_tables_of_arrays_of_tables():
    # One reader serves problem and experiment files: [part.grid] after the second [[part]]
    # belongs to that part.
    text = (
        '[experiment]\nname = "x"\n\n[[part]]\nname = "a"\n[part.grid]\n"k.x" = [1, 2]\n\n'
        '[[part]]\nname = "b"\n[part.grid]\ny = [3]\n[part.sub.deep]\nz = 1\n'
    )
    lines = key_lines(text)
    assert lines[("part", 0, "grid", "k.x")] == 7
    assert lines[("part", 1, "name")] == 10
    assert lines[("part", 1, "grid", "y", 0)] == 12
    assert lines[("part", 1, "sub", "deep", "z")] == 14
    assert ("part", "grid") not in lines


RS_CHANGES = """\
extends = "{base}"

[[changes]]
step = 3
add_obstacels = [[0, 4, 0, 4]]

[[changes]]
step = 5
kinds = ["transition", "observation"]
add_obstacles = [[1, 1, 1, 3]]
"""


def test_changes_are_checked_against_the_plugins_that_apply_them(tmp_path):
    root = Path(__file__).resolve().parents[1] / "problems"
    f = tmp_path / "changes.toml"
    f.write_text(RS_CHANGES.format(base=(root / "rocksample_7_8.toml").as_posix()))
    with pytest.raises(ProblemFileError) as exc:
        load_problem(f)
    text = str(exc.value)
    assert (
        f'{f}:5: changes[0].add_obstacels: unknown change key "add_obstacels"; did you '
        'mean "add_obstacles"?'
    ) in text
    assert (
        f"{f}:9: changes[1].kinds: planning observation plugin rocksample_observation "
        "cannot change at step 5: it declares no Change model with apply_change"
    ) in text


def test_a_problem_whose_plugins_cannot_change_says_so(base, tmp_path, registry):
    # the test plugins (conftest) declare no Change; the real ABT takes changes
    from pyoppt.solvers.abt import ABT

    registry.components["solver"]["abt"] = ABT
    f = child(tmp_path, "\n[[changes]]\nstep = 2\nbox = [0.9, -0.1]\n")
    with pytest.raises(
        ProblemFileError,
        match=r"child.toml:3: changes\[0\]: the model "
        r"changes at step 2, but none of its plugins supports changes",
    ):
        load_problem(f, registry=registry)


def test_the_changes_of_a_problem_file_are_resolved_in_step_order():
    root = Path(__file__).resolve().parents[1] / "problems"
    loaded = load_problem(root / "rocksample_7_8_changes.toml")
    assert [c.step for c in loaded.changes] == [3, 5, 9, 12, 18]
    first = loaded.changes[0]
    assert set(first.parts) == {
        ("planning", "transition"),
        ("planning", "reward"),
        ("planning", "heuristic"),
        ("execution", "transition"),
        ("execution", "reward"),
    }
    assert first.parts[("planning", "transition")].add_obstacles == [(0, 4, 0, 4)]


# Hardening: each class of bad input gives a located message, never a traceback or a hang ---
TAG = Path(__file__).resolve().parents[1] / "problems" / "tag.toml"


def _problems_of(path: Path, sets: tuple[str, ...] = ()) -> str:
    with pytest.raises(ProblemFileError) as exc:
        load_problem(path, list(sets))
    return str(exc.value)


def test_nesting_too_deep_for_the_parser_or_the_checks_is_refused(tmp_path):
    arrays = tmp_path / "arrays.toml"
    arrays.write_text("a = " + "[" * 600 + "]" * 600 + "\n")
    assert "nested too deeply (at most 64 levels)" in _problems_of(arrays)
    header = tmp_path / "header.toml"
    header.write_text("[" + ".".join(["x"] * 2000) + "]\n")
    assert "nested more than 64 levels deep" in _problems_of(header)


def test_extends_reads_only_regular_files_of_sensible_size(tmp_path):
    import os

    for target, says in (("/dev/zero", "is not a regular file"), ("a\0b", "expected a file name")):
        f = tmp_path / "ext.toml"
        f.write_text(f"extends = {json.dumps(target)}\n")
        assert says in _problems_of(f)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    f = tmp_path / "fifo.toml"
    f.write_text(f'extends = "{fifo}"\n')
    assert f"{fifo} is not a regular file" in _problems_of(f)  # and no hang
    big = tmp_path / "big.toml"
    big.write_text("# " + "x" * (1 << 20) + "\n")
    assert "a problem file is at most 1,048,576" in _problems_of(big)


def test_a_byte_order_mark_is_no_mistake(tmp_path):
    f = tmp_path / "bom.toml"
    f.write_bytes(b"\xef\xbb\xbf" + TAG.read_bytes())
    assert load_problem(f).problem.name == "tag"


@pytest.mark.parametrize("name", ["a/b", "../..", "/abs", "a\0b", "a\nb", "x" * 300, ""])
def test_a_problem_name_is_a_safe_folder_name(name):
    text = _problems_of(TAG, (f"problem.name={json.dumps(name)}",))
    assert "a problem name is 1 to 100 letters, digits" in text


@pytest.mark.parametrize(
    "setting, says",
    [
        ('solver.options.ucb_c="10.0"', "Input should be a valid number"),
        ("solver.options.episodes=true", "Input should be a valid integer"),
        ("solver.options.planning_time=inf", "Input should be a finite number"),
        ("solver.options.planning_time=1e9", "less than or equal to 3600"),
        ("solver.options.min_particles=1000000000", "less than or equal to 10000000"),
        ("planning.transition.options.stay_probability=nan", "Input should be a finite number"),
    ],
)
def test_component_options_are_typed_strictly_finite_and_bounded(setting, says):
    assert says in _problems_of(TAG, (setting,))


def test_an_int_still_serves_for_a_float_and_an_array_for_a_tuple():
    loaded = load_problem(TAG, ["solver.options.ucb_c=10", "solver.options.planning_time=2"])
    assert loaded.solver_options.ucb_c == 10.0
    rs = load_problem(
        Path(__file__).resolve().parents[1] / "problems" / "rocksample_7_8_changes.toml"
    )
    assert rs.changes[0].parts[("planning", "transition")].add_obstacles == [(0, 4, 0, 4)]


def test_plugins_of_different_problems_are_refused_before_they_run(tmp_path):
    # The RockSample heuristic in Tag passed `pyoppt check` and ran to garbage.
    from pyoppt.problem.build import build

    f = tmp_path / "mixed.toml"
    f.write_text(
        f'extends = "{TAG.as_posix()}"\n\n[model]\nmap = "7_8"\n\n'
        '[planning.heuristic]\nplugin = "rocksample_mdp"\n'
    )
    with pytest.raises(
        ProblemFileError,
        match=r"planning.heuristic.plugin: heuristic plugin "
        r"rocksample_mdp reads states \(x, y, rocks\), but the transition "
        r"tag_transition makes states \(robot, opponent, tagged\)",
    ):
        build(load_problem(f))


def test_small_things_in_messages(tmp_path):
    # the separator before the list when nothing is close; a long name shortened
    text = _problems_of(TAG, ("planning.transition.plugin=os:system",))
    assert 'no transition plugin "os:system"; installed: ' in text
    text = _problems_of(TAG, ("planning.transition.plugin=" + "x" * 10_000,))
    assert max(len(line) for line in text.splitlines()) < 400


def test_a_bad_grid_value_is_labelled_with_its_grid():
    from pyoppt.lab.sweep import Part, check_parts

    part = Part("p", str(TAG), [("solver.options.ucb_c", ["abc", "5"])], 1, 1, [])
    with pytest.raises(ProblemFileError) as exc:
        check_parts([part])
    assert (
        "--grid solver.options.ucb_c=abc: solver.options.ucb_c: Input should be a valid "
        "number" in str(exc.value)
    )


def test_world_bodies_are_finite_and_of_sensible_size(tmp_path):
    movo = Path(__file__).resolve().parents[1] / "problems" / "movo_2arm.toml"
    f = tmp_path / "bodies.toml"
    f.write_text(
        f'extends = "{movo.as_posix()}"\n[world.bodies.table]\nbox = [-1, 0, 1e308]\n'
        "position = [nan, inf, -inf]\n"
    )
    text = _problems_of(f)
    assert "world.bodies.table.box[0]: Input should be greater than 0; given -1" in text
    assert "world.bodies.table.box[2]: Input should be less than or equal to 1000" in text
    for i, v in enumerate(("nan", "inf", "-inf")):
        assert (
            f"world.bodies.table.position[{i}]: Input should be a finite number; given {v}" in text
        )
