"""Strokes and pads as frames: task-parameterised models of writing.

A stroke is seen from two frames, one at its start point and one at its end
point, both turned along its chord (the vector from start to end) and, by
default, scaled by the chord's length. Frame ``j`` of a stroke with start
``p_0``, end ``p_1``, chord ``c = p_1 - p_0``, length ``ell = |c|`` and the
rotation ``R`` that turns the first axis onto ``c / ell`` is, for the
time-driven data ``[t, x, y]`` (Calinon, 2016),

.. math::

    A_j = \\operatorname{blockdiag}(1,\\ \\ell R), \\qquad b_j = (0, p_j),
    \\qquad j \\in \\{0, 1\\}.                                          \\tag{1}

In the start frame every repeat of a stroke type then runs from ``(0, 0)``
to ``(1, 0)``, in the end frame from ``(-1, 0)`` to ``(0, 0)``, whatever its
size and direction: repeats of different sizes share one shape, and the
spread of the repeats is measured relative to the stroke's size.
:func:`stroke_frames` builds (1); :func:`fit_stroke_model` learns one
time-driven :class:`lfdtext.tpgmm.TPGMR` from repeats of a stroke;
:class:`TPStrokeLibrary` holds one per stroke type, and
:func:`compose_character_tp` and :func:`compose_from_parts_tp` write
characters with them as :mod:`lfdtext.writing.composition` does with DMPs.

A writing pad is a frame too: :func:`pad_frame` maps pad coordinates
``(u, v, height)`` to the world, ``A = blockdiag(1, R_pad)``,
``b = (0, c_pad)`` (the pad's rotation and centre,
:class:`lfdtext.robot.workspace.WritingPad`).

References
----------
Calinon, S. (2016). A tutorial on task-parameterized movement learning and
retrieval. *Intelligent Service Robotics* 9(1), 1-29 (frames as ``(A, b)``,
time-driven TP-GMR).

Li, C., Yang, C. and Giannetti, C. (2019). Segmentation and generalisation
for writing skills transfer from humans to robots. *Cognitive Computation
and Systems* 1(1), 20-25 (the stroke types and the characters written).

The equation number (1) is this module's own. Book: chapter
:doc:`Strokes and pads as frames </notebooks/tp_writing>`, Eqs. :math:numref:`eq-tpw-frames`
and :math:numref:`eq-tpw-pad`.
"""
from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from lfdtext.align import dtw_align, resample, resample_arclength
from lfdtext.base import BaseEstimator, SaveLoadMixin, check_is_fitted
from lfdtext.datasets import load_hanzi_medians
from lfdtext.mixture import ConvergenceWarning
from lfdtext.persistence import SavedState, json_safe_params, save_metadata
from lfdtext.tpgmm import TPGMR, time_frames
from lfdtext.validation import check_array, check_float, check_int, check_random_state
from lfdtext.writing.composition import GeneratedCharacter, component_parts
from lfdtext.writing.strokes import FALLBACKS, STROKE_TYPES, check_strokes, classify_stroke

__all__ = ["SCALINGS", "ORIENTATIONS", "stroke_frames", "stroke_directions", "pad_frame", "fit_stroke_model", "TPStrokeLibrary",
           "compose_character_tp", "compose_from_parts_tp"]

#: How the stroke frames are scaled: by the chord's length, or not at all.
SCALINGS = ("chord", "none")
#: How the stroke frames are turned: along the stroke's own start and end
#: directions, or both along the chord.
ORIENTATIONS = ("tangent", "chord")


def _check_orientation(orientation: Any) -> str:
    if not isinstance(orientation, str) or orientation not in ORIENTATIONS:
        raise ValueError(f"orientation must be one of {list(ORIENTATIONS)}, got {orientation!r}")
    return orientation


def _frames_of(points: Sequence[np.ndarray], scaling: str, orientation: str
               ) -> tuple[np.ndarray, np.ndarray]:
    """Frames (N, 2, 3, 3), (N, 2, 3) of strokes given as point sequences."""
    p0 = np.stack([p[0] for p in points])
    p1 = np.stack([p[-1] for p in points])
    if orientation == "chord":
        return stroke_frames(p0, p1, scaling)
    d = [stroke_directions(p) for p in points]
    return stroke_frames(p0, p1, scaling, start_direction=np.stack([a for a, _ in d]),
                         end_direction=np.stack([e for _, e in d]))


