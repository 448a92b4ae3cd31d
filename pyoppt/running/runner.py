"""The plan-act-observe loop over the episodes of a run.

Episode ``i`` of a run with seed ``S`` draws every random number from streams derived from
``SeedSequence([S, i])`` alone: one for the true start state, one for the planner and one for
the simulated world. Any episode can therefore be replayed by itself, and with a fixed number of
search episodes per step the same seed gives the same results, run to run.
"""

from __future__ import annotations

import random
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pyoppt.contracts.components import ChangeFlag, overrides
from pyoppt.contracts.errors import HookError, PluginError, RecordsError
from pyoppt.contracts.model import blame, is_finite
from pyoppt.contracts.registry import plugin_origin
from pyoppt.problem.build import Built, build
from pyoppt.running.recording import RunRecorder, dumps


@dataclass
class RunContext:
    """What lifecycle hooks see of a run."""

    loaded: Any
    built: Built
    out: Path | None
    run_id: str
    seed: int
    runs: int
    episodes_done: list[dict] = field(default_factory=list)


class RunError(Exception):
    """A plugin failed during a run; says which plugin, where, and what. ``episode`` and
    ``step`` are ``None`` for a hook that failed before the first episode or after the last."""

    def __init__(
        self, error: PluginError, run_id: str, episode: int | None, step: int | None
    ) -> None:
        self.error = error
        self.run_id, self.episode, self.step = run_id, episode, step
        if episode is None:
            where = f"run {run_id}"
        elif step is None:
            where = f"run {run_id}, episode {episode}"
        else:
            where = f"run {run_id}, episode {episode}, step {step}"
        super().__init__(f"{error.who()} failed in {where}: {error.message}")


def _hook_error(name: str, caller: Any, exc: BaseException) -> HookError:
    """A HookError naming hook ``name`` and the plugin whose hookimpl raised ``exc``: the
    hookimpl whose function is in the traceback (pluggy's ``plugin`` of it), its entry point
    and package from the registry."""
    codes = {frame.f_code for frame, _ in traceback.walk_tb(exc.__traceback__)}
    impls = list(caller.get_hookimpls()) if hasattr(caller, "get_hookimpls") else []
    found = None
    for impl in impls:
        fn = getattr(impl.function, "__func__", impl.function)
        if getattr(fn, "__code__", None) in codes:
            found = impl
    if found is None and len(impls) == 1:
        found = impls[0]
    return plugin_hook_error(name, found.plugin if found is not None else None, exc)


def plugin_hook_error(name: str, plugin: object | None, exc: BaseException) -> HookError:
    """A HookError naming hook ``name`` and ``plugin`` (None: not known) that raised ``exc``,
    and where in the code it raised."""
    last = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
    at = f" at {Path(last.filename).name}:{last.lineno}" if last else ""
    message = f"raised {type(exc).__name__}: {exc}{at}"
    if plugin is None:
        return HookError(name, "(unknown plugin)", "", message)
    return HookError(name, *_plugin_label(plugin), message)


class _Hooks:
    """``hooks(name, **kwargs)``: every implementation of lifecycle hook ``name`` through
    pluggy; one that raises becomes a HookError naming the hook and its plugin."""

    def __init__(self, hook: Any) -> None:
        self.hook = hook

    def __call__(self, name: str, **kw: Any) -> Any:
        if self.hook is None:
            return []
        caller = getattr(self.hook, name)
        try:
            return caller(**kw)
        except Exception as exc:
            raise _hook_error(name, caller, exc) from exc


def episode_streams(
    seed: int, episode: int
) -> tuple[np.random.Generator, np.random.Generator, random.Random]:
    """(start-state generator, planner generator, world stream) of one episode."""
    start, plan, world = np.random.SeedSequence([seed, episode]).spawn(3)
    world_seed = int(world.generate_state(2, np.uint64)[0])
    return np.random.default_rng(start), np.random.default_rng(plan), random.Random(world_seed)


