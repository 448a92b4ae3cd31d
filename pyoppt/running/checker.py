"""The component checker: shapes, determinism, finite values, both call shapes agreeing in
distribution, and the likelihood agreeing with the sampler.

Plugin authors call it on a model built from their components, like Gymnasium's environment
checker::

    from pyoppt.running.checker import check_problem
    report = check_problem("problems/my_problem.toml")
    assert report.ok, report.render()

or ``pyoppt check FILE --deep``. Every check draws from generators seeded by ``seed`` alone.

The statistical checks (docs/plugins.md, 'Checking a component') draw ``DRAWS`` samples at
each of ``PAIRS`` (state, action) pairs and test at a false-alarm rate of ``ALPHA`` each: a
sound component fails one of them for about one seed in a thousand, and then passes with
another seed, while a sampler with twice the noise, say, fails with every seed.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from statistics import NormalDist
from typing import Any

import numpy as np

from pyoppt.contracts.components import overrides
from pyoppt.contracts.model import Model
from pyoppt.contracts.spaces import Space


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


#: The false-alarm rate of each statistical check, split evenly over the dimensions it tests.
ALPHA = 1e-3
#: The (state, action) pairs at which the statistical checks draw.
PAIRS = 16
#: Draws per pair and call shape.
DRAWS = 64
#: Values closer than this, relative to their magnitude (at least 1), count as one value: the
#: two call shapes may round differently.
SAME = 1e-9


def _ks_statistic(a: np.ndarray, b: np.ndarray) -> float:
    """The two-sample Kolmogorov-Smirnov statistic, sup |F_a - F_b|; ties allowed."""
    a, b = np.sort(a), np.sort(b)
    t = np.concatenate([a, b])
    fa = np.searchsorted(a, t, side="right") / len(a)
    fb = np.searchsorted(b, t, side="right") / len(b)
    return float(np.abs(fa - fb).max())


def _ks_threshold(n: int, m: int, alpha: float) -> float:
    """The asymptotic critical value c(alpha) sqrt((n + m) / (n m)) of the two-sample statistic,
    c(alpha) = sqrt(-ln(alpha / 2) / 2); conservative for distributions with atoms."""
    return math.sqrt(-math.log(alpha / 2) / 2 * (n + m) / (n * m))


def _chi2_threshold(df: int, alpha: float) -> float:
    """The upper ``alpha`` quantile of chi-square with ``df`` degrees of freedom
    (Wilson-Hilferty; slightly above the exact value for few degrees of freedom)."""
    z = NormalDist().inv_cdf(1 - alpha)
    h = 2 / (9 * df)
    return df * (1 - h + z * math.sqrt(h)) ** 3


def _snap(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row of ``x``: values within ``SAME`` of their sorted neighbour replaced by the first
    of their run, and the number of distinct values that leaves."""
    order = np.argsort(x, axis=1, kind="stable")
    s = np.take_along_axis(x, order, axis=1)
    tol = SAME * np.maximum(1.0, np.abs(s).max(axis=1, keepdims=True))
    new = np.ones(s.shape, bool)
    new[:, 1:] = np.diff(s, axis=1) > tol
    first = np.maximum.accumulate(np.where(new, np.arange(s.shape[1]), 0), axis=1)
    out = np.empty_like(s)
    np.put_along_axis(out, order, np.take_along_axis(s, first, axis=1), axis=1)
    return out, new.sum(axis=1)


def _number(v: float) -> str:
    return f"{v:.4g}"


def _frequencies(labels: Sequence[str], p: np.ndarray, most: int = 4) -> str:
    """``{value: share, ...}`` of the ``most`` largest shares."""
    top = np.argsort(-p, kind="stable")[:most]
    more = ", ..." if len(p) > most else ""
    return "{" + ", ".join(f"{labels[i]}: {p[i]:.2f}" for i in top) + more + "}"