def _check_scaling(scaling: Any) -> str:
    if not isinstance(scaling, str) or scaling not in SCALINGS:
        raise ValueError(f"scaling must be one of {list(SCALINGS)}, got {scaling!r}")
    return scaling


def _rotations(d: np.ndarray, name: str) -> np.ndarray:
    """Rotations (N, 2, 2) turning the first axis onto the directions ``d`` (N, 2)."""
    n = np.linalg.norm(d, axis=1)
    if np.any(n <= 1e-12 * np.maximum(np.abs(d).max(axis=1), 1.0)) or np.any(n <= 0):
        raise ValueError(f"{name} must be non-zero directions")
    cos, sin = d[:, 0] / n, d[:, 1] / n
    R = np.empty((len(d), 2, 2))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1] = cos, -sin, sin, cos
    return R


def stroke_directions(points: Any, fraction: float = 0.15) -> tuple[np.ndarray, np.ndarray]:
    """The directions in which a stroke leaves its start and reaches its end.

    The start direction is the vector from the first point to the point at
    ``fraction`` of the stroke's length, the end direction the vector from
    the point at ``1 - fraction`` of its length to the last point (measured
    along the polyline, so pauses and uneven sampling do not matter).

    Parameters
    ----------
    points : array_like of shape (n, 2)
    fraction : float, default 0.15

    Returns
    -------
    d_start, d_end : ndarray of shape (2,)

    Notes
    -----
    The directions of the frames of Eq. (1) with ``orientation="tangent"``;
    book: chapter :doc:`Strokes and pads as frames </notebooks/tp_writing>`, Eq.
    :math:numref:`eq-tpw-frames`.
    """
    P = check_array(points, "points", ndim=2, n_columns=2, min_rows=2)
    f = check_float(fraction, "fraction", minimum=0.0, maximum=0.5, strict_minimum=True)
    q = resample_arclength(P, progress=np.array([0.0, f, 1.0 - f, 1.0]))
    return q[1] - q[0], q[3] - q[2]


