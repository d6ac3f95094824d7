"""The book's robot: a KUKA LBR iiwa in Pinocchio (kinematics, dynamics), MuJoCo
(simulation, rendering) and meshcat (animations).

``iiwa()`` returns an :class:`Arm`; :func:`inverse_kinematics` turns Cartesian
paths into joint paths; :mod:`~lfdtext.robot.workspace` places a writing pad in
front of the robot; :mod:`~lfdtext.robot.excitation` generates inverse-dynamics
data sets. The pad's geometry (:mod:`~lfdtext.robot.workspace`, numpy only) is
imported with the package; everything else is imported on first use, so that
importing this package loads neither Pinocchio, MuJoCo nor meshcat, and the
pad works without them. Those come with the extra ``robot``
(``pip install "lfdtext[robot]"``); a name that needs one of them fails at
first use with an :class:`ImportError` saying so.
"""
from __future__ import annotations

from lfdtext._lazy import lazy_attributes
from lfdtext.robot.workspace import WritingPad, default_pad, glyph_to_pad, lazy_figure8, pad_to_glyph

__all__ = [
    "Arm",
    "iiwa",
    "DEFAULT_COULOMB",
    "FLANGE_FRAME",
    "TOOL_FRAME",
    "IKError",
    "inverse_kinematics",
    "WritingPad",
    "default_pad",
    "lazy_figure8",
    "glyph_to_pad",
    "pad_to_glyph",
    "excitation_trajectory",
    "inverse_dynamics_dataset",
    "MujocoArm",
    "TrackingResult",
    "animate",
    "embed",
    "meshcat_visualizer",
    "animation_dir",
]

_LAZY = {
    "Arm": "lfdtext.robot.model",
    "iiwa": "lfdtext.robot.model",
    "DEFAULT_COULOMB": "lfdtext.robot.model",
    "FLANGE_FRAME": "lfdtext.robot.model",
    "TOOL_FRAME": "lfdtext.robot.model",
    "IKError": "lfdtext.robot.ik",
    "inverse_kinematics": "lfdtext.robot.ik",
    "excitation_trajectory": "lfdtext.robot.excitation",
    "inverse_dynamics_dataset": "lfdtext.robot.excitation",
    "MujocoArm": "lfdtext.robot.simulation",
    "TrackingResult": "lfdtext.robot.simulation",
    "animate": "lfdtext.robot.animation",
    "embed": "lfdtext.robot.animation",
    "meshcat_visualizer": "lfdtext.robot.animation",
    "animation_dir": "lfdtext.robot.animation",
}


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, globals())