def _differ_continuous(
    a: np.ndarray, b: np.ndarray, alpha: float, names: tuple[str, str]
) -> str | None:
    """Two-sample KS test of ``a`` against ``b`` (``(P, k)``: k draws at each of P pairs).

    Each pair's draws of both are shifted and scaled alike (by the median and standard deviation
    of the pair's 2k values), so that the pairs pool into one comparison of P k draws a side.
    Pairs whose 2k values are all one value (``SAME``) are left out: they agree."""
    k = a.shape[1]
    x, distinct = _snap(np.concatenate([a, b], axis=1))
    x = x[distinct > 1]
    if not len(x):
        return None
    x = (x - np.median(x, axis=1, keepdims=True)) / x.std(axis=1, keepdims=True)
    xa, xb = x[:, :k].ravel(), x[:, k:].ravel()
    stat, limit = _ks_statistic(xa, xb), _ks_threshold(len(xa), len(xb), alpha)
    if stat <= limit:
        return None
    return (
        f"KS {stat:.2f} > {limit:.2f} ({len(xa)} draws each, {k} at each of {len(x)} states); "
        f"standardised per state, {names[0]} has mean {xa.mean():.2f} and spread {xa.std():.2f}, "
        f"{names[1]} {xb.mean():.2f} and {xb.std():.2f}"
    )


def _differ_discrete(
    a: np.ndarray, b: np.ndarray, alpha: float, names: tuple[str, str], where: list[str]
) -> str | None:
    """Chi-square test of homogeneity of ``a`` and ``b`` (``(P, k)``), summed over the pairs."""
    k = a.shape[1]
    total, df, worst = 0.0, 0, None
    for i in range(len(a)):
        values, inv = np.unique(np.concatenate([a[i], b[i]]), return_inverse=True)
        if len(values) < 2:
            continue
        ca = np.bincount(inv[:k], minlength=len(values))
        cb = np.bincount(inv[k:], minlength=len(values))
        stat = float(((ca - cb) ** 2 / (ca + cb)).sum())
        total, df = total + stat, df + len(values) - 1
        if worst is None or stat > worst[0]:
            worst = (stat, i, values, ca, cb)
    if worst is None or total <= (limit := _chi2_threshold(df, alpha)):
        return None
    _, i, values, ca, cb = worst
    labels = [_number(v) for v in values.tolist()]
    return (
        f"chi-square {total:.1f} > {limit:.1f} on {df} degrees of freedom ({k} draws each at "
        f"each of {len(a)} states); most at {where[i]}: {names[0]} drew "
        f"{_frequencies(labels, ca / k)}, {names[1]} {_frequencies(labels, cb / k)}"
    )


def _differ(
    one: np.ndarray,
    many: np.ndarray,
    space: Space,
    what: str,
    names: tuple[str, str],
    where: list[str],
) -> str | None:
    """How the draws ``one`` of a single-state method and ``many`` of its batched form, both
    ``(P, k, d)`` at the same P (state, action) pairs, differ in distribution, or None: per
    dimension a KS test for continuous ones, a chi-square test for discrete ones."""
    if one.shape != many.shape:
        return f"{names[0]} drew values of shape {one.shape[2:]}, {names[1]} {many.shape[2:]}"
    for arr, name in ((one, names[0]), (many, names[1])):
        bad = int(arr.size - np.count_nonzero(np.isfinite(arr)))
        if bad:
            return f"{name} drew {bad} non-finite value(s)"
    alpha = ALPHA / space.size
    for j, dim in enumerate(space.dims):
        a, b = one[:, :, j], many[:, :, j]
        if dim.discrete:
            problem = _differ_discrete(a, b, alpha, names, where)
        else:
            problem = _differ_continuous(a, b, alpha, names)
        if problem:
            return (
                f"{names[0]} and {names[1]} differ on {what} dimension {j} ({dim.name}): {problem}"
            )
    return None


