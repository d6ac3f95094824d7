"""Teaching the iiwa to write (Li, Yang & Giannetti 2019).

* :mod:`~lfdtext.writing.demonstrations` -- synthetic teaching sessions from real stroke medians;
* :mod:`~lfdtext.writing.segmentation` -- pen-lift segmentation by the difference method;
* :mod:`~lfdtext.writing.strokes` -- stroke types and the GMR/DMP stroke library;
* :mod:`~lfdtext.writing.compound` -- corners, pieces, hooks and DMP sequencing of compound strokes;
* :mod:`~lfdtext.writing.composition` -- new characters from learned strokes, distances;
* :mod:`~lfdtext.writing.kinematics` -- a stroke's speed profile and dimensionless jerk;
* :mod:`~lfdtext.writing.playback` -- IK of the pen path, animation, ``lfdtext write``;
* :mod:`~lfdtext.writing.library_cache` -- the learned library cached on disk.
* :mod:`~lfdtext.writing.ink` -- handwriting in and out: W3C InkML and a JSON form;
* :mod:`~lfdtext.writing.hands` -- letters learned from people's handwriting.
"""
from __future__ import annotations

from lfdtext._lazy import lazy_attributes

# Every name is imported from its module on first use, so that importing this
# package loads no module it does not use: the stroke library, segmentation and
# composition need only numpy and scipy, while the names that drive the robot
# (``learn_from_session``, ``default_library``, ``plan_writing``, ``write_text``,
# ``cached_library``) need the extra "robot" and say so at first use.
_LAZY = {
    "COMPONENT_REUSE": "lfdtext.writing.composition",
    "GeneratedCharacter": "lfdtext.writing.composition",
    "character_distance": "lfdtext.writing.composition",
    "compose_character": "lfdtext.writing.composition",
    "compose_from_parts": "lfdtext.writing.composition",
    "compose_stroke": "lfdtext.writing.composition",
    "stroke_distance": "lfdtext.writing.composition",
    "PenPath": "lfdtext.writing.demonstrations",
    "TeachingSession": "lfdtext.writing.demonstrations",
    "pen_path": "lfdtext.writing.demonstrations",
    "poem_layout": "lfdtext.writing.demonstrations",
    "synthesize_session": "lfdtext.writing.demonstrations",
    "LibraryCacheWarning": "lfdtext.writing.library_cache",
    "cached_library": "lfdtext.writing.library_cache",
    "default_cache_dir": "lfdtext.writing.library_cache",
    "TaughtStrokes": "lfdtext.writing.playback",
    "default_library": "lfdtext.writing.playback",
    "learn_from_session": "lfdtext.writing.playback",
    "plan_writing": "lfdtext.writing.playback",
    "write_text": "lfdtext.writing.playback",
    "DEFAULT_THRESHOLD": "lfdtext.writing.segmentation",
    "boundary_errors": "lfdtext.writing.segmentation",
    "difference_indicator": "lfdtext.writing.segmentation",
    "segment_strokes": "lfdtext.writing.segmentation",
    "STROKE_NAMES": "lfdtext.writing.strokes",
    "STROKE_TYPES": "lfdtext.writing.strokes",
    "StrokeLibrary": "lfdtext.writing.strokes",
    "classify_stroke": "lfdtext.writing.strokes",
    "stroke_extent": "lfdtext.writing.strokes",
}

__all__ = sorted(_LAZY)


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, globals())
