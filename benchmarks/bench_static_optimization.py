"""Benchmark: static optimization frames per second, single-threaded (SPEC §12: ≥ 1000 frames/s).

    python benchmarks/bench_static_optimization.py [--frames N] [--slsqp-frames K] [--solver osqp|proxqp]

Solves a smooth synthetic trajectory (clearly synthetic, :mod:`hkf.testing`: 161
elements in 56 partitions, 9 DoFs, 105 within-partition pairs + the gastrocnemius
pair, UB = 30 N/cm² × PCSA) with :func:`hkf.optimization.solve_static_optimization`,
then a subset of its frames with scipy SLSQP (:func:`hkf.testing.slsqp_reference`:
exact gradients and Jacobians, tight tolerance, same objective) and prints the
speed ratio and the largest differences.
:func:`run_benchmark` takes plain arrays, so model data can replace the synthetic ones.
"""

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from hkf.optimization import solve_static_optimization  # noqa: E402
from hkf.testing import slsqp_reference, synthetic_frames, synthetic_muscles  # noqa: E402

def synthetic_problem(frames, seed=0):
    """Two squat-like cycles of the synthetic problem of :mod:`hkf.testing` (every frame feasible).

    Returns moment_arms (frames, 161, 9) m, tau (frames, 9) N·m, max_force (161,) N,
    pcsa (161,) m² and activation_pairs (106, 2).
    """
    rng = np.random.default_rng(seed)
    muscles = synthetic_muscles(rng)
    R, tau, max_force = synthetic_frames(rng, muscles, frames, scale=0.25, cycles=2.0)
    return R, tau, max_force, muscles.pcsa_m2, muscles.pairs


def run_benchmark(moment_arms, tau, max_force, pcsa, activation_pairs, slsqp_frames=10, solver="osqp"):
    """Time the SQP on all frames and SLSQP on ``slsqp_frames`` of them; print and return the numbers."""
    frames, n, d = moment_arms.shape
    solve_static_optimization(moment_arms[:2], tau[:2], max_force, pcsa, activation_pairs=activation_pairs,
                              solver=solver)  # imports and first-call overheads out of the timing
    t0 = time.perf_counter()
    res = solve_static_optimization(moment_arms, tau, max_force, pcsa, activation_pairs=activation_pairs, solver=solver)
    elapsed = time.perf_counter() - t0
    fps = frames / elapsed
    print(f"static optimization ({solver}): {frames} frames, {n} elements, {d} DoFs, {len(activation_pairs)} pairs")
    print(f"  {elapsed:.3f} s  ->  {fps:.0f} frames/s  ({1e3 * elapsed / frames:.3f} ms/frame, one thread)")
    counts = np.bincount(res.iterations)
    print("  QPs per frame: " + ", ".join(f"{k}: {c}" for k, c in enumerate(counts) if c))
    print(f"  converged {res.converged.sum()}/{frames}, feasible {res.feasible.sum()}/{frames}, "
          f"max KKT residual {res.kkt_residual.max():.1e}, "
          f"max moment residual {res.equality_residual_nm.max():.1e} N·m")

    idx = np.unique(np.linspace(0, frames - 1, min(slsqp_frames, frames)).astype(int))
    t0 = time.perf_counter()
    ref = [slsqp_reference(moment_arms[f], tau[f], max_force, pcsa, activation_pairs)[0] / max_force
           for f in idx]
    slsqp_elapsed = time.perf_counter() - t0
    slsqp_fps = idx.size / slsqp_elapsed
    da = max(np.abs(a - res.activations[f]).max() for a, f in zip(ref, idx))
    stress = (max_force / pcsa) ** 3
    dc = max(abs(stress @ a**3 - res.cost[f]) / res.cost[f] for a, f in zip(ref, idx))
    print(f"SLSQP on {idx.size} of the frames: {slsqp_elapsed:.2f} s -> {slsqp_fps:.2f} frames/s; "
          f"SQP is {fps / slsqp_fps:.0f}x faster")
    print(f"  SQP vs SLSQP: max |Δactivation| {da:.1e}, max relative cost difference {dc:.1e}")
    return {"fps": fps, "slsqp_fps": slsqp_fps, "ratio": fps / slsqp_fps, "max_da": da, "max_dcost": dc}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=2000)
    parser.add_argument("--slsqp-frames", type=int, default=10)
    parser.add_argument("--solver", choices=("osqp", "proxqp"), default="osqp")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    R, tau, max_force, pcsa, pairs = synthetic_problem(args.frames, seed=args.seed)
    run_benchmark(R, tau, max_force, pcsa, pairs, slsqp_frames=args.slsqp_frames, solver=args.solver)


if __name__ == "__main__":
    main()
