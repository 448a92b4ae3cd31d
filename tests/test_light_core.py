"""The core without its extras: with matplotlib, pybullet, trimesh, fcl, ray (and Pillow) unable
to import, the core commands work and never touch them, and each command that needs an extra
says which one to install, in one line, with exit status 2.

Each command runs in a subprocess whose first act is a meta-path blocker: importing a blocked
module fails as if it were not installed, and every attempt is recorded. At exit the process
writes the attempts and the blocked modules in ``sys.modules`` to a JSON file.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RS = ROOT / "problems" / "rocksample_7_8.toml"
FAST = ["--set", "problem.steps=3", "--set", "solver.options.episodes=100", "--quiet"]
BLOCKED = ("matplotlib", "pybullet", "trimesh", "fcl", "ray", "PIL")

PRELUDE = textwrap.dedent("""
    import atexit, json, os, sys

    BLOCKED = tuple(os.environ["LIGHT_CORE_BLOCKED"].split(","))
    tried = []

    class Blocker:
        def find_spec(self, name, path=None, target=None):
            if name.partition(".")[0] in BLOCKED:
                tried.append(name)
                raise ModuleNotFoundError(f"No module named {name!r}", name=name)
            return None

    sys.meta_path.insert(0, Blocker())

    def report():
        loaded = sorted(m for m in sys.modules if m.partition(".")[0] in BLOCKED)
        with open(os.environ["LIGHT_CORE_REPORT"], "w") as f:
            json.dump({"tried": tried, "loaded": loaded}, f)

    atexit.register(report)
    sys.argv = ["pyoppt", *sys.argv[1:]]
    from pyoppt.console import main
    sys.exit(main())