def _calibration(la: np.ndarray, lb: np.ndarray, where: list[str]) -> str | None:
    """Whether likelihoods are one density up to a constant shared by all states.

    ``la[i]`` holds (L(o | s, a), L(o | s2, a)) for k observations o drawn at (s, a) of pair i,
    ``lb[i]`` the same for k drawn at (s2, a). For L = c Z (Z the sampler's density or
    probability, c the same at every state) and R = L(o | s2) / L(o | s), the mean over o ~ s
    of R where R <= 1 (zero elsewhere) equals the fraction of o ~ s2 with R <= 1: both are
    the integral of Z(o | s2) where Z(o | s2) <= Z(o | s). Both lie in [0, 1], unlike the mean
    of R itself, whose variance is unbounded for a sound Gaussian likelihood at distant states.
    A likelihood narrower than the sampler's noise puts the first below the second, a wider one
    above. Per pair a z-score (the variance of a [0, 1] variable of mean m is at most
    m (1 - m)); their squares summed against chi-square."""
    total, df, below, worst = 0.0, 0, 0, None
    for i in range(len(la)):
        own_a, own_b = la[i, :, 0] > 0, lb[i, :, 1] > 0  # the rest fail the support check
        ka, kb = int(own_a.sum()), int(own_b.sum())
        if not ka or not kb:
            continue
        r = la[i, own_a, 1] / la[i, own_a, 0]
        x = float(np.where(r <= 1 + SAME, np.minimum(r, 1.0), 0.0).mean())
        y = float((lb[i, own_b, 1] <= lb[i, own_b, 0] * (1 + SAME)).mean())
        m = (ka * x + kb * y) / (ka + kb)
        var = m * (1 - m) * (1 / ka + 1 / kb)
        if var <= 0:  # all draws alike: nothing to learn from this pair
            continue
        z = (x - y) / math.sqrt(var)
        total, df, below = total + z * z, df + 1, below + (x < y)
        if worst is None or abs(z) > abs(worst[0]):
            worst = (z, i, x, y, ka, kb)
    if worst is None or total <= (limit := _chi2_threshold(df, ALPHA)):
        return None
    _, i, x, y, ka, kb = worst
    above = df - below
    if below >= 0.75 * df:
        hint = (
            f"the mean is below at {below} of {df} pairs, as for a likelihood narrower than the "
            "noise"
        )
    elif above >= 0.75 * df:
        hint = (
            f"the mean is above at {above} of {df} pairs, as for a likelihood wider than the noise"
        )
    else:
        hint = (
            f"the mean is below at {below} and above at {above} pairs, as for a constant that "
            "differs between states"
        )
    return (
        "the likelihood is not the sampler's density (or probability) up to a constant "
        f"shared by all states: chi-square {total:.1f} > {limit:.1f} over {df} pairs of states; "
        f"most at {where[i]}: the mean of L(o|s2)/L(o|s) over {ka} o drawn at s, counting "
        f"those where it is at most 1, is {x:.3f}, but {y:.3f} of {kb} o drawn at s2 have "
        f"L(o|s2) <= L(o|s) (equal in expectation); {hint}"
    )


def _likelihood_frequencies(draws: np.ndarray, lik: np.ndarray, where: list[str]) -> str | None:
    """Discrete observations: the sampler's frequencies at each pair's state against the
    likelihood normalised over the values drawn there, chi-square summed over the pairs.
    ``draws[i]`` are k observations drawn at pair i, ``lik[i]`` their likelihoods there."""
    k = draws.shape[1]
    total, df, worst = 0.0, 0, None
    for i in range(len(draws)):
        values, first, counts = np.unique(draws[i], axis=0, return_index=True, return_counts=True)
        w = lik[i, first]
        if len(values) < 2 or not np.all(w > 0):
            continue
        p = w / w.sum()
        stat = float(((counts - k * p) ** 2 / (k * p)).sum())
        total, df = total + stat, df + len(values) - 1
        if worst is None or stat > worst[0]:
            worst = (stat, i, values, counts / k, p)
    if worst is None or total <= (limit := _chi2_threshold(df, ALPHA)):
        return None
    _, i, values, f, p = worst
    labels = [str(tuple(v)) for v in values.tolist()]
    return (
        f"chi-square {total:.1f} > {limit:.1f} on {df} degrees of freedom ({k} draws at each "
        f"of {len(draws)} states); most at {where[i]}: sample_batch drew "
        f"{_frequencies(labels, f)}, the likelihood normalised over those gives "
        f"{_frequencies(labels, p)}"
    )


