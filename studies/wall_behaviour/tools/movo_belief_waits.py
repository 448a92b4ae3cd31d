"""How well does the MOVO belief track the exact posterior while the robot waits?

    python studies/wall_behaviour/tools/movo_belief_waits.py problems/movo_2arm.toml \
        --waits 30 --seeds 8
    python studies/wall_behaviour/tools/movo_belief_waits.py problems/movo_2arm.toml \
        --set planning.observation.options.joint_margin=0.0005

The robot waits (OPEN with the hand open) with everything at rest, so under uniform sensor noise
the exact posterior of each joint and of the object's (x, y) is uniform on the intersection of
the noise boxes seen so far and the initial belief's extent. The truth is drawn apart from the
belief's particles (one of them would stay consistent for ever and hide a collapse). Per seed,
the belief is updated as ABT updates it (the problem's min_particles, replenish_target and
rejuvenation). Prints how often the truth lay inside the belief's extent, and the belief's
standard deviation over the exact posterior's over the last third of the waits, for the joints
and the object. The margins of ``movo_sensors`` were chosen with it (docs/movo.md, 'Particle
depletion').
"""

from __future__ import annotations

import argparse
import math
import random
from pathlib import Path

import numpy as np

from pyoppt.problem.build import build
from pyoppt.problem.config import load_problem
from pyoppt.solvers.abt.belief_update import particle_filter
from pyoppt_movo.scene import OPEN, OX, OY, QR

PARTS = {"joints": [i for i in range(QR.start, QR.stop)], "object": [OX, OY]}


def track(model, opts, n_waits: int, seed: int) -> dict[str, tuple[int, list[float]]]:
    """Per part: the waits with the truth inside the belief's extent, and the spread ratios of
    the last third of the waits."""
    rng, rand = np.random.default_rng(seed), random.Random(seed)
    init = model.initial_belief
    truth = np.asarray(init.draw_batch(1, np.random.default_rng(10_000 + seed))[0], float)
    belief = [tuple(s) for s in init.draw_batch(opts.min_particles, rng)]
    obs_model = model.observation.options
    half = {"joints": obs_model.encoder_noise, "object": obs_model.object_noise}
    box = {
        k: (np.array(belief)[:, ix].min(0), np.array(belief)[:, ix].max(0))
        for k, ix in PARTS.items()
    }
    out = {k: (0, []) for k in PARTS}
    for k in range(n_waits):
        obs = np.asarray(model.observation.sample(tuple(truth), OPEN, rand), float)
        seen = {"joints": obs[2:8], "object": obs[:2]}
        belief = particle_filter(
            model,
            belief,
            OPEN,
            tuple(obs),
            [],
            opts.min_particles,
            opts.replenish_rounds,
            rng,
            target=opts.replenish_target,
            rejuvenation=opts.rejuvenation,
        ).particles
        b = np.array(belief)
        for name, ix in PARTS.items():
            lo, hi = box[name]
            lo, hi = (
                np.maximum(lo, seen[name] - half[name]),
                np.minimum(hi, seen[name] + half[name]),
            )
            box[name] = (lo, hi)
            inside, ratios = out[name]
            v, t = b[:, ix], truth[ix]
            inside += bool(np.all((v.min(0) <= t) & (t <= v.max(0))))
            if k >= n_waits - n_waits // 3:
                ratios.append(float(np.std(v, axis=0).mean() / ((hi - lo) / math.sqrt(12)).mean()))
            out[name] = (inside, ratios)
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("problem", type=Path, help="a MOVO problem file")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY.PATH=VALUE",
        help="override one value of the problem file (repeatable)",
    )
    ap.add_argument("--waits", type=int, default=30)
    ap.add_argument("--seeds", type=int, default=8)
    args = ap.parse_args(argv)
    loaded = load_problem(args.problem, args.set)
    built = build(loaded)
    model, opts = built.planning, built.solver.options
    totals = {k: (0, []) for k in PARTS}
    for seed in range(args.seeds):
        for name, (inside, ratios) in track(model, opts, args.waits, seed).items():
            totals[name] = (totals[name][0] + inside, totals[name][1] + ratios)
    n = args.waits * args.seeds
    o = model.observation.options
    print(
        f"{args.seeds} seeds x {args.waits} waits; object_margin {o.object_margin:g} m, "
        f"joint_margin {o.joint_margin:g} rad"
    )
    for name, (inside, ratios) in totals.items():
        print(
            f"  {name:<7} truth inside the belief's extent in {inside}/{n} waits; "
            f"sd over the exact posterior's sd, last third: {np.mean(ratios):.2f}"
        )


if __name__ == "__main__":
    main()
