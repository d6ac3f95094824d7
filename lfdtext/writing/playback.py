"""From a teaching session to the robot writing: learning the library, planning, IK, animation.

:func:`learn_from_session` segments a session, hands each segment to its
character and stroke, and fits a :class:`~lfdtext.writing.strokes.StrokeLibrary`.
:func:`plan_writing` lays generated strokes out on the pad, joins them with
pen lifts and solves the inverse kinematics of the whole pen path;
:func:`write_text` does everything for the ``lfdtext write`` command.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Any, Iterator, Sequence

import numpy as np

from lfdtext.datasets import POEM_TAUGHT, load_hanzi_medians
from lfdtext.planar import min_jerk
from lfdtext.robot import IKError, default_pad, glyph_to_pad, iiwa, inverse_kinematics
from lfdtext.validation import check_float
from lfdtext.writing.composition import GeneratedCharacter, compose_character
from lfdtext.writing.demonstrations import (PenPath, TeachingSession, pen_path,
                                            poem_layout, synthesize_session)
from lfdtext.writing.layout import TextLayout, layout_text
from lfdtext.writing.segmentation import segment_strokes
from lfdtext.writing.strokes import StrokeLibrary, classify_stroke

__all__ = ["TaughtStrokes", "learn_from_session", "default_library", "WritingPlan",
           "plan_writing", "plan_pages", "iter_page_plans", "write_text"]


@dataclass
class TaughtStrokes:
    """Segmented strokes of a session, assigned to characters.

    Attributes
    ----------
    segments : list of (int, int)
    strokes : list of ndarray
        Each segment in its character's glyph frame.
    chars : list of str
    numbers : list of int
        Index of the stroke within its character.
    kinds : list of str
        Geometric type of the character's median for that stroke.
    durations : list of float
    """

    segments: list
    strokes: list
    chars: list
    numbers: list
    kinds: list
    durations: list

    def by_char(self, repeat: int = 0) -> dict[str, list[np.ndarray]]:
        """Strokes of each character from one repeat, in stroke order."""
        out: dict[str, list[np.ndarray]] = {}
        seen: dict[str, int] = {}
        for s, c, j in zip(self.strokes, self.chars, self.numbers):
            if j == 0:
                seen[c] = seen.get(c, -1) + 1
            if seen[c] == repeat:
                out.setdefault(c, []).append(s)
        return out


def learn_from_session(session: TeachingSession, *, threshold: float | None = None
                       ) -> TaughtStrokes:
    """Segment ``session`` by its pen lifts and give each stroke its character.

    Raises
    ------
    ValueError
        If the number of strokes found differs from the text's stroke count.
    """
    segs = segment_strokes(session.height, threshold)
    medians = {c: load_hanzi_medians(c) for c in dict.fromkeys(session.text)}
    plan = [(i, j) for _ in range(session.repeats) for i, c in enumerate(session.text)
            for j in range(len(medians[c]))]
    if len(segs) != len(plan):
        raise ValueError(f"found {len(segs)} strokes, but the text has {len(plan)}: "
                         "check the threshold")
    strokes, chars, nums, kinds, durs = [], [], [], [], []
    for (a, b), (i, j) in zip(segs, plan):
        c = session.text[i]
        strokes.append(session.glyph_stroke(a, b, i))
        chars.append(c)
        nums.append(j)
        kinds.append(classify_stroke(medians[c][j]))
        durs.append((b - a - 1) / session.rate)
    return TaughtStrokes(segs, strokes, chars, nums, kinds, durs)


def default_library(*, n_components: int = 20, repeats: int = 2, random_state: int = 0
                    ) -> tuple[StrokeLibrary, TaughtStrokes]:
    """The stroke library learned from the poem's first half (seeded teaching session)."""
    session = synthesize_session(POEM_TAUGHT, repeats=repeats, random_state=random_state)
    taught = learn_from_session(session)
    lib = StrokeLibrary(n_components, random_state=random_state).fit(
        taught.strokes, taught.kinds, taught.durations)
    return lib, taught


@dataclass
class WritingPlan:
    """Pen path on the pad and the joint trajectory that follows it.

    ``page`` (one entry per sample, or None for a single page) is the page
    the arm is writing or moving to; where it changes, the arm holds still
    clear of the pad while the sheet is changed.
    """

    path: PenPath
    positions: np.ndarray
    q: np.ndarray
    dt: float
    ik_error: float
    page: np.ndarray | None = None

    @property
    def pen_down(self) -> np.ndarray:
        """Whether the pen is on the pad at each sample (writing a stroke or resting on it)."""
        return self.path.label >= 0


