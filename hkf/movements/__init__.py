"""Movements: descent/static/ascent phases and SYNTHETIC high-flexion trials (docs/contract.md §11).

* :mod:`.phases` -- :func:`detect_phases` splits a trial into descent (flexing
  into the plateau), static (the plateau of knee flexion) and ascent from the
  knee flexion angle and its rate (thesis §6.2.1 defined them by hand; the
  thresholds here are documented and overridable). Used on lab trials.
* :mod:`.synthetic` -- :func:`synthetic_movement` makes a **synthetic** trial
  (not lab data) of a posture of Figure 3.2 or level walking; the module
  docstring says how they are built.

This package re-exports their public names (``__all__``), its public surface.
"""

from .phases import Phases, detect_phases
from .synthetic import MOVEMENTS, POSTURE_SPECS, PostureSpec, SyntheticMovement, synthetic_movement

__all__ = ["MOVEMENTS", "PostureSpec", "POSTURE_SPECS", "Phases", "detect_phases", "SyntheticMovement",
           "synthetic_movement"]
