"""Write the regression reference of hkf's key outputs (issue #15).

    python tests/regression/make_reference.py OUTFILE.npz

computes, with whichever hkf is importable, the outputs that a refactoring must
leave unchanged and saves them (float64, compressed):

* ``demo_<P>_...``: the generic male through two synthetic postures (FS and
  PK at 10 Hz), both contact conditions: q (frames, 20; rad, m), joint
  torques tau (frames, 19; N·m, N), moment arms at three frames (3, 161, 19;
  m), musculotendon lengths (frames, 161; m), muscle forces (frames, 161; N)
  and the femur-on-tibia force (frames, 3; compression, AP, ML in N, tibia
  frame).
* ``walk_...``: the same for the shared OpenSim Gait2354 subject01 walk
  (``../shared/data`` beside the checkout that provides ``hkf``), without
  contact; left out when that folder is absent.

Only public functions that exist before and after the restructuring of issue
#15 are called (``inverse_dynamics``, ``moment_arms``, ``element_lengths``,
``static_optimization``, ``tibial_contact_force``, ``synthetic_movement``,
``load_trial``), so the script runs against any checkout: regenerate the
reference against main when the mechanics data legitimately change.
:func:`compute` is what ``tests/test_regression_outputs.py`` compares.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

import hkf
from hkf.movements import synthetic_movement
from hkf.muscle_forces import static_optimization
from hkf.trial import load_trial

POSTURES = ("FS", "PK")
RATE_HZ = 10.0
SHARED_DATA = Path(hkf.__file__).resolve().parents[1].parent / "shared" / "data"
WALK = SHARED_DATA / "opensim_gait2354_subject01"
WALK_TRIAL = """name = "walk"
[subject]
sex = "male"
height_m = 1.80
mass_kg = 72.6
[markers]
static = "{d}/subject01_static.trc"
dynamic = "{d}/subject01_walk1.trc"
markerset = "gait2354"
[[force_plates]]
external_loads = "{d}/subject01_walk1_grf.xml"
[contact]
source = "none"
"""


def _arrays(prefix: str, model, q, v, a, conditions: dict) -> dict:
    """Key outputs of one motion; ``conditions`` maps a condition name to its wrenches."""
    arms = hkf.moment_arms(model, q)
    frames = np.unique(np.linspace(0, len(q) - 1, 3).round().astype(int))
    out = {
        f"{prefix}_q": q,
        f"{prefix}_moment_arms_m": arms[frames],
        f"{prefix}_lengths_m": hkf.element_lengths(model, q),
    }
    for condition, wrenches in conditions.items():
        loads = hkf.inverse_dynamics(model, q, v, a, wrenches)
        forces = static_optimization(model, q, loads.tau, moment_arms_m=arms)
        tibial = hkf.tibial_contact_force(model, q, loads, forces.forces_n)
        key = f"{prefix}_{condition}"
        out[f"{key}_tau"] = loads.tau
        out[f"{key}_forces_n"] = forces.forces_n
        out[f"{key}_tibial_n"] = np.column_stack([tibial.compression_n, tibial.ap_shear_n, tibial.ml_shear_n])
    return out


def compute(walk: bool = True) -> dict:
    """The reference arrays (name → float64 array); ``walk=False`` skips the shared walk."""
    model = hkf.build_model()
    out = {}
    for posture in POSTURES:
        mv = synthetic_movement(model, posture, rate_hz=RATE_HZ)
        out.update(_arrays(f"demo_{posture}", model, mv.q, mv.v, mv.a, {
            "no_contact": mv.wrenches_without_contact, "contact": mv.wrenches_with_contact}))
    if walk and WALK.is_dir():
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "walk.toml"
            path.write_text(WALK_TRIAL.format(d=WALK.as_posix()), encoding="utf-8")
            trial = load_trial(path)
        kin = trial.kinematics
        out.update(_arrays("walk", trial.model, kin.q, kin.v, kin.a, {"no_contact": trial.plates}))
    return {k: np.asarray(v, dtype=np.float64) for k, v in out.items()}


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    arrays = compute()
    np.savez_compressed(argv[0], **arrays)
    print(f"wrote {argv[0]}: {len(arrays)} arrays{'' if 'walk_q' in arrays else ' (no shared walk)'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
