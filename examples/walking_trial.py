"""The real OpenSim Gait2354 walking trial through `hkf run`, given its folder.

Usage: python examples/walking_trial.py PATH/TO/opensim_gait2354_subject01 [--out DIR] [--hip osim] [--sigma 61]
       [--no-static-geometry]

Writes a trial TOML next to the outputs (the data folder is only read), runs
markers → kinematics → inverse dynamics → static optimization → tibial force
on a model built from the static calibration, with OpenSim's coordinate names
(``--opensim-names``), and compares the written knee and hip flexion with the
peer's OpenSim IK and the stance-phase hip and knee flexion moments with its
ID, column by column of the same name. ``--hip osim`` takes the hip centre of the peer's scaled
model instead of the Harrington regression; ``--no-static-geometry`` shows
what a model with de Leva's proportions and the donor's hip centre gives.
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np

from hkf.cli import main as hkf_main
from hkf.coordinates import ANKLE_TRANSLATIONS
from hkf.io import read_mot, read_sto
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
    # --opensim-names: the columns OpenSim's Gait2354 shares carry its names and signs (knee_angle_r = -knee flexion)
    status = hkf_main(["run", str(trial_file), "-o", str(out), "--opensim-names"])
    trial = load_trial(trial_file)
    ours = read_sto(out / "subject01_walk1_kinematics.sto")
    loads = read_sto(out / "subject01_walk1_no_contact_joint_loads.sto")
    peer = read_mot(data / "opensim_inverse_dynamics.sto")
    t = ours.time_s
    inside = (t >= peer.time_s[0]) & (t <= peer.time_s[-1]) & trial.plates[0].loaded
    ik = read_mot(data / "subject01_walk1_ik.mot")
    window = (t > 0.4 - 1e-6) & (t < 1.6 + 1e-6)
    knee_diff = ours.column("knee_angle_r")[window] - np.interp(t[window], ik.time_s, ik.column("knee_angle_r"))
    hip_ours, hip_ik = ours.column("hip_flexion_r")[window], np.interp(t[window], ik.time_s, ik.column("hip_flexion_r"))
    print(f"angles vs OpenSim IK, 0.4-1.6 s ({trial.kinematics.methods['hip_centre']}):")
    print(f"  knee_angle_r: RMS {np.sqrt(np.mean(knee_diff ** 2)):.1f}°, mean offset {knee_diff.mean():+.1f}°")
    print(f"  hip_flexion_r: R² {np.corrcoef(hip_ours, hip_ik)[0, 1] ** 2:.3f}, "
          f"mean offset {np.mean(hip_ours - hip_ik):+.1f}° (pelvis frames differ)")
    ankle_t = np.column_stack([ours.column(n) for n in ANKLE_TRANSLATIONS])
    print(f"  ankle translations (the chain's miss of the measured foot): up to {1e3 * np.abs(ankle_t).max():.0f} mm")
    print("stance moments vs OpenSim ID (internal, N·m/kg):")
    for column in ("hip_flexion_r_moment", "knee_angle_r_moment"):
        x = loads.column(column)[inside] / 72.6
        y = np.interp(t[inside], peer.time_s, peer.column(column)) / 72.6
        r2 = 1 - np.sum((x - y) ** 2) / np.sum((y - y.mean()) ** 2)
        print(f"  {column}: R² {r2:.2f}, RMS {np.sqrt(np.mean((x - y) ** 2)):.2f} N·m/kg")
    return status


if __name__ == "__main__":
    main()