def plan_writing(characters: Sequence[GeneratedCharacter], *, arm: Any = None, pad: Any = None,
                 char_size: float = 0.045, per_row: int = 5, rate: float = 50.0,
                 speed: float = 0.06, centres: Any = None) -> WritingPlan:
    """Lay generated characters out on the pad, add pen lifts and solve the IK.

    The pen stays perpendicular to the pad; the IK keeps joints inside their
    limits and starts each point from the previous solution (smooth joint paths).
    ``centres`` (n, 2), if given, places the character boxes (pad coordinates,
    m) instead of the rows of ``per_row``.
    """
    arm = iiwa() if arm is None else arm
    pad = default_pad() if pad is None else pad
    if centres is None:
        centres = poem_layout(len(characters), char_size, per_row)
    elif np.shape(centres) != (len(characters), 2):
        raise ValueError(f"centres must have shape ({len(characters)}, 2), got {np.shape(centres)}")
    uv = [glyph_to_pad(s, char_size, centres[i])
          for i, ch in enumerate(characters) for s in ch.strokes]
    path = pen_path(uv, rate=rate, speed=speed, rounding=0.0)
    world = pad.to_world(path.uv, path.height)
    q, err = inverse_kinematics(arm, world, axes=pad.pen_axis, return_errors=True)
    return WritingPlan(path, world, q, 1.0 / rate, float(np.max(err)))


def _unreachable(exc: IKError, where: str, layout: TextLayout, index: np.ndarray) -> IKError:
    """The IK failure restated with the page, line and character it happened at."""
    k = index[min(exc.index, len(index) - 1)]
    msg = (f"{where}: the pen cannot reach the pad at character {layout.chars[k]!r} "
           f"(page {layout.page[k] + 1}, line {layout.line[k] + 1}, box {layout.column[k] + 1}, "
           f"pad position {np.round(layout.centres[k] * 1000).astype(int).tolist()} mm); "
           f"move the pad closer or write smaller characters ({exc})")
    return IKError(msg, exc.index, exc.error)


def _sample_chars(characters: Sequence[GeneratedCharacter], idx: np.ndarray, layout: TextLayout,
                  rate: float, speed: float) -> np.ndarray:
    """For each sample of a page's pen path, the character (index into the layout) it belongs to."""
    uv = [glyph_to_pad(st, layout.char_size, layout.centres[i])
          for i in idx for st in characters[i].strokes]
    label = pen_path(uv, rate=rate, speed=speed, rounding=0.0).label
    owner = np.repeat(idx, [len(characters[i].strokes) for i in idx])
    k = np.where(label >= 0, label, len(owner))
    # a sample in the air belongs to the stroke that follows it (or, after the last, the last)
    k = np.minimum.accumulate(k[::-1])[::-1]
    return owner[np.minimum(k, len(owner) - 1)]


def plan_pages(characters: Sequence[GeneratedCharacter], layout: TextLayout, *, arm: Any = None,
               rate: float = 50.0, speed: float = 0.06, page_lift: float = 0.08,
               page_pause: float = 2.0) -> WritingPlan:
    """Plan a text laid out by :func:`~lfdtext.writing.layout.layout_text` over its pages.

    Each page is planned as :func:`plan_writing` plans one pad. Between two
    pages the pen rises ``page_lift`` m off the pad, the arm holds still for
    ``page_pause`` s (the sheet is changed), moves in joint space (a
    minimum-jerk move) to above the next page's first stroke and lowers the pen.

    Parameters
    ----------
    characters : sequence of GeneratedCharacter
        One per character of ``layout``, in its order.
    layout : TextLayout
    arm : Arm, optional
        Default :func:`~lfdtext.robot.model.iiwa`.
    rate : float, default 50
        Sampling rate (Hz) of the pen path and the joint path.
    speed : float, default 0.06
        Mean writing speed (m/s).
    page_lift : float, default 0.08
        Height (m) above the pad the pen rises to between pages.
    page_pause : float, default 2.0
        Time (s) the arm holds still, clear of the pad, while the sheet is changed.

    Returns
    -------
    WritingPlan
        With ``page`` set: the page each sample belongs to (from 0).

    Raises
    ------
    IKError (a ValueError)
        Naming the page, line and character the arm cannot reach.
    """
    parts = list(iter_page_plans(characters, layout, arm=arm, rate=rate, speed=speed,
                                 page_lift=page_lift, page_pause=page_pause))
    if len(parts) == 1:
        return parts[0]
    path = PenPath(np.arange(sum(len(w.q) for w in parts)) * (1.0 / rate),
                   np.vstack([w.path.uv for w in parts]),
                   np.concatenate([w.path.height for w in parts]),
                   np.concatenate([w.path.label for w in parts]))
    return WritingPlan(path, np.vstack([w.positions for w in parts]),
                       np.vstack([w.q for w in parts]), 1.0 / rate,
                       max(w.ik_error for w in parts), np.concatenate([w.page for w in parts]))