def stroke_frames(start: Any, end: Any, scaling: str = "chord", *,
                  start_direction: Any = None, end_direction: Any = None
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The start and end frames of strokes, Eq. (1), for time-driven data ``[t, x, y]``.

    Parameters
    ----------
    start, end : array_like of shape (2,) or (N, 2)
        Start and end points of one stroke or of ``N`` strokes.
    scaling : {"chord", "none"}, default "chord"
        Scale the frames by the chord's length (``"chord"``) or only turn
        them (``"none"``).
    start_direction, end_direction : array_like of shape (2,) or (N, 2), optional
        Turn the start (end) frame along this direction instead of the chord
        (e.g. the stroke's own directions, :func:`stroke_directions`).

    Returns
    -------
    A : ndarray of shape (2, 3, 3) or (N, 2, 3, 3)
        ``blockdiag(1, ell R)`` (or ``blockdiag(1, R)``) for the start frame
        and the end frame.
    b : ndarray of shape (2, 3) or (N, 2, 3)
        ``(0, start)`` and ``(0, end)``.

    Raises
    ------
    ValueError
        If a stroke ends where it starts (a chord of zero length has no
        direction), or the points are not finite 2-D points.

    Notes
    -----
    Implements Eq. (1) of :mod:`lfdtext.writing.tp_strokes`; book: chapter
    :doc:`Strokes and pads as frames </notebooks/tp_writing>`, eq. :math:numref:`eq-tpw-frames`.
    """
    scaling = _check_scaling(scaling)
    p0 = check_array(start, "start", ndim=(1, 2))
    p1 = check_array(end, "end", ndim=(1, 2))
    if p0.shape != p1.shape or p0.shape[-1] != 2:
        raise ValueError(f"start and end must both be (2,) or (N, 2) points, got {p0.shape} "
                         f"and {p1.shape}")
    single = p0.ndim == 1
    p0, p1 = np.atleast_2d(p0), np.atleast_2d(p1)
    c = p1 - p0
    ell = np.linalg.norm(c, axis=1)
    size = np.maximum(np.abs(p0).max(axis=1), np.abs(p1).max(axis=1))
    short = ell <= 1e-12 * np.maximum(size, 1.0)
    if np.any(short):
        i = int(np.flatnonzero(short)[0])
        raise ValueError(f"end must differ from start: stroke {i} has a chord of zero length")
    Ms = []
    for d, name in ((start_direction, "start_direction"), (end_direction, "end_direction")):
        if d is None:
            d = c
        else:
            d = np.atleast_2d(check_array(d, name, ndim=(1, 2)))
            if d.shape != c.shape:
                raise ValueError(f"{name} must have the shape of start, {p0.shape}, got {d.shape}")
        M = _rotations(d, name)
        if scaling == "chord":
            M = M * ell[:, None, None]
        Ms.append(M)
    A, b = time_frames(np.stack(Ms, axis=1), np.stack([p0, p1], axis=1))
    return (A[0], b[0]) if single else (A, b)


def pad_frame(pad: Any) -> tuple[np.ndarray, np.ndarray]:
    """A writing pad as a frame of time-driven tool paths ``[t, x, y, z]``.

    Parameters
    ----------
    pad : WritingPad
        Anything with a ``rotation`` (3, 3) (columns: the world directions
        of ``u``, ``v`` and the normal) and a ``centre`` (3,).

    Returns
    -------
    A : ndarray of shape (4, 4)
        ``blockdiag(1, R_pad)``.
    b : ndarray of shape (4,)
        ``(0, c_pad)``.

    Notes
    -----
    The local view ``A^{-1}([t, x] - b)`` of a tool position is its time and
    its pad coordinates ``(u, v, height)``, as
    :meth:`lfdtext.robot.workspace.WritingPad.to_pad` gives them. Implements the book's
    Eq. :math:numref:`eq-tpw-pad`, chapter
    :doc:`Strokes and pads as frames </notebooks/tp_writing>`.
    """
    R = getattr(pad, "rotation", None)
    c = getattr(pad, "centre", None)
    if R is None or c is None:
        raise TypeError(f"pad must be a WritingPad (with rotation and centre), got "
                        f"{type(pad).__name__}")
    R = check_array(R, "pad.rotation", ndim=2, n_columns=3)
    c = check_array(c, "pad.centre", ndim=1)
    if R.shape != (3, 3) or c.shape != (3,):
        raise ValueError(f"pad.rotation must be (3, 3) and pad.centre (3,), got {R.shape} "
                         f"and {c.shape}")
    return time_frames(R, c)


def _phase_repeats(strokes: Sequence[np.ndarray], n_points: int, align: bool) -> np.ndarray:
    """Repeats resampled to ``n_points`` in time and (optionally) aligned by DTW.

    Alignment is done on the normalised repeats (each turned and scaled so
    that it runs from (0, 0) to (1, 0)), which are then mapped back; returns
    the aligned repeats (M, n, 2).
    """
    S = [resample(s, n_points) for s in strokes]
    p0 = np.stack([s[0] for s in strokes])
    p1 = np.stack([s[-1] for s in strokes])
    A, _ = stroke_frames(p0, p1, "chord")
    M = A[:, 0, 1:, 1:]                                   # ell R, one per repeat
    normed = [np.linalg.solve(m, (s - a).T).T for s, m, a in zip(S, M, p0)]
    if align and len(normed) > 1:
        lengths = np.array([len(s) for s in strokes])
        ref = int(np.argsort(lengths)[len(lengths) // 2])
        normed = list(dtw_align(normed[ref], normed))
    return np.stack([z @ m.T + a for z, m, a in zip(normed, M, p0)])


def fit_stroke_model(strokes: Sequence[Any], *, n_components: int = 8, n_points: int = 60,
                     scaling: str = "chord", orientation: str = "tangent",
                     order: str = "gmr-then-product", align: bool = True, reg_covar: float = 1e-5,
                     random_state: Any = None) -> TPGMR:
    """A time-driven TP-GMR of one stroke from its repeats, with the frames (1).

    Every repeat is resampled to ``n_points`` evenly spaced in time, given
    the phase ``t`` in [0, 1] as input, optionally aligned to the repeat of
    median length by dynamic time warping (as
    :class:`lfdtext.writing.strokes.StrokeLibrary` does), and seen from its own start
    and end frames (:func:`stroke_frames`).

    Parameters
    ----------
    strokes : sequence of array_like, each (n_m, 2)
        Repeats of the stroke, as sampled in time (glyph units).
    n_components : int, default 8
        Components of the TP-GMM (at most ``n_points // 3`` are used).
    n_points : int, default 60
    scaling : {"chord", "none"}, default "chord"
    orientation : {"tangent", "chord"}, default "tangent"
        Turn the start and end frames along the repeat's own start and end
        directions (:func:`stroke_directions`), or both along its chord.
    order : {"gmr-then-product", "product-then-gmr"}, default "gmr-then-product"
        The order of :class:`lfdtext.tpgmm.TPGMR`.
    align : bool, default True
    reg_covar : float, default 1e-5
        Added to the frames' covariances, in local units (a fraction of the
        chord with ``scaling="chord"``, glyph units otherwise).
    random_state : None, int or numpy.random.Generator

    Returns
    -------
    TPGMR
        Fitted on ``[t, x, y]`` with ``in_dims=[0]``.

    Notes
    -----
    The frames are those of Eq. (1) of :mod:`lfdtext.writing.tp_strokes`;
    book: chapter :doc:`Strokes and pads as frames </notebooks/tp_writing>`, Eq.
    :math:numref:`eq-tpw-frames`.
    """
    if len(strokes) == 0:
        raise ValueError("strokes must hold at least one repeat")
    S = [check_array(s, f"strokes[{i}]", ndim=2, n_columns=2, min_rows=2)
         for i, s in enumerate(strokes)]
    n = check_int(n_points, "n_points", minimum=6)
    k = check_int(n_components, "n_components", minimum=1)
    scaling = _check_scaling(scaling)
    orientation = _check_orientation(orientation)
    reg = check_float(reg_covar, "reg_covar", minimum=0.0)
    paths = _phase_repeats(S, n, bool(align))
    t = np.linspace(0.0, 1.0, n)
    X = np.concatenate([np.broadcast_to(t[None, :, None], (len(S), n, 1)), paths], axis=2)
    A, b = _frames_of(S, scaling, orientation)
    model = TPGMR(min(k, max(1, n // 3)), in_dims=[0], order=order, init="time",
                  max_iter=200, tol=1e-5, reg_covar=reg, random_state=random_state)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        return model.fit(X, A, b)


def _mean_turns(strokes: Sequence[np.ndarray]) -> tuple[float, float]:
    """Circular mean of the angles from the chord to the start and end directions."""
    out = []
    for j in (0, 1):
        ang = []
        for s in strokes:
            d = stroke_directions(s)[j]
            c = s[-1] - s[0]
            ang.append(np.arctan2(c[0] * d[1] - c[1] * d[0], c @ d))
        out.append(float(np.arctan2(np.mean(np.sin(ang)), np.mean(np.cos(ang)))))
    return out[0], out[1]


def _generate(model: TPGMR, A: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    return model.predict(np.linspace(0.0, 1.0, n), A, b)


class TPStrokeLibrary(SaveLoadMixin, BaseEstimator):
    """One time-driven TP-GMR per stroke type, with start and end frames (1).

    The counterpart of :class:`lfdtext.writing.strokes.StrokeLibrary`: the same
    taught repeats, grouped by type, but instead of one mean path and a DMP
    per type, a TP-GMM over the repeats as seen from their start and end
    frames; a new stroke is the TP-GMR for the frames of its new start and
    end (:meth:`generate`).

    Parameters
    ----------
    n_components : int, default 8
    n_points : int, default 60
        Samples per repeat and per generated stroke.
    scaling : {"chord", "none"}, default "chord"
        Scale the frames by the stroke's chord length (see Eq. (1)).
    orientation : {"tangent", "chord"}, default "tangent"
        Turn the frames along the stroke's own start and end directions or
        along its chord (see :func:`fit_stroke_model`).
    order : {"gmr-then-product", "product-then-gmr"}, default "gmr-then-product"
    reg_covar : float, default 1e-5
    random_state : None, int or numpy.random.Generator

    Attributes
    ----------
    models_ : dict of str -> TPGMR
    counts_ : dict of str -> int
        Number of taught repeats of each type.
    turns_ : dict of str -> (float, float)
        Mean angle (rad, circular mean) from the chord to the start and to
        the end direction of the taught repeats of each type: the default
        directions of :meth:`generate`.

    Notes
    -----
    Each model is :func:`fit_stroke_model` on the repeats of its type;
    frames by :func:`stroke_frames`, Eq. (1) of
    :mod:`lfdtext.writing.tp_strokes`; book: chapter
    :doc:`Strokes and pads as frames </notebooks/tp_writing>`, eq. :math:numref:`eq-tpw-frames`.
    """

    def __init__(self, n_components: int = 8, *, n_points: int = 60, scaling: str = "chord",
                 orientation: str = "tangent", order: str = "gmr-then-product",
                 reg_covar: float = 1e-5,
                 random_state: int | np.random.Generator | None = None) -> None:
        self.n_components = n_components
        self.n_points = n_points
        self.scaling = scaling
        self.orientation = orientation
        self.order = order
        self.reg_covar = reg_covar
        self.random_state = random_state

    def fit(self, strokes: Sequence[Any], kinds: Sequence[str] | None = None
            ) -> "TPStrokeLibrary":
        """Group the taught strokes by type and fit one TP-GMR per type.

        Parameters
        ----------
        strokes : sequence of array_like, each (n_k, 2)
            Taught strokes in glyph units, sampled in time.
        kinds : sequence of str, optional
            Their types (default :func:`lfdtext.writing.strokes.classify_stroke`).

        Returns
        -------
        self
        """
        S, kinds = check_strokes(strokes, kinds)
        _check_scaling(self.scaling)
        _check_orientation(self.orientation)
        rng = check_random_state(self.random_state)
        self.models_: dict[str, TPGMR] = {}
        self.counts_: dict[str, int] = {}
        self.turns_: dict[str, tuple[float, float]] = {}
        for kind in STROKE_TYPES:
            members = [s for s, k in zip(S, kinds) if k == kind]
            if not members:
                continue
            self.models_[kind] = fit_stroke_model(
                members, n_components=self.n_components, n_points=self.n_points,
                scaling=self.scaling, orientation=self.orientation, order=self.order, reg_covar=self.reg_covar,
                random_state=rng)
            self.counts_[kind] = len(members)
            self.turns_[kind] = _mean_turns(members)
        return self

    # ------------------------------------------------------------ persistence
    _fitted_attribute = "models_"

    def save(self, path: str | os.PathLike, *, metadata: dict | None = None) -> Path:
        """Write the fitted library to an ``.npz`` file (no pickle) atomically,
        see :meth:`lfdtext.base.SaveLoadMixin.save`.

        Each type's TP-GMM is stored by its weights, per-frame means and
        covariances; the TP-GMRs are rebuilt from them on :meth:`load`, so
        the loaded library generates the same strokes.

        Parameters
        ----------
        path : str or path-like
        metadata : dict, optional
            Plain JSON values stored beside the parameters and returned by
            :meth:`load` as ``metadata_``.

        Returns
        -------
        pathlib.Path
            The file written.
        """
        return super().save(path, metadata=metadata)

    def _state(self, *, metadata: dict | None = None) -> tuple[dict[str, np.ndarray], dict]:
        meta = save_metadata(metadata)
        arrays: dict[str, np.ndarray] = {}
        models: dict[str, dict] = {}
        for kind, model in self.models_.items():
            state, models[kind] = model._state()
            arrays.update({f"{kind}.{name}": value for name, value in state.items()})
        params = {"estimator": json_safe_params(self.get_params()),
                  "kinds": list(self.models_), "counts": dict(self.counts_),
                  "turns": {k: [float(a), float(b)] for k, (a, b) in self.turns_.items()},
                  "models": models, "metadata": meta}
        return arrays, params

    @classmethod
    def _from_state(cls, state: SavedState) -> "TPStrokeLibrary":
        """The library of a file written by :meth:`save` (with ``metadata_``, the
        ``metadata`` given to :meth:`save`).

        Refuses unknown stroke types, counts or turns that are missing or not
        numbers, missing or unexpected arrays, or mixture parameters that are
        not a valid TP-GMM (see :meth:`lfdtext.tpgmm.TPGMR._from_state`).
        """
        params = state.params
        arrays = set(state.names())
        try:
            lib = state.build(cls, params["estimator"])
            kinds, counts, turns = params["kinds"], params["counts"], params["turns"]
            models, meta = params["models"], params["metadata"]
        except (KeyError, TypeError) as exc:
            raise ValueError(f"damaged parameters ({type(exc).__name__}: {exc})") from None
        if not isinstance(kinds, list) or not kinds or not set(kinds) <= set(STROKE_TYPES) \
                or len(set(kinds)) != len(kinds):
            raise ValueError("the stroke kinds must be a non-empty list of distinct "
                             f"types among {STROKE_TYPES}, got {kinds!r}")
        if not isinstance(counts, dict) or set(counts) != set(kinds) or not all(
                isinstance(c, int) and not isinstance(c, bool) and c >= 1
                for c in counts.values()):
            raise ValueError("counts must give a positive integer for each kind")
        if not isinstance(turns, dict) or set(turns) != set(kinds) or not all(
                isinstance(t, list) and len(t) == 2
                and all(isinstance(a, (int, float)) and not isinstance(a, bool)
                        and np.isfinite(a) for a in t) for t in turns.values()):
            raise ValueError("turns must give two finite angles for each kind")
        if not isinstance(models, dict) or set(models) != set(kinds):
            raise ValueError("the model parameters must be given for each kind")
        if not isinstance(meta, dict):
            raise ValueError("metadata must be a JSON object")
        expected = {f"{k}.{name}" for k in kinds for name in TPGMR._STATE_NAMES}
        if arrays != expected:
            raise ValueError(f"arrays {sorted(arrays ^ expected)} are missing "
                             "or unexpected")
        lib.models_, lib.counts_, lib.turns_ = {}, {}, {}
        for kind in kinds:
            try:
                model = TPGMR._from_state(state.sub(f"{kind}.", models[kind]))
            except (KeyError, TypeError, ValueError) as exc:
                raise ValueError(f"the model of {kind!r} is damaged "
                                 f"({type(exc).__name__}: {exc})") from None
            lib.models_[kind] = model
            lib.counts_[kind] = counts[kind]
            lib.turns_[kind] = (float(turns[kind][0]), float(turns[kind][1]))
        lib.metadata_ = dict(meta)
        return lib

    def model_for(self, kind: str) -> tuple[str, TPGMR]:
        """The type used for ``kind`` (itself, or the nearest taught one) and its model."""
        check_is_fitted(self, "models_")
        if kind not in STROKE_TYPES:
            raise ValueError(f"kind must be one of {STROKE_TYPES}, got {kind!r}")
        for k in (kind, *FALLBACKS[kind]):
            if k in self.models_:
                return k, self.models_[k]
        k = next(iter(self.models_))
        return k, self.models_[k]

    def generate(self, kind: str, start: Any, end: Any, start_direction: Any = None,
                 end_direction: Any = None) -> np.ndarray:
        """A stroke of type ``kind`` from ``start`` to ``end`` (glyph units); (n_points, 2).

        With ``orientation="tangent"`` the frames are turned along
        ``start_direction`` and ``end_direction``; a direction not given is
        the new chord turned by the type's mean turn (``turns_``).
        """
        used, model = self.model_for(kind)
        if self.orientation == "chord":
            start_direction = end_direction = None
        elif start_direction is None or end_direction is None:
            c = check_array(end, "end", ndim=1) - check_array(start, "start", ndim=1)
            a0, a1 = self.turns_[used]
            if start_direction is None:
                start_direction = _rotations(np.array([[np.cos(a0), np.sin(a0)]]), "turn")[0] @ c
            if end_direction is None:
                end_direction = _rotations(np.array([[np.cos(a1), np.sin(a1)]]), "turn")[0] @ c
        A, b = stroke_frames(start, end, self.scaling, start_direction=start_direction,
                             end_direction=end_direction)
        return _generate(model, A, b, self.n_points)

    def generate_like(self, kind: str, points: Any) -> np.ndarray:
        """A stroke of type ``kind`` in the frames of the stroke ``points`` (its start,
        end and, with ``orientation="tangent"``, its start and end directions)."""
        P = check_array(points, "points", ndim=2, n_columns=2, min_rows=2)
        _, model = self.model_for(kind)
        A, b = _frames_of([P], self.scaling, self.orientation)
        return _generate(model, A[0], b[0], self.n_points)


def compose_character_tp(char: str, library: TPStrokeLibrary,
                         medians: Sequence[Any] | None = None) -> GeneratedCharacter:
    """Write ``char`` with TP-GMR strokes, one per stroke of its medians.

    As :func:`lfdtext.writing.composition.compose_character` (one primitive per stroke),
    but every stroke is the TP-GMR of its type for the frames of the
    median's start and end (:meth:`TPStrokeLibrary.generate_like`).

    Returns
    -------
    GeneratedCharacter
        With ``method="tp-gmr"``.
    """
    if not isinstance(library, TPStrokeLibrary):
        raise TypeError(f"library must be a TPStrokeLibrary, got {type(library).__name__}")
    ref = load_hanzi_medians(char) if medians is None else [
        check_array(m, f"medians[{i}]", ndim=2, n_columns=2, min_rows=2)
        for i, m in enumerate(medians)]
    strokes, kinds = [], []
    for m in ref:
        kind, _ = library.model_for(classify_stroke(m))
        strokes.append(library.generate_like(kind, m))
        kinds.append(kind)
    return GeneratedCharacter(char, strokes, kinds, ref, "tp-gmr")


def compose_from_parts_tp(char: str, repeats: Sequence[dict],
                          parts: Sequence[tuple[str, Sequence[int], Sequence[int]]] | None = None,
                          *, n_components: int = 8, n_points: int = 60,
                          scaling: str = "chord", orientation: str = "tangent",
                          random_state: Any = None
                          ) -> GeneratedCharacter:
    """Write ``char`` from components of taught characters, with TP-GMR strokes.

    Each source stroke is learned as a TP-GMR from all its taught repeats
    (:func:`fit_stroke_model`). As in
    :func:`lfdtext.writing.composition.compose_from_parts`, the component (of the first
    repeat) is mapped onto the bounding box of the target component by a
    per-axis scaling ``a`` and a shift; here the map acts on the stroke's
    frames: the first repeat's frames ``(A_j, b_j)`` become
    ``(blockdiag(1, diag(a)) A_j, (0, a * (p_j - lo) + lo'))``, frames that
    scale unequally along the two axes (general invertible ``A``).

    Parameters
    ----------
    char : str
    repeats : sequence of dict of str -> list of ndarray
        The taught strokes of each source character, one dict per repeat
        (as :meth:`lfdtext.writing.playback.TaughtStrokes.by_char` gives them).
    parts : sequence of (source char, source strokes, target strokes), optional
        Default :data:`lfdtext.writing.composition.COMPONENT_REUSE` ``[char]``.
    n_components, n_points, scaling, orientation, random_state
        As for :func:`fit_stroke_model`.

    Returns
    -------
    GeneratedCharacter
        With ``method="parts (tp-gmr)"``.
    """
    ref = load_hanzi_medians(char)
    parts = component_parts(char, parts)
    if isinstance(repeats, dict) or len(repeats) == 0 or not all(
            isinstance(r, dict) for r in repeats):
        raise TypeError("repeats must be a non-empty sequence of dicts (character -> strokes), "
                        "one per repeat")
    rng = check_random_state(random_state)
    strokes: list = [None] * len(ref)
    for src, s_idx, t_idx in parts:
        if any(src not in r for r in repeats):
            raise ValueError(f"repeats: some repeat has no strokes of {src!r}")
        if len(s_idx) != len(t_idx):
            raise ValueError(f"parts: {src!r} gives {len(s_idx)} strokes for {len(t_idx)} targets")
        if max(s_idx) >= min(len(r[src]) for r in repeats) or max(t_idx) >= len(ref):
            raise ValueError(f"parts: stroke index out of range for {src!r} or {char!r}")
        first = [check_array(repeats[0][src][i], f"repeats[0][{src!r}][{i}]", ndim=2,
                             n_columns=2, min_rows=2) for i in s_idx]
        target = [ref[i] for i in t_idx]
        s_lo, s_hi = np.min(np.vstack(first), 0), np.max(np.vstack(first), 0)
        t_lo, t_hi = np.min(np.vstack(target), 0), np.max(np.vstack(target), 0)
        a = (t_hi - t_lo) / np.maximum(s_hi - s_lo, 1e-9)
        D = np.diag(np.concatenate([[1.0], a]))
        for i, P, ti in zip(s_idx, first, t_idx):
            model = fit_stroke_model([r[src][i] for r in repeats], n_components=n_components,
                                     n_points=n_points, scaling=scaling,
                                     orientation=orientation, random_state=rng)
            A, b = _frames_of([P], scaling, orientation)
            A, b = A[0], b[0]
            A_new = D @ A
            b_new = b.copy()
            b_new[:, 1:] = (b[:, 1:] - s_lo) * a + t_lo
            strokes[ti] = _generate(model, A_new, b_new, n_points)
    missing = [i for i, s in enumerate(strokes) if s is None]
    if missing:
        raise ValueError(f"parts leave strokes {missing} of {char!r} unwritten")
    return GeneratedCharacter(char, strokes, ["part"] * len(ref), ref, "parts (tp-gmr)")
