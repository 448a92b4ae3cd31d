"""The component checker: shapes, dtypes, determinism, finite values, and both call shapes agreeing.

Plugin authors call it on a model built from their components, like Gymnasium's environment
checker::

    from pyoppt.running.checker import check_problem
    report = check_problem("problems/my_problem.toml")
    assert report.ok, report.render()

or ``pyoppt check FILE --deep``. Every check draws from generators seeded by ``seed`` alone.
"""

from __future__ import annotations

import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pyoppt.contracts.components import overrides
from pyoppt.contracts.model import Model


@dataclass
class Finding:
    component: str
    check: str
    ok: bool
    detail: str = ""


@dataclass
class CheckReport:
    findings: list[Finding] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(f.ok for f in self.findings)

    @property
    def failures(self) -> list[Finding]:
        return [f for f in self.findings if not f.ok]

    def render(self) -> str:
        lines = [
            f"{'ok  ' if f.ok else 'FAIL'} {f.component}: {f.check}"
            + (f" - {f.detail}" if f.detail else "")
            for f in self.findings
        ]
        n = len(self.failures)
        lines.append("all checks passed" if n == 0 else f"{n} check(s) failed")
        return "\n".join(lines)


class _Checks:
    def __init__(self, report: CheckReport, component: str) -> None:
        self.report, self.component = report, component

    def __call__(self, check: str, fn: Callable[[], str | None]) -> None:
        try:
            problem = fn()
        except Exception as exc:  # a crash is a finding, not a checker failure
            problem = f"raised {type(exc).__name__}: {exc}"
        self.report.findings.append(Finding(self.component, check, not problem, problem or ""))


def _shape(arr, shape, what) -> str | None:
    arr = np.asarray(arr)
    if arr.shape != shape:
        return f"{what} has shape {arr.shape}, expected {shape}"
    return None


def _finite(arr, what) -> str | None:
    arr = np.asarray(arr, dtype=float)
    bad = int(arr.size - np.count_nonzero(np.isfinite(arr)))
    return f"{what} has {bad} non-finite value(s)" if bad else None


