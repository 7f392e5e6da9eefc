"""hkf — femur-on-tibia loads in deep squatting and kneeling (Kingston 2019).

Main entry points (SI units; lab frame Y up; body frames x anterior, y
proximal, z right; see docs/design.md):

* :func:`load_model` / :func:`build_model` — subject-scaled model (Pinocchio + muscles)
* :func:`inverse_dynamics` — RNEA with ground and intersegmental wrenches
* :func:`moment_arms` — exact muscle moment arms
* :func:`tibial_contact_force` — compression, AP and ML shear in the tibia frame
* :func:`compression_range` — least and greatest compression any muscle sharing could give
"""

from .dynamics import ForcePlate, IntersegmentalPair, PointForce, inverse_dynamics
from .model import HkfModel, build_model, load_model
from .muscles import element_lengths, moment_arms, moment_arms_tendon_excursion
from .tibial import compression_range, tibial_contact_force

__version__ = "0.1.0"
__all__ = [
    "HkfModel", "build_model", "load_model",
    "ForcePlate", "IntersegmentalPair", "PointForce", "inverse_dynamics",
    "element_lengths", "moment_arms", "moment_arms_tendon_excursion",
    "tibial_contact_force", "compression_range",
]
