"""``pyoppt playback``: replay a recorded episode as pictures, from the records alone.

A run folder (``pyoppt run ... --out DIR``) holds the resolved ``problem.toml`` and
``steps.jsonl``. Playback reads both and draws one frame per recorded step of one episode:

- left, the scene: the problem's pybullet world (``[world]``) put in the step's true state
  (``state``, the state the action was taken in) and rendered with pybullet's software
  renderer; a blank panel saying so when the problem has no world;
- right, the belief the step was planned from (``particles``, written when
  ``output.save_particles = true``);
- above, the episode, step, action name (from the model's action space), reward, and the
  root actions the planner weighed most (``solver.action_values``: value and visits).

A step at which the model changed (``[[changes]]``) carries ``changes`` in its record; a view
whose ``scene`` or ``draw_belief`` takes a ``changes`` keyword receives, for each frame, the
changes applied so far in the episode (the ``applied`` payloads of that step's record and the
earlier ones, in order), so that it can show them.

Nothing is planned or simulated again. The problem-specific drawing comes from the
``pyoppt_playback_view`` hook (:mod:`pyoppt.contracts.hookspecs`), which returns a
:class:`PlaybackView`; :class:`GenericView` is used when no plugin answers.

Frames are written as one GIF or as one PNG per step (``step_000.png``, ...).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

#: Keyword arguments of :meth:`pyoppt.world.World.render` used when a view sets no ``camera``.
DEFAULT_CAMERA: dict = {}


class PlaybackError(Exception):
    """A user mistake: no run folder, an episode not recorded, records without particles."""


@runtime_checkable
class PlaybackView(Protocol):
    """What a plugin's ``pyoppt_playback_view`` hook returns: the problem-specific drawing.

    A view may also have an attribute ``camera``: a dict of keyword arguments for
    :meth:`pyoppt.world.World.render` (``target``, ``distance``, ``yaw``, ``pitch``) that shows
    its scene well; without it the renderer's defaults are used.
    """

    def scene(self, world: Any, state: Sequence[float]) -> None:
        """Put the world's bodies in the configuration of ``state`` (a recorded true state,
        a list of numbers). Playback renders the world afterwards. Called only when the
        problem has a ``[world]``. A view may take a keyword ``changes``: the model changes
        applied so far in the episode, a list of payloads (the module docstring)."""

    def draw_belief(
        self, ax: Any, particles: np.ndarray, state: Sequence[float], record: dict
    ) -> None:
        """Draw the belief on the matplotlib ``Axes`` ``ax``: ``particles`` is the step's
        ``(N, d)`` float array of saved particles (``N`` may be 0), ``state`` the true state
        before the step and ``record`` the whole ``steps.jsonl`` line. Playback has already
        titled the panel with the number of particles."""


class GenericView:
    """The view used when no plugin answers: the world rendered as loaded (no posing), and a
    scatter of the particles' first two state dimensions, marker area growing with the number
    of particles at a point, the true state marked with a red cross."""

    def __init__(self, state_names: Sequence[str] = ()) -> None:
        self.state_names = tuple(state_names)

    def scene(self, world: Any, state: Sequence[float]) -> None:
        return None

    def draw_belief(
        self, ax: Any, particles: np.ndarray, state: Sequence[float], record: dict
    ) -> None:
        p = np.asarray(particles, float).reshape(len(particles), -1)
        two = p.shape[1] >= 2
        xy = (
            p[:, :2]
            if two
            else np.column_stack([p[:, 0] if p.shape[1] else np.zeros(len(p)), np.zeros(len(p))])
        )
        if len(xy):
            pts, counts = np.unique(xy, axis=0, return_counts=True)
            ax.scatter(
                pts[:, 0],
                pts[:, 1],
                s=12 * np.sqrt(counts),
                alpha=0.6,
                color="tab:blue",
                gid="particles",
                label="particles",
            )
        s = list(state) + [0.0, 0.0]
        ax.scatter(
            [s[0]],
            [s[1] if two else 0.0],
            marker="x",
            s=60,
            color="red",
            gid="true_state",
            label="true state",
        )
        names = self.state_names + ("", "")
        ax.set_xlabel(names[0] or "state[0]")
        ax.set_ylabel((names[1] or "state[1]") if two else "")
        ax.legend(loc="best", fontsize=0.7 * ax.xaxis.label.get_size())


@dataclass
class Run:
    """A run folder's resolved problem and step records."""

    path: Path
    loaded: Any  # pyoppt.problem.config.LoadedProblem
    steps: list[dict]

    @property
    def episodes(self) -> list[int]:
        return sorted({s["episode"] for s in self.steps})

    def episode(self, episode: int) -> list[dict]:
        """The steps of one episode, in order; a PlaybackError naming the recorded episodes
        when it is not there."""
        steps = sorted((s for s in self.steps if s["episode"] == episode), key=lambda s: s["step"])
        if not steps:
            have = ", ".join(map(str, self.episodes)) or "none"
            raise PlaybackError(
                f"episode {episode} is not in the records of {self.path}; recorded episodes: {have}"
            )
        return steps


