"""Generate a subject-scaled URDF + muscle sidecar and load it back (Pinocchio and yourdfpy).

Usage: python examples/generate_subject_urdf.py [--out DIR]
"""

import argparse
import tempfile
from pathlib import Path

import yourdfpy

import hkf
from hkf.modeldata import load_donor_model
from hkf.urdf_gen.build import build_model_spec
from hkf.urdf_gen.subject import Subject
from hkf.urdf_gen.urdf import write_model


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="output folder (default: a temporary folder)")
    args = parser.parse_args(argv)
    out = Path(args.out or tempfile.mkdtemp(prefix="hkf_urdf_"))
    subject = Subject(sex="female", height_m=1.64, mass_kg=59.0, name="S01",
                      anthropometrics={"thigh_length_m": 0.39, "shank_length_m": 0.38})
    urdf, sidecar = write_model(build_model_spec(subject, load_donor_model()), out / "S01.urdf")
    model = hkf.load_model(urdf)
    robot = yourdfpy.URDF.load(str(urdf), load_meshes=False)
    print(f"{urdf} (+ {sidecar.name}): Pinocchio nq={model.pin_model.nq} nv={model.pin_model.nv}, "
          f"yourdfpy {len(robot.actuated_joint_names)} movable joints, {model.muscles.n_elements} muscle elements")
    for body in ("pelvis", "femur", "tibia", "foot"):
        print(f"  {body:6s} {model.pin_model.inertias[model.body_joint_ids[body]].mass:6.2f} kg")
    return model


if __name__ == "__main__":
    main()
