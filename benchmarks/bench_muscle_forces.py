"""Static optimization and moment arms of the real model: frames per second (one core).

Usage: python benchmarks/bench_muscle_forces.py [--frames N] [--slsqp K]

A SYNTHETIC flatfoot squat of the generic male (0 → ~150° knee flexion) at the
rate that gives N frames; inverse dynamics with normative thigh–calf contact;
then static optimization of all 161 elements with every constraint (9 moment
rows, bounds, 105 partition pairs + the gastrocnemius pair), OSQP and ProxQP.
Baseline in the same run: scipy SLSQP (analytic gradients) on K of the frames.
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import logging
import time

import numpy as np

from hkf.dynamics import inverse_dynamics
from hkf.model import build_model
from hkf.movements import synthetic_movement
from hkf.muscle_forces import activation_pairs, static_optimization
from hkf.muscles import moment_arms
from hkf.testing import slsqp_reference

logging.disable(logging.WARNING)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1500)
    parser.add_argument("--slsqp", type=int, default=2, help="frames solved by SLSQP as the baseline")
    parser.add_argument("--proxqp-frames", type=int, default=100, help="frames solved with ProxQP (slower here)")
    args = parser.parse_args(argv)
    model = build_model(sex="male")
    rate = args.frames / 7.0  # the default movement lasts 7 s
    mv = synthetic_movement(model, "FS", rate_hz=rate)
    q = mv.q[: args.frames]
    loads = inverse_dynamics(model, mv.q, mv.v, mv.a, mv.wrenches_with_contact)
    tau = loads.tau[: args.frames]
    n = len(q)
    t0 = time.perf_counter()
    arms = moment_arms(model, q)
    t1 = time.perf_counter()
    print(f"frames {n}; knee flexion {np.degrees(q[:, model.q_index['knee_flexion']]).max():.0f}° max")
    print(f"moment arms (161 × 19, exact):  {n / (t1 - t0):9.0f} frames/s")
    results, fps = {}, {}
    for solver, count in (("osqp", n), ("proxqp", min(n, args.proxqp_frames))):
        t2 = time.perf_counter()
        r = static_optimization(model, q[:count], tau[:count], moment_arms_m=arms[:count], solver=solver)
        dt = time.perf_counter() - t2
        results[solver] = r
        fps[solver] = count / dt
        s = r.solution
        print(f"static optimization ({solver:6s}):  {count / dt:9.0f} frames/s on {count} (target ≥ 1000); "
              f"converged {s.converged.mean() * 100:.0f} %, feasible {s.feasible.mean() * 100:.0f} %, "
              f"mean QPs/frame {s.iterations.mean():.1f}, max KKT {s.kkt_residual.max():.1e}")
    if args.slsqp:
        ub = model.muscles.max_force_n(30.0)
        pairs = activation_pairs(model)
        cols = [model.v_index[c] for c in results["osqp"].balanced]
        pick = np.linspace(0, n - 1, args.slsqp + 2).astype(int)[1:-1]
        t3 = time.perf_counter()
        diffs = []
        for f in pick:
            forces = slsqp_reference(arms[f][:, cols], tau[f, cols], ub, model.muscles.pcsa_m2, pairs)[0]
            diffs.append(np.abs(forces / ub - results["osqp"].solution.activations[f]).max())
        per = (time.perf_counter() - t3) / len(pick)
        print(f"baseline scipy SLSQP:           {1 / per:9.3f} frames/s on {len(pick)} frames "
              f"(max |Δa| to OSQP-SQP {max(diffs):.1e}); OSQP-SQP is {fps['osqp'] * per:,.0f}× faster")
    return 0


if __name__ == "__main__":
    main()