#: Any exception as a PluginError naming its component (:func:`pyoppt.contracts.model.blame`).
_blame = blame


def _unrecordable(metrics: Any) -> str | None:
    """Why ``metrics`` cannot join an episode record, or ``None`` when it can."""
    if not isinstance(metrics, dict):
        return f"a {type(metrics).__name__}, not a dict of metrics"
    try:
        dumps(metrics)
    except (TypeError, ValueError) as exc:
        return f"a metric that cannot be recorded: {exc}"
    return None


def _bad_metrics(hook: Any, extras: list, i: int, problem: str) -> HookError:
    """The HookError for the ``i``-th metrics a ``pyoppt_episode_end`` call returned: pluggy
    returns the answers that are not ``None`` in the reverse order of its hookimpls, so the
    plugin is known when every hookimpl answered, and otherwise named among the candidates."""
    caller: Any = getattr(hook, "pyoppt_episode_end", None)
    impls = list(reversed(caller.get_hookimpls())) if hasattr(caller, "get_hookimpls") else []
    names = [_plugin_label(impl.plugin) for impl in impls]
    if len(impls) == len(extras):
        label, origin = names[i]
    else:
        label = "(one of " + ", ".join(n for n, _ in names) + ")"
        origin = ""
    return HookError("pyoppt_episode_end", label, origin, f"returned {problem}")


def _plugin_label(plugin: object) -> tuple[str, str]:
    """(how messages name a hook's plugin, its package) from the registry, or from itself."""
    origin = plugin_origin(plugin)
    if origin is not None:
        return origin[0], f"package {origin[1]}"
    label = getattr(plugin, "__name__", None) or (
        f"{type(plugin).__module__}.{type(plugin).__qualname__}"
    )
    return label, ""


def _check_finite(kind: str, name: str, what: str, values, after: str = "") -> None:
    if not is_finite(values):
        raise PluginError(kind, name, f"{what} contains a non-finite value: {tuple(values)}{after}")


