"""pso-ik-bench collision: our compiled capsule distances against coal (FCL's maintained
successor) on the same primitives and batch sizes, in one run.

Random pairs of capsules (segments up to 0.6 m, radii up to 0.1 m) and of spheres, in batches
of 1, 100 and 10 000 pairs. Ours: one :func:`.kernels.capsule_distances` call per batch. coal:
``coal.distance`` per pair (its Python API takes one pair a call), the shapes and transforms
built before the clock starts. Both report signed distances; they must agree to 1e-9 m where
the shapes are apart (coal reports overlapping pairs by a penetration its own way, so those are
compared only in sign). Figures: pairs a second, median of 5 repeats.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

from ..core import kernels
from .common import emit, machine_line

BATCHES = (1, 100, 10_000)


def pairs(count: int, spheres: bool, rng) -> tuple[np.ndarray, ...]:
    """(a0, a1, ra, b0, b1, rb) of ``count`` random pairs."""
    a0, b0 = rng.uniform(-0.5, 0.5, (count, 3)), rng.uniform(-0.5, 0.5, (count, 3))
    if spheres:
        a1, b1 = a0.copy(), b0.copy()
    else:
        a1 = a0 + rng.normal(size=(count, 3)) * 0.2
        b1 = b0 + rng.normal(size=(count, 3)) * 0.2
    return a0, a1, rng.uniform(0.01, 0.1, count), b0, b1, rng.uniform(0.01, 0.1, count)


def ours(batch) -> np.ndarray:
    out = np.empty(len(batch[0]))
    kernels.capsule_distances(*batch, out)
    return out


def _rotation_to(direction: np.ndarray) -> np.ndarray:
    """A rotation taking z to ``direction`` (unit)."""
    z = np.array([0.0, 0.0, 1.0])
    v, c = np.cross(z, direction), float(z @ direction)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


def coal_shapes(batch):
    """The coal objects and transforms of every pair, built once (not timed)."""
    import coal
    a0, a1, ra, b0, b1, rb = batch
    built = []
    for k in range(len(a0)):
        sides = []
        for p, q, r in ((a0[k], a1[k], ra[k]), (b0[k], b1[k], rb[k])):
            length = float(np.linalg.norm(q - p))
            if length < 1e-12:
                shape, rotation = coal.Sphere(float(r)), np.eye(3)
            else:
                shape, rotation = coal.Capsule(float(r), length), _rotation_to((q - p) / length)
            sides += [shape, coal.Transform3s(rotation, 0.5 * (p + q))]
        built.append(sides)
    return built, coal.DistanceRequest()


def with_coal(built, request) -> np.ndarray:
    import coal
    out = np.empty(len(built))
    for k, (s1, t1, s2, t2) in enumerate(built):
        out[k] = coal.distance(s1, t1, s2, t2, request, coal.DistanceResult())
    return out


def rate(fn, arg, pairs_count: int, repeats: int = 5) -> float:
    """Pairs a second: median over ``repeats`` of calls lasting >= 20 ms each."""
    calls = 1
    while True:
        start = time.perf_counter()
        for _ in range(calls):
            fn(*arg)
        elapsed = time.perf_counter() - start
        if elapsed >= 0.02:
            break
        calls *= 4
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fn(*arg)
        times.append((time.perf_counter() - start) / calls)
    return pairs_count / statistics.median(times)


def run(seed: int = 0) -> tuple[list[str], str]:
    """The table rows and coal's version (or why it is not available)."""
    try:
        import coal  # noqa: F401
        from importlib.metadata import version
        note = f"coal {version('coal')}"
    except Exception as exc:                        # not installed: ours alone
        note = f"coal not available ({type(exc).__name__}: {exc})"
    rng = np.random.default_rng(seed)
    rows = []
    for kind in ("capsule", "sphere"):
        for size in BATCHES:
            batch = tuple(np.ascontiguousarray(x) for x in pairs(size, kind == "sphere", rng))
            mine = ours(batch)
            ours_rate = rate(ours, (batch,), size)
            coal_rate, agree = float("nan"), "–"
            if not note.startswith("coal not"):
                built, request = coal_shapes(batch)
                theirs = with_coal(built, request)
                apart = (mine > 1e-6) & (theirs > 1e-6)
                gap = float(np.max(np.abs(mine[apart] - theirs[apart]), initial=0.0))
                signs = int(np.sum((mine > 1e-6) != (theirs > 1e-6)))
                agree = f"{gap:.1e} m over {int(apart.sum())} apart; {signs} sign differences"
                coal_rate = rate(with_coal, (built, request), size)
            rows.append(f"| {kind} | {size} | {ours_rate:.3g} | {coal_rate:.3g} | "
                        f"{ours_rate / coal_rate:.3g} | {agree} |")
    return rows, note


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="pso-ik-bench collision",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output", default="docs/collision-distances.md",
                        help="markdown file ('' = none)")
    args = parser.parse_args(argv)
    command = "pso-ik-bench collision " + " ".join(sys.argv[1:] if argv is None else argv)
    rows, note = run(args.seed)
    text = [f"`{command}`", "", machine_line() + f"; {note}.", "", __doc__.split("\n", 2)[2]
            .strip(), "", "| pairs | batch | ours [pairs/s] | coal [pairs/s] | ours / coal | "
            "agreement |", "|---|---|---|---|---|---|", *rows]
    emit("\n".join(text) + "\n", args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
