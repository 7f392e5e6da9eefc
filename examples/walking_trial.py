"""The real OpenSim Gait2354 walking trial through `hkf run`, given its folder.

Usage: python examples/walking_trial.py PATH/TO/opensim_gait2354_subject01 [--out DIR] [--hip osim] [--sigma 61]
       [--no-static-geometry]

Writes a trial TOML next to the outputs (the data folder is only read), runs
markers → kinematics → inverse dynamics → static optimization → tibial force
on a model built from the static calibration, and compares knee and hip
flexion with the peer's OpenSim IK and the stance-phase hip and knee flexion
moments with its ID. ``--hip osim`` takes the hip centre of the peer's scaled
model instead of the Harrington regression; ``--no-static-geometry`` shows
what a model with de Leva's proportions and the donor's hip centre gives.
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np

from hkf.cli import main as hkf_main
from hkf.coordinates import ANKLE_TRANSLATIONS
from hkf.dynamics import inverse_dynamics
from hkf.io import read_mot
from hkf.trial import load_trial

TRIAL = """name = "subject01_walk1"
[subject]
sex = "male"
height_m = 1.80
mass_kg = 72.6
geometry_from_static = {geometry}
[markers]
static = "{d}/subject01_static.trc"
dynamic = "{d}/subject01_walk1.trc"
markerset = "gait2354"
hip = {hip}
[[force_plates]]
file = "{d}/subject01_walk1_grf.mot"
force = ["ground_force_vx", "ground_force_vy", "ground_force_vz"]
cop = ["ground_force_px", "ground_force_py", "ground_force_pz"]
moment = ["ground_torque_x", "ground_torque_y", "ground_torque_z"]
body = "foot"
[contact]
source = "none"
[options]
specific_tension_n_per_cm2 = {sigma}
"""


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", help="folder with the gait2354 subject01 files")
    parser.add_argument("--out", default=None)
    parser.add_argument("--hip", choices=("harrington2007", "bell1990", "osim"), default="harrington2007",
                        help="hip centre: a regression, or the peer's scaled OpenSim model")
    parser.add_argument("--sigma", type=float, default=30.0, help="specific tension, N/cm² (30, 61, 88: Table 5-4)")
    parser.add_argument("--no-static-geometry", action="store_true",
                        help="geometry_from_static = false: de Leva proportions, the donor's hip centre")
    args = parser.parse_args(argv)
    data = Path(args.data).resolve()
    out = Path(args.out or tempfile.mkdtemp(prefix="hkf_walk_"))
    # the trial file lives outside the output folder, which hkf run replaces as a whole
    trial_file = Path(tempfile.mkdtemp(prefix="hkf_walk_trial_")) / "subject01_walk1.toml"
    hip = (f'{{ osim = "{(data / "subject01_simbody.osim").as_posix()}" }}' if args.hip == "osim"
           else f'"{args.hip}"')
    geometry = "false" if args.no_static_geometry else "true"
    trial_file.write_text(TRIAL.format(d=data.as_posix(), hip=hip, sigma=args.sigma, geometry=geometry))
    status = hkf_main(["run", str(trial_file), "-o", str(out)])
    trial = load_trial(trial_file)
    loads = inverse_dynamics(trial.model, trial.kinematics.q, trial.kinematics.v, trial.kinematics.a, trial.plates)
    peer = read_mot(data / "opensim_inverse_dynamics.sto")
    t = trial.kinematics.time_s
    inside = (t >= peer.time_s[0]) & (t <= peer.time_s[-1]) & trial.plates[0].loaded
    ik = read_mot(data / "subject01_walk1_ik.mot")
    named = trial.kinematics.coordinates(degrees=True)
    window = (t > 0.4 - 1e-6) & (t < 1.6 + 1e-6)
    knee_diff = named["knee_flexion"][window] + np.interp(t[window], ik.time_s, ik.column("knee_angle_r"))
    hip_ours, hip_ik = named["hip_flexion"][window], np.interp(t[window], ik.time_s, ik.column("hip_flexion_r"))
    print(f"angles vs OpenSim IK, 0.4-1.6 s ({trial.kinematics.methods['hip_centre']}):")
    print(f"  knee flexion: RMS {np.sqrt(np.mean(knee_diff ** 2)):.1f}°, mean offset {knee_diff.mean():+.1f}°")
    print(f"  hip flexion: R² {np.corrcoef(hip_ours, hip_ik)[0, 1] ** 2:.3f}, "
          f"mean offset {np.mean(hip_ours - hip_ik):+.1f}° (pelvis frames differ)")
    ankle_t = np.column_stack([named[n] for n in ANKLE_TRANSLATIONS])
    print(f"  ankle translations (the chain's miss of the measured foot): up to {1e3 * np.abs(ankle_t).max():.0f} mm")
    print("stance moments vs OpenSim ID:")
    for ours, theirs, sign in (("hip_flexion", "hip_flexion_r_moment", 1),
                               ("knee_flexion", "knee_angle_r_moment", -1)):  # knee_angle_r: + in extension
        x = sign * loads.coordinate(ours)[inside] / 72.6
        y = np.interp(t[inside], peer.time_s, peer.column(theirs)) / 72.6
        r2 = 1 - np.sum((x - y) ** 2) / np.sum((y - y.mean()) ** 2)
        print(f"  {ours}: R² {r2:.2f}, RMS {np.sqrt(np.mean((x - y) ** 2)):.2f} N·m/kg")
    return status


if __name__ == "__main__":
    main()
