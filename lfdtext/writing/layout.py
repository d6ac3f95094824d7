"""A text laid out on the writing pad: characters in lines, lines on pages.

The pad holds ``per_line`` character boxes side by side and ``lines_per_page``
lines, both counted from the pad's size less a paper margin, the box side
and the pitch (box side plus the gap between boxes). A text longer than a
line wraps onto the next; a newline in the text starts a new line; a space
leaves one box empty; when the page is full, writing goes on on a fresh page
(the same pad, a new sheet). Each page's block of lines is centred on the
pad, so that a short text sits in the pad's middle, where the arm is most at
ease, and a full page fills it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lfdtext.robot.workspace import WritingPad, default_pad
from lfdtext.validation import check_float

__all__ = ["TextLayout", "layout_text"]


@dataclass
class TextLayout:
    """Where each character of a text is written.

    Attributes
    ----------
    chars : list of str
        The characters to write (no whitespace), in writing order.
    centres : ndarray of shape (n, 2)
        Pad coordinates (m) of each character's box centre.
    page, line, column : ndarray of int, shape (n,)
        Page (from 0), line on the page (from 0, top down) and box in the line
        (from 0, left to right) of each character.
    char_size : float
        Side of a character box (m).
    pitch : float
        Distance (m) between the centres of neighbouring boxes.
    per_line, lines_per_page : int
        Boxes in a full line and lines on a full page.
    pad : WritingPad
    """

    chars: list
    centres: np.ndarray
    page: np.ndarray
    line: np.ndarray
    column: np.ndarray
    char_size: float
    pitch: float
    per_line: int
    lines_per_page: int
    pad: WritingPad

    @property
    def n_pages(self) -> int:
        """Number of pages the text needs."""
        return int(self.page.max()) + 1 if len(self.page) else 0

    def boxes(self) -> np.ndarray:
        """Each character's box ``(u_min, v_min, u_max, v_max)`` on the pad (m), shape (n, 4)."""
        h = self.char_size / 2
        return np.column_stack([self.centres - h, self.centres + h])

    def on_page(self, page: int) -> np.ndarray:
        """Indices of the characters written on ``page``."""
        return np.flatnonzero(self.page == page)


def layout_text(text: str, *, pad: WritingPad | None = None, char_size: float = 0.045,
                pitch: float = 1.15, margin: float = 0.01) -> TextLayout:
    """Lay ``text`` out in lines and pages on the pad.

    Parameters
    ----------
    text : str
        Characters to write; ``"\\n"`` starts a new line, any other whitespace
        leaves one box empty.
    pad : WritingPad, optional
        Default :func:`~lfdtext.robot.workspace.default_pad`.
    char_size : float, default 0.045
        Side of a character box (m).
    pitch : float, default 1.15
        Distance between neighbouring box centres, in box sides (>= 1).
    margin : float, default 0.01
        Blank border (m) kept along each edge of the pad.

    Returns
    -------
    TextLayout

    Raises
    ------
    ValueError
        If ``text`` holds no character, or a box does not fit on the pad.
    """
    if not isinstance(text, str):
        raise TypeError(f"text must be a str, got {type(text).__name__}")
    if not text.strip():
        raise ValueError(f"text must hold at least one character, got {text!r}")
    pad = default_pad() if pad is None else pad
    if not isinstance(pad, WritingPad):
        raise TypeError(f"pad must be a WritingPad, got {type(pad).__name__}")
    char_size = check_float(char_size, "char_size", minimum=0.0, strict_minimum=True)
    pitch = check_float(pitch, "pitch", minimum=1.0)
    margin = check_float(margin, "margin", minimum=0.0)
    width, height = pad.size[0] - 2 * margin, pad.size[1] - 2 * margin
    if char_size > min(width, height):
        raise ValueError(f"char_size {char_size:g} m does not fit on the pad "
                         f"({pad.size[0]:g} x {pad.size[1]:g} m less a margin of {margin:g} m "
                         "on each side)")
    step = pitch * char_size
    per_line = int(np.floor((width - char_size) / step + 1e-9)) + 1
    per_page = int(np.floor((height - char_size) / step + 1e-9)) + 1

    # the grid cell of each character: (line of the whole text, column)
    cells, chars, row, col = [], [], 0, 0
    for c in text:
        if c == "\n":
            row, col = row + 1, 0
            continue
        if col == per_line:
            row, col = row + 1, 0
        if not c.isspace():
            cells.append((row, col))
            chars.append(c)
        col += 1
    if not chars:
        raise ValueError(f"text must hold at least one character, got {text!r}")
    grid = np.array(cells)
    page, line, column = grid[:, 0] // per_page, grid[:, 0] % per_page, grid[:, 1]
    centres = np.empty((len(chars), 2))
    last = int(page.max())
    for p in range(last + 1):
        k = page == p
        if p < last:
            cols, rows = per_line, per_page   # a full page fills the pad
        else:
            cols, rows = int(column[k].max()) + 1, int(line[k].max()) + 1
        centres[k, 0] = (column[k] - (cols - 1) / 2.0) * step
        centres[k, 1] = ((rows - 1) / 2.0 - line[k]) * step
    return TextLayout(chars, centres, page, line, column, char_size, step,
                      per_line, per_page, pad)