def _close_in_distribution(a: np.ndarray, b: np.ndarray, what: str) -> str | None:
    """Means of two samples agree within a few standard errors, per dimension."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    se = np.sqrt(a.var(axis=0) / len(a) + b.var(axis=0) / len(b)) + 1e-9
    z = np.abs(a.mean(axis=0) - b.mean(axis=0)) / se
    worst = int(np.argmax(z))
    if z[worst] > 5.0:
        return (
            f"{what}: single-state and batched samples differ in dimension {worst} "
            f"(means {a.mean(axis=0)[worst]:.4g} vs {b.mean(axis=0)[worst]:.4g})"
        )
    return None


def check_model(model: Model, n: int = 256, seed: int = 0) -> CheckReport:
    """Check every component of ``model`` on ``n`` states drawn from its initial belief."""
    report = CheckReport()
    sp, obs_sp = model.state_space, model.observation_space
    d, o = sp.size, obs_sp.size
    rng = lambda k=0: np.random.default_rng([seed, k])  # noqa: E731 - fresh, identical streams
    reps = 64  # samples per (state, action) when comparing the two call shapes

    def produce(checks: _Checks, what: str, fn: Callable[[], object]):
        """Compute a value the later checks need; a crash is recorded and stops the component."""
        try:
            return fn()
        except Exception as exc:
            message = f"raised {type(exc).__name__}: {exc}"
            checks(what, lambda: message)
            return None

    ib = _Checks(report, f"initial_belief {model.initial_belief.name}")
    states = produce(ib, "sample_batch", lambda: model.initial_batch(n, rng(1)))
    if states is None:
        return report
    ib("shape", lambda: _shape(states, (n, d), "sample_batch"))
    ib("finite", lambda: _finite(states, "sample_batch"))
    ib(
        "within the state space",
        lambda: (
            None
            if sp.contains(states).all()
            else f"{int((~sp.contains(states)).sum())} states outside the bounds"
        ),
    )
    ib(
        "deterministic under a fixed seed",
        lambda: None if np.array_equal(states, model.initial_batch(n, rng(1))) else "differs",
    )

    acts = np.random.default_rng([seed, 2]).integers(model.action_space.n, size=n)
    single_s = [sp.to_single(s) for s in states]
    pairs = list(zip(single_s, acts.tolist()))[:16]
    tr = _Checks(report, f"transition {model.transition.name}")
    out = produce(tr, "step_batch", lambda: model.step_batch(states, acts, rng(3)))
    if out is None:
        return report
    nxt, info = out
    tr("shape", lambda: _shape(nxt, (n, d), "propagate next states"))
    tr("finite", lambda: _finite(nxt, "propagate next states"))
    tr(
        "info arrays have length B",
        lambda: next(
            (f"info[{k!r}] has length {len(v)}" for k, v in info.items() if len(v) != n), None
        ),
    )
    tr(
        "deterministic under a fixed seed",
        lambda: (
            None if np.array_equal(nxt, model.step_batch(states, acts, rng(3))[0]) else "differs"
        ),
    )

    def transition_agrees():
        rand = random.Random(seed)
        for s, a in pairs:
            one = np.array([model.transition_step(s, a, rand)[0] for _ in range(reps)], float)
            many, _ = model.step_batch(sp.to_batch([s] * reps), np.full(reps, a), rng(4))
            problem = _close_in_distribution(one, many, f"state {s}, action {a}")
            if problem:
                return problem
        return None

    if overrides(model.transition, "step") and overrides(model.transition, "step_batch"):
        tr("single-state step agrees with propagate", transition_agrees)

    ob = _Checks(report, f"observation {model.observation.name}")
    obs = produce(ob, "sample_batch", lambda: model.sample_batch(nxt, acts, rng(5)))
    if obs is not None:
        ob("shape", lambda: _shape(obs, (n, o), "sample_batch"))
        ob("finite", lambda: _finite(obs, "sample_batch"))
        ob(
            "deterministic under a fixed seed",
            lambda: (
                None if np.array_equal(obs, model.sample_batch(nxt, acts, rng(5))) else "differs"
            ),
        )
    if obs is not None and overrides(model.observation, "likelihood_batch"):

        def likelihood_ok():
            for i in range(min(n, 32)):
                w = model.likelihood_batch(obs[i], nxt[i : i + 1], acts[i : i + 1])
                if w.shape != (1,):
                    return f"likelihood returned shape {w.shape}, expected (1,)"
                if not np.isfinite(w).all() or w[0] < 0:
                    return f"likelihood {w[0]} is not a finite non-negative number"
                if w[0] <= 0:
                    return (
                        f"a sampled observation {tuple(obs[i])} has likelihood 0 at its own state"
                    )
            return None

        ob("likelihood is positive for its own samples", likelihood_ok)
    if overrides(model.observation, "sample") and overrides(model.observation, "sample_batch"):

        def single_obs_agrees():
            rand = random.Random(seed)
            for s, a in zip(nxt[:16], acts[:16].tolist()):
                s1 = sp.to_single(s)
                one = np.array([model.observation_sample(s1, a, rand) for _ in range(reps)], float)
                many = model.sample_batch(sp.to_batch([s1] * reps), np.full(reps, a), rng(6))
                problem = _close_in_distribution(one, many, f"state {s1}, action {a}")
                if problem:
                    return problem
            return None

        ob("single-state sample agrees with sample_batch", single_obs_agrees)

    rw = _Checks(report, f"reward {model.reward.name}")
    r = produce(rw, "reward_batch", lambda: model.reward_batch(states, acts, nxt, info))
    if r is not None:
        rw("shape", lambda: _shape(r, (n,), "reward_batch"))
        rw("finite", lambda: _finite(r, "reward_batch"))

    te = _Checks(report, f"terminal {model.terminal.name}")
    t = produce(te, "is_terminal_batch", lambda: model.is_terminal_batch(nxt, info))
    if t is not None:
        te("shape", lambda: _shape(t, (n,), "is_terminal_batch"))

    def single_matches_batch():
        # Reward and terminal are deterministic given the transition's result: exact agreement.
        rand = random.Random(seed)
        for s, a in list(zip(single_s, acts.tolist()))[:64]:
            s2, i = model.transition_step(s, a, rand)
            rb = model.reward_batch(sp.to_batch([s]), np.array([a]), sp.to_batch([s2]), _batch(i))[
                0
            ]
            rs = model.reward_value(s, a, s2, i)
            if not np.isclose(rs, rb):
                return f"reward differs at {s}, action {a}: single {rs}, batched {rb}"
            ts = model.is_terminal(s2, i)
            tb = model.is_terminal_batch(sp.to_batch([s2]), _batch(i))[0]
            if bool(ts) != bool(tb):
                return f"terminal differs at {s2}: single {ts}, batched {tb}"
        return None

    if r is not None and t is not None:
        rw("single-state reward and terminal agree with batched", single_matches_batch)

    heuristic = model.heuristic
    if heuristic is not None:
        he = _Checks(report, f"heuristic {heuristic.name}")
        if overrides(heuristic, "value_batch"):
            v = produce(he, "value_batch", lambda: np.asarray(heuristic.value_batch(states), float))
            if v is not None:
                he("shape", lambda: _shape(v, (n,), "value_batch"))
                he("finite", lambda: _finite(v, "value_batch"))
                he(
                    "single-state value agrees with value_batch",
                    lambda: next(
                        (
                            f"value differs at {s}: {model.heuristic_value(s)} vs {b}"
                            for s, b in zip(single_s, v)
                            if not np.isclose(model.heuristic_value(s), b)
                        ),
                        None,
                    ),
                )
        else:
            he("finite", lambda: _finite([model.heuristic_value(s) for s in single_s], "value"))
    return report


def _batch(info):
    from pyoppt.contracts.model import batch_info

    return batch_info([info])


def check_problem(
    path: str | Path, overrides: Sequence[str] = (), n: int = 256, seed: int = 0
) -> CheckReport:
    """Load a problem file, build its planning model and check it."""
    from pyoppt.problem.build import build_model
    from pyoppt.problem.config import load_problem

    return check_model(build_model(load_problem(path, list(overrides)), "planning"), n, seed)