""")


def core_only(
    tmp_path: Path,
    *args: str,
    pythonpath: str | None = None,
    blocked: tuple[str, ...] = BLOCKED,
    code: str = PRELUDE,
):
    """Run ``pyoppt ARGS`` with the ``blocked`` modules unable to import; the completed
    process and the report."""
    report = tmp_path / "imports.json"
    env = dict(os.environ, LIGHT_CORE_REPORT=str(report), LIGHT_CORE_BLOCKED=",".join(blocked))
    env.pop("COLUMNS", None)
    if pythonpath:
        env["PYTHONPATH"] = os.pathsep.join(p for p in (pythonpath, env.get("PYTHONPATH")) if p)
    r = subprocess.run(
        [sys.executable, "-c", code, *args],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=300,
    )
    return r, json.loads(report.read_text())


def test_the_blocker_blocks(tmp_path):
    r, imports = core_only(
        tmp_path, code=PRELUDE.replace("from pyoppt.console import main", "import matplotlib")
    )
    assert r.returncode != 0 and "No module named 'matplotlib'" in r.stderr
    assert imports == {"tried": ["matplotlib"], "loaded": []}


@pytest.mark.parametrize(
    "args",
    [
        ["--help"],
        ["plugins"],
        ["plugins", "--json"],
        ["plugins", "--schema", "abt"],
        ["check", str(RS)],
        ["run", str(RS), "--runs", "1", "--out", "run", *FAST],
    ],
    ids=["help", "plugins", "plugins-json", "plugins-schema", "check", "run"],
)
def test_core_commands_work_and_never_import_an_extra(tmp_path, args):
    r, imports = core_only(tmp_path, *args)
    assert r.returncode == 0, r.stderr
    assert imports == {"tried": [], "loaded": []}
    if args[0] == "run":
        assert (tmp_path / "run" / "episodes.jsonl").is_file()
        assert "mean discounted return" in r.stdout


@pytest.fixture
def world_problem(tmp_path) -> Path:
    """RockSample with a [world] table: it needs the world extra, whatever its plugins."""
    path = tmp_path / "rs_world.toml"
    path.write_text(RS.read_text() + "\n[world.bodies.table]\nbox = [0.4, 0.4, 0.37]\n")
    return path


@pytest.fixture
def run_dir(tmp_path) -> Path:
    """A recorded run with particles (made with the core alone)."""
    r, _ = core_only(
        tmp_path,
        "run",
        str(RS),
        "--runs",
        "1",
        "--out",
        "recorded",
        "--set",
        "output.save_particles=true",
        *FAST,
    )
    assert r.returncode == 0, r.stderr
    return tmp_path / "recorded"


LAB = 'pip install "pyoppt[lab]"'
WORLD = 'pip install "pyoppt[world]"'


@pytest.mark.parametrize(
    "case",
    [
        "plot",
        "playback",
        "check-world",
        "run-world",
        "sweep-world",
        "experiment-world",
        "sweep-ray",
    ],
)
def test_a_command_that_needs_a_missing_extra_names_it(tmp_path, case, request):
    if case == "plot":
        (tmp_path / "sweep").mkdir()
        args, line = ["plot", "sweep"], f"error: pyoppt plot needs matplotlib: {LAB}"
    elif case == "playback":
        run = request.getfixturevalue("run_dir")
        args = ["playback", str(run), "--gif", "episode.gif"]
        line = f"error: pyoppt playback needs matplotlib: {LAB}"
    elif case == "sweep-ray":
        args = ["sweep", str(RS), "--out", "sw", "--backend", "ray"]
        line = (
            "error: the ray backend needs Ray, an optional extra: "
            "pip install 'pyoppt[ray]'"
        )  # the backend's own message
    else:
        world = request.getfixturevalue("world_problem")
        (tmp_path / "experiment.toml").write_text(
            f'[experiment]\nname = "x"\n[[part]]\nname = "a"\nfile = "{world.name}"\n'
            '[part.grid]\n"problem.seed" = [1, 2]\n'
        )
        args = {
            "check-world": ["check", str(world)],
            "run-world": ["run", str(world), "--runs", "1", "--out", "run", *FAST],
            "sweep-world": ["sweep", str(world), "--out", "sw"],
            "experiment-world": ["sweep", "--experiment", "experiment.toml", "--out", "sw"],
        }[case]
        line = f"error: {world} needs pybullet for its [world] table: {WORLD}"
    r, imports = core_only(tmp_path, *args)
    assert (r.returncode, r.stderr) == (2, line + "\n")
    assert imports["loaded"] == []
    assert not (tmp_path / "sw").exists() and not (tmp_path / "episode.gif").exists()


def test_a_missing_extra_deeper_down_is_one_line_too(tmp_path):
    # playback of a run with a [world] table: the world is made inside the playback
    pytest.importorskip("matplotlib")
    r, _ = core_only(
        tmp_path,
        "run",
        str(RS),
        "--runs",
        "1",
        "--out",
        "recorded",
        "--set",
        "output.save_particles=true",
        *FAST,
    )
    assert r.returncode == 0, r.stderr
    problem = tmp_path / "recorded" / "problem.toml"
    problem.write_text(problem.read_text() + "\n[world.bodies.table]\nbox = [0.4, 0.4, 0.37]\n")
    r, _ = core_only(
        tmp_path,
        "playback",
        str(problem.parent),
        "--gif",
        "x.gif",
        "--quiet",
        blocked=("pybullet",),
    )  # matplotlib can import, pybullet cannot
    assert (r.returncode, r.stderr) == (2, f"error: pyoppt playback needs pybullet: {WORLD}\n")


def fake_plugin(tmp_path: Path) -> Path:
    """A plugin distribution whose module imports matplotlib at import time."""
    site = tmp_path / "site"
    info = site / "needs_lab_plugin-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: needs-lab-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[pyoppt]\nneeds_lab = needs_lab_plugin\n")
    (site / "needs_lab_plugin.py").write_text("import matplotlib.figure\n")
    return site


def test_a_plugin_that_needs_a_missing_extra_does_not_hide_the_others(tmp_path):
    site = fake_plugin(tmp_path)
    r, imports = core_only(tmp_path, "plugins", pythonpath=str(site))
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert "abt" in out and "rocksample_transition" in out  # the others are listed
    lines = out[out.index("failed to load: ") :].splitlines()
    at = lines.index("  needs_lab = needs_lab_plugin (needs-lab-plugin)")
    why = []  # its wrapped error, indented under it
    for line in lines[at + 1 :]:
        if not line.startswith("      "):
            break
        why.append(line)
    flat = " ".join(" ".join(why).split())
    assert "ModuleNotFoundError: No module named 'matplotlib'" in flat
    assert 'pip install "pyoppt[lab]"' in flat
    assert imports["loaded"] == [] and "matplotlib" in imports["tried"]

    r, _ = core_only(tmp_path, "plugins", "--json", pythonpath=str(site))
    listing = json.loads(r.stdout)
    assert any(c["name"] == "abt" for c in listing["components"])
    assert {
        "entry_point": "needs_lab = needs_lab_plugin",
        "package": "needs-lab-plugin",
        "error": "ModuleNotFoundError: No module named 'matplotlib'",
        "names": [],
    } in listing["failures"]


def test_the_movo_plugin_registers_without_its_extras(tmp_path):
    import importlib.metadata as md

    try:
        md.version("pyoppt-movo")
    except md.PackageNotFoundError:
        pytest.skip("pyoppt-movo is not installed")
    r, imports = core_only(tmp_path, "plugins", "--json")
    listing = json.loads(r.stdout)
    assert listing["failures"] == []
    assert {"movo_wall", "movo_sensors", "movo_markov_chain"} <= {
        c["name"] for c in listing["components"]
    }
    assert imports["loaded"] == []


# The library says which extra too -------------------------------------------------------------
def test_make_world_names_the_world_extra(monkeypatch, world_problem):
    from pyoppt.contracts.registry import default_manager
    from pyoppt.problem.build import make_world
    from pyoppt.problem.config import load_problem

    loaded = load_problem(world_problem, registry=default_manager().registry)
    monkeypatch.setitem(sys.modules, "pybullet", None)
    with pytest.raises(
        ModuleNotFoundError, match=r'needs pybullet: pip install "pyoppt\[world\]"'
    ) as info:
        make_world(loaded)
    assert info.value.name == "pybullet"


def test_figures_name_the_lab_extra(monkeypatch):
    from pyoppt.lab.plots import new_figure, plot_sweep

    monkeypatch.setitem(sys.modules, "matplotlib", None)
    for call in (lambda: new_figure(1, 1), lambda: plot_sweep("no-such-folder")):
        with pytest.raises(ModuleNotFoundError, match=r'pip install "pyoppt\[lab\]"'):
            call()