def _sample_particles(particles: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    if len(particles) <= k:
        return particles
    return particles[np.sort(rng.choice(len(particles), size=k, replace=False))]


def run(
    loaded: Any,
    *,
    runs: int | None = None,
    seed: int | None = None,
    episodes: list[int] | None = None,
    out: Path | None = None,
    hook: Any = None,
    versions: dict | None = None,
    on_step: Callable[[int, int, float], None] | None = None,
    on_episode: Callable[[int, dict, dict], None] | None = None,
) -> dict:
    """Run the episodes of ``loaded``; returns the summary. Raises RunError on plugin failure.

    ``episodes`` picks episode indices to run (a replay of chosen episodes); by default
    0..runs-1.
    """
    p = loaded.problem
    runs = p.runs if runs is None else runs
    seed = p.seed if seed is None else seed
    built = build(loaded)
    run_id = f"{p.name}-s{seed}"
    recorder = RunRecorder(out, {"success_means": built.execution.terminal.success_means})
    ctx = RunContext(loaded, built, out, run_id, seed, runs)
    call = _Hooks(hook)
    episode: int | None = None
    try:
        recorder.write_problem(loaded.to_toml(), versions or {})
        try:
            call("pyoppt_run_start", run=ctx)
        except PluginError as exc:
            raise RunError(exc, run_id, None, None) from exc
        for episode in episodes if episodes is not None else range(runs):
            record = _episode(ctx, episode, recorder, call, on_step)
            summary = recorder.episode(record)
            ctx.episodes_done.append(record)
            if on_episode is not None:
                on_episode(episode, record, summary)
        episode = None
        summary = recorder.finish({"run_id": run_id, "seed": seed})
        try:
            call("pyoppt_run_end", run=ctx, summary=summary)
        except PluginError as exc:
            raise RunError(exc, run_id, None, None) from exc
    except RunError as err:
        # Keep what finished: the summary covers the completed episodes and names the failure.
        recorder.finish({"run_id": run_id, "seed": seed, "failed": str(err)}, quiet=True)
        raise
    except RecordsError as err:
        if err.during_run:
            step = getattr(err, "step", None)
            err.where = (
                f"run {run_id}"
                + ("" if episode is None else f", episode {episode}")
                + ("" if step is None else f", step {step}")
            )
        recorder.finish({"run_id": run_id, "seed": seed, "failed": str(err)}, quiet=True)
        raise
    except BaseException:
        recorder.close()  # Ctrl-C and the unforeseen: every line written so far is kept
        raise
    finally:
        built.solver.close()  # its worker processes, if it has any
    return summary


def _apply_changes(changes: list, planning: Any, world: Any, solver: Any, steps_left: int) -> dict:
    """Changes reach the execution model and the planning model at the same step (as in
    TAPIR's simulator); the solver applies the planning side, or not (``on_change``)."""
    execution_parts: list[tuple[Any, Any]] = []
    planning_parts: list[tuple[Any, Any]] = []
    for change in changes:
        for (role, kind), value in change.parts.items():
            model = world if role == "execution" else planning
            component = getattr(model, kind)
            (execution_parts if role == "execution" else planning_parts).append((component, value))
    for component, value in execution_parts:
        try:
            component.apply_change(value)
        except Exception as exc:
            raise PluginError(
                component.kind, component.name, f"apply_change failed: {type(exc).__name__}: {exc}"
            ) from exc
    stats = solver.model_changes(planning_parts, steps_left)
    return {
        "applied": [c.payload for c in changes],
        "solver": stats,
        "flags": [(c, v) for c, v in execution_parts],
    }


def _true_state_flags(parts: list, state: tuple, space: Any) -> int:
    total = 0
    for component, value in parts:
        flags = np.asarray(component.change_flags(value, space.to_batch([state])))
        total |= int(np.bitwise_or.reduce(flags[0]) if flags.ndim == 2 else flags[0])
    return total


def _episode(ctx: RunContext, episode: int, recorder: RunRecorder, call: _Hooks, on_step) -> dict:
    loaded, built = ctx.loaded, ctx.built
    if loaded.changes:
        # changes alter the components: every episode starts from the model as written
        built = build(loaded, world=built.planning.context.world)
    planning, world, solver = built.planning, built.execution, built.solver
    changes_at: dict[int, list] = {}
    for change in loaded.changes:
        changes_at.setdefault(change.step, []).append(change)
    invalidated = False
    names = planning.action_space.names
    p, output = loaded.problem, loaded.output
    start_rng, plan_rng, world_rand = episode_streams(ctx.seed, episode)
    step_i = 0
    try:
        state = world.state_space.to_single(world.initial_batch(1, start_rng)[0])
        _check_finite("initial_belief", world.initial_belief.name, "start state", state)
        solver.reset(plan_rng)
        call("pyoppt_episode_start", run=ctx, episode=episode)
        total = disc_total = 0.0
        weight = 1.0
        success = terminated = False
        cpu = 0.0
        searched = 0
        trajectory: list[dict] = []
        start_state = state
        # components' episode_metrics may read the belief each action was planned from
        has_belief = overrides(solver, "belief")
        for step_i in range(p.steps):
            changed = None
            if step_i in changes_at:
                changed = _apply_changes(
                    changes_at[step_i], planning, world, solver, p.steps - step_i
                )
                if (
                    _true_state_flags(changed.pop("flags"), state, world.state_space)
                    & ChangeFlag.DELETED
                ):
                    # TAPIR ends the run here; the episode ends, unsuccessful, and says why
                    invalidated = True
                    recorder.step(
                        {
                            "run": ctx.run_id,
                            "episode": episode,
                            "step": step_i,
                            "state": state,
                            "changes": changed,
                            "invalidated": True,
                        }
                    )
                    break
            particles = solver.belief() if has_belief or output.save_particles else None
            belief_mean = (
                tuple(float(v) for v in np.mean(particles, axis=0))
                if particles is not None and len(particles)
                else None
            )
            t0 = time.process_time()
            action, stats = solver.plan(p.steps - step_i)
            # a solver's worker processes (ABT's workers > 1) spend CPU this timer cannot see
            cpu += time.process_time() - t0 + stats.get("workers_cpu_s", 0.0)
            searched += stats.get("episodes", 0)
            call(
                "pyoppt_after_plan",
                run=ctx,
                episode=episode,
                step=step_i,
                tree=solver.tree(),
                stats=stats,
            )
            # Each part of the true step in turn, each checked before the next part uses it,
            # so that a bad value is blamed on the component that made it.
            next_state, info = world.transition_step(state, action, world_rand)
            after = f" after action {names[action]!r} from state {tuple(state)}"
            _check_finite("transition", world.transition.name, "next state", next_state, after)
            obs = world.observation_sample(next_state, action, world_rand)
            _check_finite("observation", world.observation.name, "observation", obs, after)
            reward = world.reward_value(state, action, next_state, info)
            try:
                bad = reward - reward != 0.0  # NaN, +-inf
            except TypeError:
                bad = True
            if bad:
                raise world.reward_fault(state, action, next_state, reward)
            term = world.is_terminal(next_state, info)
            total += reward
            disc_total += weight * reward
            line = {
                "run": ctx.run_id,
                "episode": episode,
                "step": step_i,
                "action": names[action],
                "action_index": action,
                "state": state,
                "next_state": next_state,
                "observation": obs,
                "reward": reward,
                "discounted_reward": weight * reward,
                "terminal": term,
                "solver": stats,
                "belief_mean": belief_mean,
            }
            if changed is not None:
                line["changes"] = changed
            weight *= p.discount
            trajectory.append(
                {
                    "state": state,
                    "action": action,
                    "next_state": next_state,
                    "observation": obs,
                    "reward": reward,
                    "info": info,
                    "belief_mean": belief_mean,
                }
            )
            if term:
                terminated = True
                success = bool(world.terminal.is_success(next_state, info))
            else:
                line["belief"] = solver.update(action, obs)
            if output.save_particles and particles is not None:
                line["particles"] = _sample_particles(
                    particles,
                    output.max_saved_particles,
                    np.random.default_rng([ctx.seed, episode, step_i]),
                )
            recorder.step(line)
            call("pyoppt_step_end", run=ctx, episode=episode, record=line)
            if on_step is not None:
                on_step(episode, step_i, disc_total)
            state = next_state
            if term:
                break
        record = {
            "run": ctx.run_id,
            "episode": episode,
            "discounted_return": disc_total,
            "return": total,
            "steps": len(trajectory),
            "success": success,
            "terminated": terminated,
            "planning_cpu_s": round(cpu, 6),
            "search_episodes": searched,
            "start_state": start_state,
        }
        if loaded.changes:
            record["invalidated_by_change"] = invalidated
        for comp in world.components:
            metrics = comp.episode_metrics(trajectory)
            if metrics is None:
                continue
            problem = _unrecordable(metrics)
            if problem:
                raise PluginError(comp.kind, comp.name, f"episode_metrics returned {problem}")
            record.update(metrics)
        extras = call("pyoppt_episode_end", run=ctx, episode=episode, record=record) or []
        for i, extra in enumerate(extras):
            problem = _unrecordable(extra) if extra else None
            if problem:
                raise _bad_metrics(call.hook, extras, i, problem)
            if extra:
                record.update(extra)
        return record
    except RecordsError as err:
        err.step = step_i  # type: ignore[attr-defined]
        raise
    except RunError:
        raise
    except Exception as exc:
        raise RunError(_blame(exc), ctx.run_id, episode, step_i) from exc
    finally:
        if solver is not ctx.built.solver:
            solver.close()  # the solver built for this episode alone