def load_run(run_dir: str | Path, registry: Any = None) -> Run:
    """Read ``problem.toml`` (validated with :func:`pyoppt.problem.config.load_problem`, so a plugin
    missing now is reported as in ``pyoppt check``) and ``steps.jsonl`` of a run folder."""
    from pyoppt.problem.config import load_problem
    from pyoppt.running.recording import read_jsonl

    path = Path(run_dir)
    if not path.is_dir():
        raise PlaybackError(f"no such run folder: {path}")
    if not (path / "steps.jsonl").is_file():
        raise PlaybackError(
            f"{path} is not a run folder: it has no steps.jsonl "
            "(made by `pyoppt run FILE --out DIR`)"
        )
    problem = run_problem_file(path)
    if problem is None:
        raise PlaybackError(f"{path} is not a run folder: it has no problem.toml")
    loaded = load_problem(problem, registry=registry)
    return Run(path, loaded, read_jsonl(path / "steps.jsonl"))


def run_problem_file(path: Path) -> Path | None:
    """A run folder's resolved problem file: its ``problem.toml``, else, for a combination of a
    sweep archive (which keeps each distinct problem file once), the file the archive's
    ``sweep.json`` names for it; None when there is neither."""
    if (path / "problem.toml").is_file():
        return path / "problem.toml"
    path = path.resolve()
    for root in path.parents[:3]:  # runs/<id>/ or runs/<part>/<id>/ of a sweep folder
        try:
            about = json.loads((root / "sweep.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        folder = path.relative_to(root).as_posix()
        for c in about.get("combinations") or [] if isinstance(about, dict) else []:
            if (
                isinstance(c, dict)
                and c.get("folder") == folder
                and isinstance(c.get("problem"), str)
                and (root / c["problem"]).is_file()
            ):
                return root / c["problem"]
    return None


def _num(x: Any) -> str:
    """A value as shown in frames: up to 4 significant digits."""
    try:
        return f"{float(x):.4g}"
    except (TypeError, ValueError):
        return str(x)


_SEP = "   "  # between the entries of the top actions' line


def _wrap(entries: list[str], chars: int) -> list[str]:
    """Entries joined into lines of at most ``chars`` characters, never splitting one."""
    lines: list[str] = []
    for e in entries:
        if lines and len(lines[-1]) + len(_SEP) + len(e) <= chars:
            lines[-1] += _SEP + e
        else:
            lines.append(e)
    return lines or [""]


def top_actions(record: dict, k: int = 5) -> list[dict]:
    """The first ``k`` entries of the record's ``solver.action_values`` (ranked by value)."""
    return list((record.get("solver") or {}).get("action_values") or [])[:k]


def frame_text(record: dict, action_name: str, top: int = 5) -> tuple[str, str]:
    """The title (episode, step, action, reward) and the line of top actions of one frame."""
    title = (
        f"episode {record['episode']}  step {record['step']}:  action {action_name}  "
        f"reward {record['reward']:g}" + ("  (terminal)" if record.get("terminal") else "")
    )
    best = top_actions(record, top)
    if best:
        line = (
            f"top {len(best)} of the planner (value, visits):"
            + _SEP
            + _SEP.join(
                f"{i + 1}. {a['action']} {_num(a['value'])} ({a.get('visits', '?')})"
                for i, a in enumerate(best)
            )
        )
    else:
        line = "no action values recorded"
    return title, line


class Playback:
    """Frames of one recorded episode. ``hook`` is a pluggy hook relay (default: the process's
    plugin manager); ``size`` the scene picture in pixels (the belief panel is as tall)."""

    def __init__(
        self,
        run: Run,
        episode: int,
        *,
        hook: Any = None,
        size: tuple[int, int] = (480, 360),
        top: int = 5,
    ) -> None:
        from pyoppt.lab.plots import require_matplotlib
        from pyoppt.problem.build import build_model, make_world

        require_matplotlib("playback frames")
        self.run = run
        self.steps = run.episode(episode)
        self.episode = episode
        if not any("particles" in s for s in self.steps):
            raise PlaybackError(
                f"the records of episode {episode} in {run.path} hold no belief particles: "
                "playback needs them; run the problem with output.save_particles = true "
                "(e.g. --set output.save_particles=true)"
            )
        self.size = (int(size[0]), int(size[1]))
        self.top = top
        if hook is None:
            from pyoppt.contracts.registry import default_manager

            hook = default_manager().hook
        loaded = run.loaded
        self.world = make_world(loaded)
        model = build_model(loaded, "planning", self.world)
        self.action_names = tuple(model.action_space.names)
        view = hook.pyoppt_playback_view(problem=loaded)
        self.view: PlaybackView = view if view is not None else GenericView(model.state_space.names)
        self.camera = dict(getattr(self.view, "camera", None) or DEFAULT_CAMERA)
        # the changes applied up to each step, from the records (a step's changes land before
        # it is planned, so its own frame shows them)
        self.changes: list[list[dict]] = []
        applied: list[dict] = []
        for s in self.steps:
            applied = applied + list((s.get("changes") or {}).get("applied") or [])
            self.changes.append(applied)
        self._scene_changes = _takes_changes(self.view.scene)
        self._belief_changes = _takes_changes(self.view.draw_belief)

    def __len__(self) -> int:
        return len(self.steps)

    def action_name(self, record: dict) -> str:
        i = record.get("action_index")
        if i is not None and 0 <= int(i) < len(self.action_names):
            return self.action_names[int(i)]
        return str(record.get("action"))

    def scene_image(
        self, state: Sequence[float], changes: Sequence[dict] = ()
    ) -> np.ndarray | None:
        """The world posed by the view in ``state`` (with the model ``changes`` applied so far,
        for a view that takes them) and rendered, or None without a world."""
        if self.world is None:
            return None
        saved = _pose_of(self.world)
        try:
            if self._scene_changes:
                view: Any = self.view  # a view that takes changes (beyond the protocol)
                view.scene(self.world, state, changes=list(changes))
            else:
                self.view.scene(self.world, state)
            w, h = self.size
            return self.world.render(width=w, height=h, **self.camera)
        finally:  # the world is the process's shared one: leave it as it was
            _set_pose_of(self.world, saved)

    def figure(self, index: int):
        """The matplotlib Figure of step ``index`` of the episode (Agg canvas, no pyplot)."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        record = self.steps[index]
        w, h = self.size
        dpi = 100
        fs = max(6.0, h / 40)
        title, line = frame_text(record, self.action_name(record), self.top)
        bel_w = int(1.3 * h)
        fig_w = w + bel_w
        chars = max(20, int(fig_w / (0.55 * fs * dpi / 72)))
        lines = _wrap(line.split(_SEP), chars)
        line_px = 1.45 * fs * dpi / 72
        head = int(1.7 * line_px + len(lines) * line_px + 6)
        fig_h = h + head
        fig = Figure(figsize=(fig_w / dpi, fig_h / dpi), dpi=dpi)
        FigureCanvasAgg(fig)
        fig.suptitle(title, y=1 - 3 / fig_h, va="top", fontsize=fs * 1.15, fontweight="bold")
        fig.text(
            0.5,
            1 - (4 + 1.6 * line_px) / fig_h,
            "\n".join(lines),
            ha="center",
            va="top",
            fontsize=fs,
            gid="top_actions",
            linespacing=1.2,
        )
        body = h / fig_h
        scene_ax = fig.add_axes((0, 0, w / fig_w, body), gid="scene")
        scene_ax.set_axis_off()
        image = self.scene_image(record["state"], self.changes[index])
        if image is None:
            scene_ax.add_patch(_blank(scene_ax))
            scene_ax.text(
                0.5,
                0.5,
                "no [world] in the problem:\nno scene to render",
                ha="center",
                va="center",
                fontsize=fs,
                color="0.35",
                transform=scene_ax.transAxes,
            )
        else:
            scene_ax.imshow(image, interpolation="nearest")
        pt = fs * dpi / 72  # pixels of one font size
        margin_l, margin_r, margin_b, margin_t = 6.5 * pt, 1.0 * pt, 3.4 * pt, 2.2 * pt
        bel_ax = fig.add_axes(
            (
                (w + margin_l) / fig_w,
                margin_b / fig_h,
                (bel_w - margin_l - margin_r) / fig_w,
                (h - margin_b - margin_t) / fig_h,
            ),
            gid="belief",
        )
        bel_ax.tick_params(labelsize=fs * 0.8)
        bel_ax.xaxis.label.set_fontsize(fs * 0.85)
        bel_ax.yaxis.label.set_fontsize(fs * 0.85)
        if "particles" in record:
            particles = np.asarray(record["particles"], float)
            if particles.ndim != 2:
                particles = particles.reshape(len(particles), -1)
            bel_ax.set_title(f"belief: {len(particles)} particles", fontsize=fs)
            if self._belief_changes:
                view: Any = self.view  # a view that takes changes (beyond the protocol)
                view.draw_belief(
                    bel_ax, particles, record["state"], record, changes=self.changes[index]
                )
            else:
                self.view.draw_belief(bel_ax, particles, record["state"], record)
        else:
            bel_ax.set_title("belief", fontsize=fs)
            bel_ax.text(
                0.5,
                0.5,
                "no particles recorded\nfor this step",
                ha="center",
                va="center",
                fontsize=fs,
                transform=bel_ax.transAxes,
            )
        return fig

    def frame(self, index: int) -> np.ndarray:
        """Step ``index`` as an RGB array ``(height, width, 3)``."""
        fig = self.figure(index)
        fig.canvas.draw()
        return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()

    def frames(self) -> Iterator[np.ndarray]:
        for i in range(len(self.steps)):
            yield self.frame(i)

    def write_pngs(
        self, folder: str | Path, on_frame: Callable[[int, int], None] | None = None
    ) -> list[Path]:
        """One PNG per step, ``step_000.png`` ...; returns their paths."""
        from PIL import Image

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        paths = []
        for i, rgb in enumerate(self.frames()):
            p = folder / f"step_{self.steps[i]['step']:03d}.png"
            Image.fromarray(rgb).save(p)
            paths.append(p)
            if on_frame:
                on_frame(i + 1, len(self))
        return paths

    def write_gif(
        self,
        path: str | Path,
        frame_ms: int = 800,
        on_frame: Callable[[int, int], None] | None = None,
    ) -> Path:
        """One animated GIF, one frame per step, looping."""
        from PIL import Image

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        images = []
        for i, rgb in enumerate(self.frames()):
            images.append(Image.fromarray(rgb))
            if on_frame:
                on_frame(i + 1, len(self))
        images[0].save(
            path, save_all=True, append_images=images[1:], duration=frame_ms, loop=0, disposal=1
        )
        return path


def _takes_changes(method: Any) -> bool:
    """Whether a view's method takes the keyword ``changes``."""
    import inspect

    try:
        params = inspect.signature(method).parameters
    except (TypeError, ValueError):
        return False
    return "changes" in params or any(p.kind is p.VAR_KEYWORD for p in params.values())


def _pose_of(world: Any) -> list:
    """Base poses and joint positions of every body of a world."""
    pb, c = world.pb, world.client
    out = []
    for bid in world.bodies.values():
        base = pb.getBasePositionAndOrientation(bid, physicsClientId=c)
        joints = [
            pb.getJointState(bid, j, physicsClientId=c)[0]
            for j in range(pb.getNumJoints(bid, physicsClientId=c))
        ]
        out.append((bid, base, joints))
    return out


def _set_pose_of(world: Any, saved: list) -> None:
    pb, c = world.pb, world.client
    for bid, (pos, orn), joints in saved:
        pb.resetBasePositionAndOrientation(bid, pos, orn, physicsClientId=c)
        for j, q in enumerate(joints):
            pb.resetJointState(bid, j, q, physicsClientId=c)


def _blank(ax):
    from matplotlib.patches import Rectangle

    return Rectangle((0, 0), 1, 1, transform=ax.transAxes, facecolor="0.95", edgecolor="0.8")


def open_playback(
    run_dir: str | Path,
    episode: int | None = None,
    *,
    size: tuple[int, int] = (480, 360),
    top: int = 5,
    hook: Any = None,
    registry: Any = None,
) -> Playback:
    """The :class:`Playback` of ``episode`` (default: the first recorded) of a run folder;
    every user mistake is a :class:`PlaybackError` raised here, before any frame is drawn."""
    run = load_run(run_dir, registry=registry)
    if episode is None:
        if not run.steps:
            raise PlaybackError(f"{run.path / 'steps.jsonl'} holds no steps")
        episode = run.episodes[0]
    return Playback(run, episode, hook=hook, size=size, top=top)


def playback(
    run_dir: str | Path,
    episode: int | None = None,
    *,
    gif: str | Path | None = None,
    png_dir: str | Path | None = None,
    size: tuple[int, int] = (480, 360),
    top: int = 5,
    frame_ms: int = 800,
    hook: Any = None,
    registry: Any = None,
    on_start: Callable[[int], None] | None = None,
    on_frame: Callable[[int, int], None] | None = None,
) -> list[Path]:
    """Replay ``episode`` (default: the first recorded) of a run folder into ``gif`` or
    ``png_dir`` (exactly one). Returns the written files. ``on_start(n)`` is called with the
    number of frames, ``on_frame(done, n)`` after each one."""
    if (gif is None) == (png_dir is None):
        raise PlaybackError("give exactly one of gif and png_dir")
    pb = open_playback(run_dir, episode, size=size, top=top, hook=hook, registry=registry)
    if on_start:
        on_start(len(pb))
    if gif is not None:
        return [pb.write_gif(gif, frame_ms=frame_ms, on_frame=on_frame)]
    assert png_dir is not None  # the command line asks for one of the two
    return pb.write_pngs(png_dir, on_frame=on_frame)