def _produce(checks: _Checks, what: str, fn: Callable[[], Any]) -> Any:
    """Compute a value the later checks need; a crash is recorded and stops the component."""
    try:
        return fn()
    except Exception as exc:
        message = str(exc) if isinstance(exc, _Problem) else f"raised {type(exc).__name__}: {exc}"
        checks(what, lambda: message)
        return None


def _repeat(row: np.ndarray) -> np.ndarray:
    """``DRAWS`` copies of one state, a batch."""
    return np.repeat(row[None], DRAWS, axis=0)


def _state(values: Sequence[float]) -> str:
    return "(" + ", ".join(_number(v) for v in values) + ")"


def _draws(rows: list[list[tuple]], name: str, size: int) -> np.ndarray | str:
    """Single-state draws as a ``(P, k, size)`` array; a message when they are not numbers."""
    try:
        arr = np.array(rows, dtype=float)
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.ndim != 3 or arr.shape[2] != size:
        return f"{name} returned values that are not tuples of {size} numbers"
    return arr


class _Problem(Exception):
    """A finding raised from inside a computation that later checks need."""


def _likelihoods(
    model: Model, draws: np.ndarray, own: np.ndarray, partner: np.ndarray, actions: list[int]
) -> np.ndarray:
    """``(P, k, 2)``: L(o | own[i], a_i) and L(o | partner[i], a_i) for each of the k
    observations ``draws[i]``, one ``likelihood_batch`` call per distinct observation."""
    out = np.empty(draws.shape[:2] + (2,))
    for i in range(len(draws)):
        states, acts = np.stack([own[i], partner[i]]), np.full(2, actions[i])
        seen: dict[bytes, np.ndarray] = {}
        for j, obs in enumerate(draws[i]):
            w = seen.get(key := obs.tobytes())
            if w is None:
                w = np.asarray(model.likelihood_batch(obs, states, acts), float)
                if w.shape != (2,):
                    raise _Problem(f"returned shape {w.shape} for 2 states, expected (2,)")
                if not (np.isfinite(w).all() and (w >= 0).all()):
                    raise _Problem(
                        f"returned {w.tolist()} for observation {_state(obs)}: likelihoods "
                        "are finite non-negative numbers"
                    )
                seen[key] = w
            out[i, j] = w
    return out


def _partners(
    model: Model,
    obs: np.ndarray,
    nxt: np.ndarray,
    siblings: np.ndarray | None,
    acts: np.ndarray,
    pairs: int,
    g: np.random.Generator,
) -> np.ndarray:
    """For each of the first ``pairs`` states ``nxt[i]``, another state that its own
    observation ``obs[i]`` makes plausible: drawn in proportion to the likelihood of ``obs[i]``
    (as a particle filter weighs) among the states of ``nxt`` and ``siblings[i]`` (drawn from
    the state ``nxt[i]`` came from: close to it) that differ from ``nxt[i]``; where none has
    a positive likelihood, ``nxt[i + pairs]``. ``obs`` and ``siblings`` are independent of the
    draws the likelihood checks then make at both states, so choosing by them biases none."""
    n = len(nxt)
    out = nxt[(np.arange(pairs) + pairs) % n].copy()
    for i in range(pairs):
        cand = nxt if siblings is None else np.concatenate([nxt, siblings[i].astype(nxt.dtype)])
        w = np.asarray(model.likelihood_batch(obs[i], cand, np.full(len(cand), acts[i])), float)
        if w.shape != (len(cand),):
            raise _Problem(f"returned shape {w.shape} for {len(cand)} states")
        if not (np.isfinite(w).all() and (w >= 0).all()):
            raise _Problem(f"returned values that are not finite non-negative numbers for {obs[i]}")
        w = np.where(np.any(cand != nxt[i], axis=1), w, 0.0)
        if w.sum() > 0:
            out[i] = cand[g.choice(len(cand), p=w / w.sum())]
    return out


