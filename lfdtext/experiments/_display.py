"""How the book shows a figure: a 2x PNG sized for the text column, legible or refused.

A chapter glues ``book_figure(fig)`` and places it with MyST's
``{glue:figure}`` directive, which gives it a number, a caption and an alt
text. The PNG is drawn at twice the resolution it is shown at (sharp on
high-density screens) and carries, in a PNG text chunk, the size of its
smallest text in CSS pixels at its natural width, so that the browser check
can compute the size the reader sees from the width the page gives it.
"""
from __future__ import annotations

import base64
import io
import struct
from typing import Any

__all__ = ["BookFigure", "book_figure", "COLUMN_PX", "MIN_TEXT_PX", "PX_PER_INCH",
           "MIN_TEXT_KEY"]

#: Width of the book's text column at a 1400-px window (CSS pixels).
COLUMN_PX = 784
#: Smallest text the book shows, in CSS pixels as rendered in that column.
MIN_TEXT_PX = 9.0
#: CSS pixels per inch of figure size at a figure's natural width.
PX_PER_INCH = 100
#: PNG text key holding the smallest text size (CSS px at natural width).
MIN_TEXT_KEY = "lfdtext-min-text-px"
_SCALE = 2  # device pixels per CSS pixel


def _visible_texts(fig: Any) -> list[Any]:
    from matplotlib.text import Text

    fig.draw_without_rendering()  # tick labels get their text when drawn
    return [t for t in fig.findobj(Text)
            if t.get_visible() and t.get_text().strip()
            and (t.axes is None or t.axes.get_visible())]


def _png_size(png: bytes) -> tuple[int, int]:
    if png[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("book_figure: matplotlib did not write a PNG")
    return struct.unpack(">II", png[16:24])


class BookFigure:
    """A matplotlib figure as the book shows it (see :func:`book_figure`).

    Attributes
    ----------
    png : bytes
        The image at ``2 * PX_PER_INCH`` pixels per inch, tight bounding box.
    width_px, height_px : int
        Its natural size in CSS pixels (half its pixel size).
    min_text_px : float
        Its smallest text in CSS pixels at the natural size (infinite for a
        figure without text, such as a rendered image).
    shown_text_px : float
        The same as shown in the text column (narrowed to ``COLUMN_PX``).
    """

    def __init__(self, fig: Any, *, column_px: int = COLUMN_PX,
                 min_text_px: float = MIN_TEXT_PX) -> None:
        texts = _visible_texts(fig)
        small = min(texts, key=lambda t: t.get_fontsize()) if texts else None
        # a figure without text (a rendered image) has nothing to read small
        self.min_text_px = (small.get_fontsize() * PX_PER_INCH / 72 if small is not None
                            else float("inf"))
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=_SCALE * PX_PER_INCH, bbox_inches="tight",
                    metadata={MIN_TEXT_KEY: f"{self.min_text_px:.3f}"})
        self.png = buf.getvalue()
        w, h = _png_size(self.png)
        self.width_px, self.height_px = w // _SCALE, h // _SCALE
        self.shown_text_px = self.min_text_px * min(1.0, column_px / self.width_px)
        if small is not None and self.shown_text_px < min_text_px:
            raise ValueError(
                f"fig: its smallest text ({small.get_text()[:30]!r}, "
                f"{small.get_fontsize():.1f} pt) would show at "
                f"{self.shown_text_px:.1f} px in a {column_px}-px column; at least "
                f"{min_text_px:g} px is needed: enlarge the font or narrow the figure "
                f"(now {self.width_px} px wide)")

    def _repr_mimebundle_(self, include: Any = None, exclude: Any = None
                          ) -> tuple[dict[str, str], dict[str, dict[str, int]]]:
        data = {"image/png": base64.b64encode(self.png).decode("ascii"),
                "text/plain": f"<figure {self.width_px}x{self.height_px} px>"}
        meta = {"image/png": {"width": self.width_px, "height": self.height_px}}
        return data, meta


def book_figure(fig: Any, **kwargs: Any) -> BookFigure:
    """``fig`` as the book shows it: a 2x PNG at its natural width, its text checked.

    Raises a ValueError when the figure's smallest text would show below
    :data:`MIN_TEXT_PX` CSS pixels in the text column (a figure wider than the
    column is narrowed to it, and its text with it).

    Parameters
    ----------
    fig : matplotlib Figure
    column_px : int, default :data:`COLUMN_PX`
    min_text_px : float, default :data:`MIN_TEXT_PX`
    """
    return BookFigure(fig, **kwargs)