def iter_page_plans(characters: Sequence[GeneratedCharacter], layout: TextLayout, *,
                    arm: Any = None, rate: float = 50.0, speed: float = 0.06,
                    page_lift: float = 0.08, page_pause: float = 2.0) -> Iterator[WritingPlan]:
    """:func:`plan_pages` one page at a time: an iterator of one :class:`WritingPlan` per page.

    The plan of page ``p`` holds, in order, the change of sheet before it (the
    hold clear of the pad and the move to above its first stroke, from the
    second page on), its writing, and the rise of the pen after it (but for
    the last page). Laid end to end they are the plan :func:`plan_pages`
    returns, sample for sample; each starts and ends at rest, so that each
    can be re-timed on its own (:func:`~lfdtext.robot.timing.time_scale`),
    and only one page's plan is held at a time. The arguments are those of
    :func:`plan_pages` and are checked when the function is called; the
    inverse kinematics of a page is solved when the iterator reaches it.

    Yields
    ------
    WritingPlan
        With ``page`` set; its ``path.t`` counts from 0 and its stroke labels
        go on from those of the pages before.
    """
    if not isinstance(layout, TextLayout):
        raise TypeError(f"layout must be a TextLayout, got {type(layout).__name__}")
    rate = check_float(rate, "rate", minimum=0.0, strict_minimum=True)
    page_lift = check_float(page_lift, "page_lift", minimum=0.0)
    page_pause = check_float(page_pause, "page_pause", minimum=0.0)
    if len(characters) != len(layout.chars):
        raise ValueError(f"characters must have one entry per character of the layout "
                         f"({len(layout.chars)}), got {len(characters)}")
    arm = iiwa() if arm is None else arm
    return _page_parts(characters, layout, arm, rate, speed, page_lift, page_pause)


def _plan_page(characters: Sequence[GeneratedCharacter], layout: TextLayout, p: int, arm: Any,
               rate: float, speed: float) -> WritingPlan:
    """:func:`plan_writing` of page ``p`` alone; an IK failure names the page and character."""
    idx = layout.on_page(p)
    try:
        return plan_writing([characters[i] for i in idx], arm=arm, pad=layout.pad,
                            char_size=layout.char_size, rate=rate, speed=speed,
                            centres=layout.centres[idx])
    except IKError as exc:
        raise _unreachable(exc, f"page {p + 1}", layout,
                           _sample_chars(characters, idx, layout, rate, speed)) from None


def _lift_off(arm: Any, pad: Any, plan: WritingPlan, rate: float, page_lift: float) -> np.ndarray:
    """Joint path of the pen rising from the page's last point to ``page_lift`` above the pad."""
    s = min_jerk(np.linspace(0.0, 1.0, max(int(round(1.0 * rate)), 2)))[1:]
    h_end = float(plan.path.height[-1])
    up = plan.positions[-1] + np.outer(s * max(page_lift - h_end, 0.0), pad.normal)
    return inverse_kinematics(arm, up, q0=plan.q[-1], axes=pad.pen_axis)


def _page_change(arm: Any, pad: Any, q_from: np.ndarray, nxt: WritingPlan, rate: float,
                 page_lift: float, page_pause: float) -> np.ndarray:
    """Joint path of the hold at ``q_from``, the joint move and the descent onto the next page."""
    s = min_jerk(np.linspace(0.0, 1.0, max(int(round(1.0 * rate)), 2)))[1:]
    h_start = float(nxt.path.height[0])
    down = nxt.positions[0] + np.outer(s * max(page_lift - h_start, 0.0), pad.normal)
    # solved backwards, from the next page's first point up
    q_down = inverse_kinematics(arm, down, q0=nxt.q[0], axes=pad.pen_axis)[::-1]
    span = float(np.max(np.abs(q_down[0] - q_from)))
    n_joint = max(int(round((1.0 + 2.0 * span) * rate)), 2)
    q_move = q_from + np.outer(min_jerk(np.linspace(0.0, 1.0, n_joint))[1:-1], q_down[0] - q_from)
    q_hold = np.repeat(q_from[None, :], max(int(round(page_pause * rate)), 1), axis=0)
    return np.vstack([q_hold, q_move, q_down])