def _check_observation(
    ob: _Checks,
    model: Model,
    nxt: np.ndarray,
    acts: np.ndarray,
    obs: np.ndarray,
    siblings: np.ndarray | None,
    pairs: int,
    rng: Callable[[int], np.random.Generator],
    seed: int,
    at: Callable[[tuple, int], str],
) -> None:
    """The observation's statistical checks, at the first ``pairs`` propagated states ``nxt``
    with their actions ``acts``; ``obs`` are observations drawn at all of ``nxt`` and
    ``siblings[i]`` states drawn as ``nxt[i]`` was (or None)."""
    sp, obs_sp, o = model.state_space, model.observation_space, model.observation_space.size
    own, actions = nxt[:pairs], acts[:pairs].tolist()
    single = [sp.to_single(s) for s in own]
    where = [at(single[i], actions[i]) for i in range(pairs)]

    def draw(rows: np.ndarray, g: np.random.Generator) -> np.ndarray:
        out = [
            np.asarray(model.sample_batch(_repeat(rows[i]), np.full(DRAWS, actions[i]), g))
            for i in range(pairs)
        ]
        bad = next((x.shape for x in out if x.shape != (DRAWS, o)), None)
        if bad is not None:
            raise _Problem(f"sample_batch of {DRAWS} copies of one state has shape {bad}")
        return np.stack(out)

    here = _produce(ob, "sample_batch at one state", lambda: draw(own, rng(6)))
    if here is None:
        return  # DRAWS observations at each of the own states

    if overrides(model.observation, "sample") and overrides(model.observation, "sample_batch"):

        def single_agrees():
            rand = random.Random(seed)
            one = [
                [model.observation_sample(single[i], actions[i], rand) for _ in range(DRAWS)]
                for i in range(pairs)
            ]
            drawn_one = _draws(one, "sample()", o)
            if isinstance(drawn_one, str):
                return drawn_one
            names = ("sample()", "sample_batch()")
            return _differ(drawn_one, here.astype(float), obs_sp, "observation", names, where)

        ob("single-state sample agrees with sample_batch", single_agrees)

    if not overrides(model.observation, "likelihood_batch"):
        return
    try:
        partner = _partners(model, obs, nxt, siblings, acts, pairs, rng(7))
        there = draw(partner, rng(8))  # DRAWS observations at each partner
        la = _likelihoods(model, here, own, partner, actions)
        lb = _likelihoods(model, there, own, partner, actions)
        problem = None
    except _Problem as exc:
        problem = str(exc)
    except Exception as exc:  # a crash is a finding
        problem = f"raised {type(exc).__name__}: {exc}"
    ob("likelihood_batch gives one finite non-negative number per state", lambda: problem)
    if problem is not None:
        return

    def support():
        zero = np.concatenate([la[:, :, 0] <= 0, lb[:, :, 1] <= 0])
        if not zero.any():
            return None
        i, j = np.argwhere(zero)[0]
        drawn = (here if i < pairs else there)[i % pairs, j]
        state = (own if i < pairs else partner)[i % pairs]
        return (
            f"{int(zero.sum())} of {zero.size} observations that sample_batch drew have "
            f"likelihood 0 at the state they were drawn at, e.g. {_state(drawn)} at "
            f"{at(sp.to_single(state), actions[i % pairs])} (is the likelihood narrower "
            "than the noise?)"
        )

    ob("likelihood is positive for its own samples", support)
    pair_where = [
        f"s = {_state(single[i])}, s2 = {_state(partner[i].tolist())}, action "
        f"{model.action_space.names[actions[i]]!r} ({actions[i]})"
        for i in range(pairs)
    ]
    ob(
        "likelihood is the sampler's density up to one constant",
        lambda: _calibration(la, lb, pair_where),
    )
    if all(dim.discrete for dim in obs_sp.dims):
        ob(
            "likelihood matches the sampler's frequencies",
            lambda: _likelihood_frequencies(here, la[:, :, 0], where),
        )


