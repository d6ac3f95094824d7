"""The book's figure display (book_figure) and the interval every comparative reading uses."""
from __future__ import annotations

import struct
import zlib

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from scipy import stats

from lfdtext.experiments import book_figure, mean_interval, paired_difference
from lfdtext.experiments._display import MIN_TEXT_KEY, PX_PER_INCH


def _png_chunks(png: bytes) -> dict[str, str]:
    out, pos = {}, 8
    while pos < len(png):
        n, kind = struct.unpack(">I4s", png[pos:pos + 8])
        body = png[pos + 8:pos + 8 + n]
        if kind == b"tEXt":
            k, _, v = body.partition(b"\0")
            out[k.decode()] = v.decode()
        elif kind == b"zTXt":
            k, _, v = body.partition(b"\0")
            out[k.decode()] = zlib.decompress(v[1:]).decode()
        pos += 12 + n
    return out


def test_book_figure_is_a_2x_png_with_its_smallest_text_recorded():
    fig, ax = plt.subplots(figsize=(6.0, 3.0))
    ax.plot([0, 1], [0, 1])
    ax.set_xlabel("x", fontsize=12)
    ax.tick_params(labelsize=9)
    b = book_figure(fig)
    plt.close(fig)
    w, h = struct.unpack(">II", b.png[16:24])
    assert (w // 2, h // 2) == (b.width_px, b.height_px)
    assert b.width_px <= 6.0 * PX_PER_INCH  # the tight box only trims
    assert b.min_text_px == pytest.approx(9 * PX_PER_INCH / 72)
    assert float(_png_chunks(b.png)[MIN_TEXT_KEY]) == pytest.approx(b.min_text_px, abs=1e-3)
    data, meta = b._repr_mimebundle_()
    assert meta["image/png"]["width"] == b.width_px and "image/png" in data


def test_book_figure_refuses_text_too_small_in_the_column():
    fig, axes = plt.subplots(1, 5, figsize=(16, 3))   # shrunk to the column: 10 pt -> < 9 px
    with pytest.raises(ValueError, match="smallest text"):
        book_figure(fig)
    fig.set_size_inches(7, 3)                          # fits the column: 10 pt is 13.9 px
    assert book_figure(fig).shown_text_px >= 9
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(12, 3))
    ax.set_xlabel("x")
    wide = book_figure(fig, column_px=2000)            # a wider column does not shrink it
    plt.close(fig)
    assert wide.width_px < 2000 and wide.shown_text_px == pytest.approx(wide.min_text_px)
    narrow = book_figure(fig, column_px=600, min_text_px=5)
    assert narrow.shown_text_px == pytest.approx(narrow.min_text_px * 600 / narrow.width_px)


def test_book_figure_without_text_is_an_image():
    fig, ax = plt.subplots(figsize=(3, 2))
    ax.imshow(np.zeros((4, 4)))
    ax.set_axis_off()
    b = book_figure(fig)
    plt.close(fig)
    assert b.min_text_px == float("inf") and _png_chunks(b.png)[MIN_TEXT_KEY] == "inf"


def test_mean_interval_is_the_student_t_interval():
    rng = np.random.default_rng(3)
    for n in (10, 17, 40):
        x = rng.normal(2.0, 0.7, n)
        iv = mean_interval(x, level=0.9)
        lo, hi = stats.t.interval(0.9, n - 1, loc=x.mean(), scale=stats.sem(x))
        assert (iv.low, iv.high, iv.n) == (pytest.approx(lo), pytest.approx(hi), n)
        assert iv.excludes(hi + 1e-9) and not iv.excludes(x.mean())
    assert f"{mean_interval(np.arange(10.0)):.2f}" == "4.50 [2.33, 6.67]"


def test_readings_need_ten_draws_and_paired_draws():
    with pytest.raises(ValueError, match="at least 10 draws"):
        mean_interval([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="level"):
        mean_interval(np.arange(10.0), level=1.5)
    with pytest.raises(ValueError, match="same draws"):
        paired_difference(np.arange(10.0), np.arange(11.0))
    with pytest.raises(ValueError, match="values"):
        mean_interval([np.nan] * 10)
    a = np.array([1.0, 2, 3, 4, 5, 6, 7, 8, 9, 10])
    b = a + np.array([1.0, -1, 1, 1, 1, 1, 1, 1, 1, 1])
    d = paired_difference(a, b)
    assert d.a_lower == 9 and d.n == 10
    assert d.difference.mean == pytest.approx(np.mean(a - b))
