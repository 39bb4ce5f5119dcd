"""Kinematics of the opposite-bending-and-extension soft arm (Gong et al. 2019, Eq. 1-15).

A pure library: numpy only at import time (scipy is imported by the calibration fit,
matplotlib by :mod:`.plots`), no I/O except the explicit calibration load/save functions.
SI units throughout: m, rad, Pa. See docs/kinematics.md.

Public API::

    ArmGeometry, forward(lengths, geometry=None), inverse(points, geometry=None, *, return_mask=False),
    UnreachableError
"""

from .calibration import (
    Calibration,
    CalibrationError,
    CalibrationRangeError,
    Curve,
    default_calibration,
    expand_to_chambers,
    load_calibration,
    save_calibration,
)
from .depth import DepthCompensation, PressureLimitError, compensate
from .forward import arc_parameters, backbone, forward, joints
from .geometry import CHAMBER_ANGLES_RAD, DEFAULT_GEOMETRY, ArmGeometry
from .inverse import UnreachableError, inverse, nearest_reachable, reachable, solve
from .measurements import fit_calibration, read_measurements
from .trajectory import Trajectory, arc, line, paper_arc, paper_line, plan
from .workspace import sample_workspace, workspace_size

__all__ = [
    "CHAMBER_ANGLES_RAD",
    "DEFAULT_GEOMETRY",
    "ArmGeometry",
    "Calibration",
    "CalibrationError",
    "CalibrationRangeError",
    "Curve",
    "DepthCompensation",
    "PressureLimitError",
    "Trajectory",
    "UnreachableError",
    "arc",
    "arc_parameters",
    "backbone",
    "compensate",
    "default_calibration",
    "expand_to_chambers",
    "fit_calibration",
    "forward",
    "inverse",
    "joints",
    "line",
    "load_calibration",
    "nearest_reachable",
    "paper_arc",
    "paper_line",
    "plan",
    "reachable",
    "read_measurements",
    "sample_workspace",
    "save_calibration",
    "solve",
    "workspace_size",
]
