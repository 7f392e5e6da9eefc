"""Inverse-dynamics throughput on a 1500-frame squat (docs/contract.md §6, §12; target ≥ 20 000 frames/s).

Synthetic motion (no file reading): a 1500-frame descent–ascent squat of the
generic male model, a force plate under the foot and thigh–calf contact.
Baseline in the same run: plain ``pin.rnea`` over the frames without wrenches.

Run: ``python benchmarks/bench_inverse_dynamics.py [frames]``
"""

import sys
import time

import numpy as np
import pinocchio as pin

from hkf.coordinates import apply_knee_rollback
from hkf.dynamics import ForcePlate, IntersegmentalPair, inverse_dynamics, joint_placements, rnea_with_wrenches
from hkf.model import build_model


def squat(model, n: int):
    """q, v, a and wrenches of a synthetic squat at 100 Hz."""
    t = np.linspace(0.0, 1.0, n)
    depth = 0.5 * (1 - np.cos(2 * np.pi * t))  # 0 → 1 → 0
    q = model.q_from_coordinates(
        {"hip_flexion": 110 * depth, "knee_flexion": 150 * depth, "ankle_flexion": 35 * depth},
        degrees=True,
        pelvis_position_m=np.stack([0.1 * depth, 0.95 - 0.5 * depth, np.zeros(n)], axis=1),
    )
    dt = 0.01
    v = np.gradient(q[:, 7:], dt, axis=0)
    a = np.gradient(v, dt, axis=0)
    v = np.hstack([np.zeros((n, 6)), v])
    a = np.hstack([np.zeros((n, 6)), a])
    apply_knee_rollback(q, v, a)
    bw = model.body_weight_n
    _, ajc = joint_placements(model.pin_model, q, [model.body_joint_ids["foot"]])
    plate = ForcePlate(  # CoP under the forefoot, 8 cm below the AJC
        np.stack([5 * np.sin(6 * t), 0.5 * bw * (1 + 0.1 * np.sin(4 * t)), np.zeros(n)], axis=1),
        ajc[:, 0] + [0.06, -0.08, 0.0],
        np.sin(3 * t),
    )
    contact = np.clip(depth - 0.7, 0, None) / 0.3  # thigh–calf contact beyond ~0.7 of the depth
    thigh_calf = IntersegmentalPair.thigh_calf(
        np.stack([np.zeros(n), -0.3 * bw * contact, np.zeros(n)], axis=1),
        np.stack([-0.05 * np.ones(n), 0.3 * np.ones(n), np.full(n, 0.09)], axis=1),
    )
    return q, v, a, plate, thigh_calf


def frames_per_second(fn, n: int, repeats: int = 3) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return n / best


def main(n: int = 1500) -> None:
    model = build_model()
    pm = model.pin_model
    data = pm.createData()
    q, v, a, plate, thigh_calf = squat(model, n)
    on_foot = ForcePlate(plate.force_n, plate.cop_m, plate.free_moment_nm, body="foot")

    def plain_rnea():
        for k in range(n):
            pin.rnea(pm, data, q[k], v[k], a[k])

    def generic():
        rnea_with_wrenches(pm, q, v, a, [on_foot, thigh_calf], joint_ids=model.body_joint_ids.values(), data=data)

    def run(wrenches):
        inverse_dynamics(model, q, v, a, wrenches)

    rows = [
        ("baseline: pin.rnea loop, no wrenches", plain_rnea),
        ("rnea_with_wrenches (generic, plate on foot + thigh-calf)", generic),
        ("inverse_dynamics, plate on foot + thigh-calf", lambda: run([on_foot, thigh_calf])),
        ("inverse_dynamics, plate auto-assigned + thigh-calf", lambda: run([plate, thigh_calf])),
    ]
    print(f"{n}-frame squat, pinocchio {pin.__version__}")
    for label, fn in rows:
        print(f"  {label:60s} {frames_per_second(fn, n):10.0f} frames/s")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 1500)