def check_model(model: Model, n: int = 256, seed: int = 0) -> CheckReport:
    """Check every component of ``model`` on ``n`` states drawn from its initial belief."""
    report = CheckReport()
    sp, obs_sp = model.state_space, model.observation_space
    d, o = sp.size, obs_sp.size
    rng = lambda k=0: np.random.default_rng([seed, k])  # noqa: E731 - fresh, identical streams

    produce = _produce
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
    pairs = min(PAIRS, n)  # the statistical checks draw DRAWS samples at each of these
    tr = _Checks(report, f"transition {model.transition.name}")
    out = produce(tr, "step_batch", lambda: model.step_batch(states, acts, rng(3)))
    if out is None:
        return report
    nxt, info = out
    tr("shape", lambda: _shape(nxt, (n, d), "step_batch next states"))
    tr("finite", lambda: _finite(nxt, "step_batch next states"))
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

    def at(state, a) -> str:
        return f"state {_state(state)}, action {model.action_space.names[a]!r} ({a})"

    def from_one_state() -> np.ndarray:
        g = rng(4)
        out = [
            np.asarray(model.step_batch(_repeat(states[i]), np.full(DRAWS, acts[i]), g)[0])
            for i in range(pairs)
        ]
        bad = next((x.shape for x in out if x.shape != (DRAWS, d)), None)
        if bad is not None:
            raise _Problem(f"step_batch of {DRAWS} copies of one state has shape {bad}")
        return np.stack(out)

    # DRAWS next states from each of the first states, with its action: siblings of nxt[i]
    siblings = produce(tr, "step_batch at one state", from_one_state)

    def transition_agrees():
        rand = random.Random(seed)
        one = [
            [model.transition_step(single_s[i], int(acts[i]), rand)[0] for _ in range(DRAWS)]
            for i in range(pairs)
        ]
        drawn_one = _draws(one, "step()", d)
        if isinstance(drawn_one, str):
            return drawn_one
        where = [at(single_s[i], int(acts[i])) for i in range(pairs)]
        names = ("step()", "step_batch()")
        return _differ(drawn_one, siblings.astype(float), sp, "state", names, where)

    if (
        siblings is not None
        and overrides(model.transition, "step")
        and overrides(model.transition, "step_batch")
    ):
        tr("single-state step agrees with step_batch", transition_agrees)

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
    if obs is not None and np.shape(obs) == (n, o) and np.shape(nxt) == (n, d):
        _check_observation(ob, model, nxt, acts, obs, siblings, pairs, rng, seed, at)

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