def _page_parts(characters: Sequence[GeneratedCharacter], layout: TextLayout, arm: Any,
                rate: float, speed: float, page_lift: float, page_pause: float
                ) -> Iterator[WritingPlan]:
    """The generator behind :func:`iter_page_plans` (arguments already checked)."""
    dt, pad, n_pages = 1.0 / rate, layout.pad, layout.n_pages
    n_strokes, q_lifted = 0, None
    for p in range(n_pages):
        plan = _plan_page(characters, layout, p, arm, rate, speed)
        label = np.where(plan.path.label >= 0, plan.path.label + n_strokes, -1)
        n_strokes += int(plan.path.label.max()) + 1
        if n_pages == 1:
            yield WritingPlan(plan.path, plan.positions, plan.q, dt, plan.ik_error,
                              np.zeros(len(plan.q), dtype=int))
            return
        qs, pos, labels = [plan.q], [plan.positions], [label]
        if q_lifted is not None:
            q_change = _page_change(arm, pad, q_lifted, plan, rate, page_lift, page_pause)
            qs.insert(0, q_change)
            pos.insert(0, arm.forward_kinematics(q_change)[0])
            labels.insert(0, np.full(len(q_change), -1))
        if p + 1 < n_pages:
            q_up = _lift_off(arm, pad, plan, rate, page_lift)
            q_lifted = q_up[-1]
            qs.append(q_up)
            pos.append(arm.forward_kinematics(q_up)[0])
            labels.append(np.full(len(q_up), -1))
        q, positions = np.vstack(qs), np.vstack(pos)
        uv, height = pad.to_pad(positions)
        path = PenPath(np.arange(len(q)) * dt, uv, height, np.concatenate(labels))
        yield WritingPlan(path, positions, q, dt, plan.ik_error, np.full(len(q), p))


def write_text(text: str, html: str | os.PathLike | None = None, *, library: StrokeLibrary | None = None,
               title: str | None = None, verbose: bool = False, char_size: float = 0.045,
               speed: float = 0.06) -> tuple[list[GeneratedCharacter], WritingPlan]:
    """Write ``text`` with the learned strokes; optionally save the robot's animation.

    Parameters
    ----------
    text : str
        Characters to write; a newline starts a new line and a space leaves a
        box empty (:func:`~lfdtext.writing.layout.layout_text`); punctuation
        without stroke data raises.
    html : path-like, optional
        Where to save the meshcat animation.
    library : StrokeLibrary, optional
        Default :func:`default_library`.
    char_size : float, default 0.045
        Side of a character box on the pad (m).
    speed : float, default 0.06
        Mean writing speed of the pen (m/s).

    Returns
    -------
    characters : list of GeneratedCharacter
    plan : WritingPlan
        The whole text, laid out by :func:`~lfdtext.writing.layout.layout_text`
        over as many pages as it needs (:func:`plan_pages`).

    Raises
    ------
    ValueError
        If a character has no stroke data in ``data/hanzi``; an
        :class:`~lfdtext.robot.ik.IKError` if the arm cannot reach a character.
    """
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"text must hold at least one character, got {text!r}")
    chars = [c for c in text if not c.isspace()]
    for c in dict.fromkeys(chars):
        load_hanzi_medians(c)  # raises a clear ValueError for characters without data
    t0 = time.perf_counter()
    if library is None:
        library, _ = default_library()
    if verbose:
        print(f"stroke library learned in {time.perf_counter() - t0:.1f} s")
    layout = layout_text(text, char_size=char_size)
    gen = [compose_character(c, library) for c in layout.chars]
    plan = plan_pages(gen, layout, speed=speed)
    if verbose:
        print(f"planned {plan.path.t[-1]:.1f} s of writing ({len(plan.q)} joint samples)")
    if html is not None:
        # lazy: the animation loads meshcat, which only `--html` needs
        from lfdtext.robot.animation import animate

        animate(iiwa(), plan.q, plan.dt, html, pad=default_pad(), title=title or "".join(chars))
    return gen, plan