def check_changes(
    model: Model, changes: Sequence[Any], report: CheckReport, n: int = 128, seed: int = 0
) -> CheckReport:
    """Apply a problem's ``[[changes]]`` to ``model`` in order (it changes it: give one built
    for this) and check what the changing components say about them, on ``n`` states reached
    from the initial belief by a few random steps: ``change_flags`` is ``(B,)`` or
    ``(B, n_actions)`` integers with no bits beyond :class:`ChangeFlag`'s; where the
    transition has ``step_after_change``, its next states lie in the state space, and a step
    no flag touches stands (a maximal coupling keeps every step whose distribution did not
    change)."""
    from pyoppt.contracts.components import ChangeFlag

    sp, n_actions = model.state_space, model.action_space.n
    g = np.random.default_rng([seed, 20])
    states = model.initial_batch(n, g)
    for _ in range(int(g.integers(0, 6))):  # a few steps on, to reach more of the map
        states, _info = model.step_batch(states, g.integers(n_actions, size=n), g)
    singles = [sp.to_single(x) for x in states]
    acts = [int(a) for a in g.integers(n_actions, size=n)]
    rand = random.Random(seed)
    known = int(ChangeFlag.DELETED | ChangeFlag.REWARD | ChangeFlag.TRANSITION)
    known |= int(ChangeFlag.OBSERVATION | ChangeFlag.HEURISTIC)
    coupled = overrides(model.transition, "step_after_change")
    for change in sorted(changes, key=lambda c: c.step):
        parts = [
            (getattr(model, kind), value)
            for (role, kind), value in change.parts.items()
            if role == "planning"
        ]
        before = [model.transition_step(x, a, rand)[0] for x, a in zip(singles, acts)]
        rows = np.zeros((n, n_actions), dtype=np.int64)
        checks = [
            (_Checks(report, f"{comp.kind} {comp.name}, change at step {change.step}"), comp, v)
            for comp, v in parts
        ]
        for c, comp, value in checks:
            try:
                comp.apply_change(value)
            except Exception as exc:
                c("apply_change", _said(f"raised {type(exc).__name__}: {exc}"))
        for c, comp, value in checks:
            try:
                flags = np.asarray(comp.change_flags(value, states))
            except Exception as exc:
                c("change_flags", _said(f"raised {type(exc).__name__}: {exc}"))
                continue
            shape_ok = flags.shape in ((n,), (n, n_actions))
            ints_ok = flags.dtype.kind in "iub" and not np.any(flags.astype(np.int64) & ~known)
            shape = f"shape {flags.shape}, expected ({n},) or ({n}, {n_actions})"
            values = f"dtype {flags.dtype}, values {np.unique(flags).tolist()[:6]}"
            c("change_flags is (B,) or (B, n_actions)", _said(None if shape_ok else shape))
            c("change_flags are ChangeFlag integers", _said(None if ints_ok else values))
            if flags.shape == (n,):
                rows |= flags.astype(np.int64)[:, None]
            elif flags.shape == (n, n_actions):
                rows |= flags.astype(np.int64)
        if coupled:
            _check_coupling(model, change.step, singles, acts, before, rows, rand, report)
    return report


def _said(message: str | None) -> Callable[[], str | None]:
    """A check whose verdict is already known: ``message`` (None when it passed)."""
    return lambda: message


def _check_coupling(
    model: Model,
    step: int,
    singles: list[tuple],
    acts: list[int],
    before: list[tuple],
    rows: np.ndarray,
    rand: random.Random,
    report: CheckReport,
) -> None:
    from pyoppt.contracts.components import ChangeFlag

    c = _Checks(report, f"transition {model.transition.name}, change at step {step}")
    sp = model.state_space
    try:
        after = [
            model.step_after_change(x, a, b, rand)[0] for x, a, b in zip(singles, acts, before)
        ]
    except Exception as exc:
        c("step_after_change", _said(f"raised {type(exc).__name__}: {exc}"))
        return
    outside = int((~sp.contains(sp.to_batch(after))).sum())
    c(
        "step_after_change gives states in the state space",
        lambda: None if not outside else f"{outside} of {len(after)} outside the bounds",
    )
    touched = int(ChangeFlag.TRANSITION | ChangeFlag.DELETED)
    untouched = [i for i in range(len(after)) if not rows[i, acts[i]] & touched]
    stood = [i for i in untouched if after[i] != before[i]]
    first = stood[0] if stood else 0
    message = (
        f"{len(stood)} of {len(untouched)} unflagged steps drew another next state, e.g. "
        f"{_state(singles[first])}, action {acts[first]}: {before[first]} became "
        f"{after[first]} (the flags miss a change, or the coupling draws again)"
    )
    c("a step no flag touches stands", lambda: message if stood else None)


def check_problem(
    path: str | Path, overrides: Sequence[str] = (), n: int = 256, seed: int = 0
) -> CheckReport:
    """Load a problem file, build its planning model and check it, and its changes on a model
    built for them."""
    from pyoppt.problem.build import build_model
    from pyoppt.problem.config import load_problem

    loaded = load_problem(path, list(overrides))
    report = check_model(build_model(loaded, "planning"), n, seed)
    if loaded.changes:
        check_changes(build_model(loaded, "planning"), loaded.changes, report, seed=seed)
    return report
