"""The measured teaching set: greedy set cover, stroke contexts, frequencies, the extended library."""
from __future__ import annotations

import itertools
import math
import warnings
from fractions import Fraction

import numpy as np
import pytest

from lfdtext.datasets import POEM_TAUGHT, load_hanzi_medians
from lfdtext.writing import StrokeLibrary, classify_stroke, library_cache
from lfdtext.writing.compound import HOOK, split_stroke
from lfdtext.writing.library_cache import CACHE_FILE, CACHE_FILES, cached_library
from lfdtext.writing.teaching import (LENGTH_EDGES, TeachingSet, choose_teaching_set,
                                      greedy_set_cover, learn_teaching_library,
                                      load_char_frequencies, medians_of, stroke_context,
                                      stroke_contexts, stroke_kinds, teaching_library,
                                      teaching_sessions)


# ---------------------------------------------------------------- greedy set cover

def brute_force_cover(sets: dict, costs: dict, universe: set) -> float:
    """The cheapest cover, by trying every subfamily."""
    keys = list(sets)
    best = math.inf
    for r in range(1, len(keys) + 1):
        for combo in itertools.combinations(keys, r):
            if universe <= set().union(*(sets[k] for k in combo)):
                best = min(best, sum(costs[k] for k in combo))
    return best


def reference_greedy(sets: dict, costs: dict, universe: set) -> list:
    """Chvátal's rule in plain Python with exact fractions (ties: first listed)."""
    left, chosen = set(universe), []
    while left:
        best, best_ratio = None, Fraction(-1)
        for k, s in sets.items():
            ratio = Fraction(len(left & s)) / Fraction(costs[k])
            if ratio > best_ratio:
                best, best_ratio = k, ratio
        chosen.append(best)
        left -= sets[best]
    return chosen


def harmonic(d: int) -> float:
    return sum(1.0 / i for i in range(1, d + 1))


def test_greedy_within_the_harmonic_bound_of_brute_force():
    """200 seeded random instances: a cover, within H(d) <= ln(d) + 1 of the optimum."""
    rng = np.random.default_rng(0)
    n_optimal = n_worse = 0
    for _ in range(200):
        n_elem, n_sets = int(rng.integers(3, 9)), int(rng.integers(2, 9))
        sets = {f"s{i}": set(rng.choice(n_elem, int(rng.integers(1, n_elem + 1)), replace=False).tolist())
                for i in range(n_sets)}
        universe = set().union(*sets.values())
        costs = {k: int(rng.integers(1, 6)) for k in sets}
        chosen = greedy_set_cover(sets, costs=costs, weights={e: 0.0 for e in universe})
        assert universe <= set().union(*(sets[k] for k in chosen))
        cost = sum(costs[k] for k in chosen)
        opt = brute_force_cover(sets, costs, universe)
        d = max(len(s) for s in sets.values())
        assert opt <= cost <= harmonic(d) * opt + 1e-9 <= (math.log(d) + 1) * opt + 1e-9
        # the same choices as the rule written out with exact ratios
        assert chosen == reference_greedy(sets, costs, universe)
        n_optimal += cost == opt
        n_worse += cost > opt
    # the bound is not vacuous here: greedy is often optimal, sometimes not
    assert n_optimal > 100 and n_worse > 0


def test_greedy_on_known_instances():
    # a partition: the only cover is every set
    sets = {"a": {1, 2}, "b": {3}, "c": {4, 5, 6}}
    assert sorted(greedy_set_cover(sets)) == ["a", "b", "c"]
    # one set holds everything and is the optimum
    sets = {"a": {1, 2}, "all": {1, 2, 3, 4}, "b": {3, 4}}
    assert greedy_set_cover(sets) == ["all"]
    # the classic case where greedy is not optimal: 3 sets against 2 (within H(4) * 2)
    sets = {"big": {1, 2, 3, 4}, "odd": {1, 3, 5}, "even": {2, 4, 6}}
    chosen = greedy_set_cover(sets)
    assert chosen[0] == "big" and len(chosen) == 3
    assert brute_force_cover(sets, dict.fromkeys(sets, 1), {1, 2, 3, 4, 5, 6}) == 2
    # costs change the choice: the big set costs more than the two others together
    assert sorted(greedy_set_cover(sets, costs={"big": 3, "odd": 1, "even": 1})) == ["even", "odd"]


def test_greedy_ties_weights_covered_and_universe():
    sets = {"x": {"a"}, "y": {"b"}}
    assert greedy_set_cover(sets, weights={"a": 0.1, "b": 0.9}) == ["y", "x"]
    assert greedy_set_cover(sets) == ["x", "y"]                 # equal weights: first listed
    assert greedy_set_cover(sets, covered={"a"}) == ["y"]
    assert greedy_set_cover(sets, universe={"a"}) == ["x"]
    assert greedy_set_cover(sets, covered={"a", "b"}) == []
    assert greedy_set_cover({}, universe=()) == []


def test_greedy_bad_inputs():
    with pytest.raises(ValueError, match="universe: no set holds"):
        greedy_set_cover({"x": {1}}, universe={1, 2})
    with pytest.raises(TypeError, match="sets must be a mapping"):
        greedy_set_cover([{1}])
    with pytest.raises(TypeError, match="costs must be a mapping"):
        greedy_set_cover({"x": {1}}, costs=[1])
    with pytest.raises(ValueError, match="costs must give every key"):
        greedy_set_cover({"x": {1}, "y": {2}}, costs={"x": 1})
    for bad in (0, -1, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="costs must be positive"):
            greedy_set_cover({"x": {1}}, costs={"x": bad})
    with pytest.raises(ValueError, match="weights must be non-negative"):
        greedy_set_cover({"x": {1}}, weights={1: -1.0})


# ---------------------------------------------------------------- kinds and contexts

def test_stroke_context_on_constructed_strokes():
    long_level = np.array([[100.0, 400.0], [500.0, 402.0], [900.0, 404.0]])
    assert stroke_context(long_level) == ("horizontal", 2, 0)
    short_down = np.array([[500.0, 600.0], [501.0, 520.0], [502.0, 450.0]])   # 150 units down
    assert stroke_context(short_down) == (classify_stroke(short_down), 0, 6)
    # the size bins' edges, in box units, along a straight right-down diagonal
    for share, size in ((LENGTH_EDGES[0] - 0.01, 0), (LENGTH_EDGES[0] + 0.01, 1),
                        (LENGTH_EDGES[1] + 0.01, 2)):
        L = share * 1024.0
        P = np.array([[100.0, 800.0], [100.0 + L / np.sqrt(2), 800.0 - L / np.sqrt(2)]])
        assert stroke_context(P)[1:] == (size, 7)
    # sector edges at +-22.5 degrees around the +x axis
    for deg, sector in ((22.4, 0), (22.6, 1), (-22.4, 0), (-22.6, 7), (180.0, 4), (-90.0, 6)):
        a = np.radians(deg)
        P = np.array([[512.0, 400.0], [512.0 + 300 * np.cos(a), 400.0 + 300 * np.sin(a)]])
        assert stroke_context(P)[2] == sector, deg
    with pytest.raises(ValueError, match="points"):
        stroke_context(np.zeros((1, 2)))


def test_stroke_kinds_against_the_classifier_and_the_splitter():
    for c in "你好学习写字":
        ref = load_hanzi_medians(c)
        assert stroke_kinds(c) == [classify_stroke(m) for m in ref]
        assert stroke_contexts(c, ref) == [stroke_context(m) for m in ref]
        for name, m in zip(stroke_kinds(c, compound=True), ref):
            sp = split_stroke(m)
            assert name.count("+") == len(sp.pieces) - 1
            assert name.endswith(HOOK) == (sp.hook and len(sp.pieces) > 1)
    # 习's first stroke (横折钩) is a horizontal, a vertical and a hook
    assert stroke_kinds("习", compound=True)[0] == f"horizontal+vertical+{HOOK}"
    with pytest.raises(ValueError, match="char"):
        stroke_kinds("ab")
    with pytest.raises(ValueError, match="no stroke data"):
        stroke_kinds("A")
    with pytest.raises(TypeError, match="compound"):
        stroke_kinds("一", compound=1)


def test_medians_of_equals_the_dataset_loader():
    got = medians_of("花学一")
    assert list(got) == list("花学一")
    for c, strokes in got.items():
        ref = load_hanzi_medians(c)
        assert len(strokes) == len(ref)
        for a, b in zip(strokes, ref):
            np.testing.assert_array_equal(a, b)
    assert medians_of("") == {}
    with pytest.raises(ValueError, match="no stroke data"):
        medians_of("一,")


# ---------------------------------------------------------------- the frequency list

def test_char_frequencies_file():
    chars, counts = load_char_frequencies()
    assert len(chars) == len(counts) == 7884 and len(set(chars)) == len(chars)
    assert np.all(counts > 0) and np.all(np.diff(counts) <= 0)
    # ties are sorted by code point
    for i in np.flatnonzero(np.diff(counts) == 0)[:200]:
        assert chars[i] < chars[i + 1]
    medians_of(chars)            # every listed character has stroke data
    top, top_counts = load_char_frequencies(3500)
    assert top == chars[:3500] and np.array_equal(top_counts, counts[:3500])
    # the most common characters of any Chinese frequency list
    assert set("一是不了人在有") <= set(chars[:10])
    for bad in (0, -3, 2.5, True):
        with pytest.raises((ValueError, TypeError), match="n"):
            load_char_frequencies(bad)


# ---------------------------------------------------------------- the teaching set

@pytest.fixture(scope="module")
def default_set() -> TeachingSet:
    return choose_teaching_set()


def test_default_set_covers_every_context(default_set):
    ts = default_set
    assert ts.chars == POEM_TAUGHT + ts.added and ts.taught == POEM_TAUGHT
    assert not set(ts.added) & set(POEM_TAUGHT) and set(ts.added) <= set(ts.common)
    assert len(ts.common) == 3500
    # coverage recomputed from the dataset loader and the context of each median
    held = set()
    for c in ts.chars:
        held.update(stroke_context(m) for m in load_hanzi_medians(c))
    assert set(ts.elements) <= held
    assert all(ts.covered_by[e] for e in ts.elements)
    # every element with at least min_share of the strokes is in the universe, the others not
    assert set(ts.elements) == {e for e, s in ts.share.items() if s >= 1e-4}
    assert abs(sum(ts.share.values()) - 1.0) < 1e-12
    assert ts.taught_share < ts.covered_share <= 1.0
    assert ts.n_strokes == sum(len(load_hanzi_medians(c)) for c in ts.chars)
    # greedy order: no added character is redundant when it is chosen
    seen = set().union(*(set(stroke_contexts(c)) for c in POEM_TAUGHT)) & set(ts.elements)
    for c in ts.added:
        new = (set(stroke_contexts(c)) & set(ts.elements)) - seen
        assert new, f"{c} adds nothing"
        seen |= new


def test_teaching_set_is_deterministic(default_set):
    again = choose_teaching_set()
    assert again.chars == default_set.chars and again.elements == default_set.elements


def test_types_alone_are_all_in_the_poem():
    ts = choose_teaching_set(context=False)
    assert ts.added == "" and ts.taught_share == pytest.approx(1.0)


def test_small_instance_against_brute_force():
    """The 12 most common characters, unit cost, from nothing: greedy against all 4,095 subfamilies."""
    ts = choose_teaching_set(12, taught="", cost="unit", min_share=0.0)
    sets = {c: set(stroke_contexts(c)) for c in ts.common}
    universe = set().union(*sets.values())
    assert set(ts.elements) == universe and ts.covered_share == pytest.approx(1.0)
    assert universe <= set().union(*(sets[c] for c in ts.added))
    # brute force: the smallest number of the characters that cover the universe
    opt = brute_force_cover(sets, dict.fromkeys(sets, 1), universe)
    d = max(len(s) for s in sets.values())
    assert opt <= len(ts.added) <= harmonic(d) * opt


def test_choose_teaching_set_bad_inputs():
    for kwargs, exc, match in (({"n_common": 0}, ValueError, "n_common"),
                               ({"n_common": 10**6}, ValueError, "n_common"),
                               ({"n_common": 3.5}, TypeError, "n_common"),
                               ({"min_share": 1.0}, ValueError, "min_share"),
                               ({"min_share": -0.1}, ValueError, "min_share"),
                               ({"cost": "time"}, ValueError, "cost"),
                               ({"taught": 5}, TypeError, "taught"),
                               ({"context": 1}, TypeError, "context"),
                               ({"taught": "一A"}, ValueError, "no stroke data")):
        with pytest.raises(exc, match=match):
            choose_teaching_set(**{"n_common": 30, **kwargs})


# ---------------------------------------------------------------- sessions and the library

def test_learned_library_counts_the_taught_kinds():
    chars = "乡乙引"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lib, taught = learn_teaching_library(chars, repeats=1, robot=False, per_page=2,
                                             n_components=5)
    kinds = [classify_stroke(m) for c in chars for m in load_hanzi_medians(c)]
    assert taught.chars == [c for c in chars for _ in load_hanzi_medians(c)]
    assert lib.counts_ == {k: kinds.count(k) for k in set(kinds)}
    sessions = teaching_sessions(chars, per_page=2, repeats=1, robot=False)
    assert [s.text for s in sessions] == ["乡乙", "引"]


def test_poem_library_by_name_is_the_default_library(poem_library):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = teaching_library("poem")[0]
    b = poem_library                                   # default_library()[0], learned apart
    assert a.counts_ == b.counts_
    for k in a.primitives_:
        np.testing.assert_allclose(a.primitives_[k].path, b.primitives_[k].path, atol=1e-12)


def test_sessions_and_library_bad_inputs():
    with pytest.raises(ValueError, match="chars"):
        teaching_sessions("")
    with pytest.raises(ValueError, match="no stroke data"):
        teaching_sessions("一A")
    with pytest.raises(ValueError, match="per_page"):
        teaching_sessions("一", per_page=0)
    with pytest.raises(ValueError, match="chars"):
        learn_teaching_library("")
    with pytest.raises(TypeError, match="poem_session"):
        learn_teaching_library("一", poem_session="一")
    with pytest.raises(ValueError, match="teach"):
        teaching_library("all")


# ---------------------------------------------------------------- the extended library in the cache

@pytest.fixture
def fake_teaching(monkeypatch):
    """A small library in place of the (slow) extended teaching; the calls are counted."""
    lib = StrokeLibrary(3, random_state=0).fit(load_hanzi_medians("三") + load_hanzi_medians("十"))
    calls = []

    def fake(teach, **settings):
        calls.append((teach, settings))
        return lib, None

    monkeypatch.setattr(library_cache, "teaching_library", fake)
    return calls


def test_extended_library_is_cached_beside_the_poem_one(tmp_path, fake_teaching):
    first = cached_library(tmp_path, teach="extended")
    assert len(fake_teaching) == 1 and fake_teaching[0][0] == "extended"
    assert sorted(p.name for p in tmp_path.iterdir()) == [CACHE_FILES["extended"]]
    assert CACHE_FILES["extended"] != CACHE_FILE and CACHE_FILES["poem"] == CACHE_FILE
    with warnings.catch_warnings():
        warnings.simplefilter("error")            # a valid cache is read without a warning
        second = cached_library(tmp_path, teach="extended")
    assert len(fake_teaching) == 1 and second.counts_ == first.counts_
    # another setting is another key: rebuilt, with a warning
    with pytest.warns(library_cache.LibraryCacheWarning, match="stale"):
        cached_library(tmp_path, teach="extended", random_state=1)
    assert len(fake_teaching) == 2
    with pytest.raises(ValueError, match="teach"):
        cached_library(tmp_path, teach="everything")


def test_medians_of_rejects_what_is_not_a_character():
    for bad in (["ab"], [5], ["一", None]):
        with pytest.raises(ValueError, match="single characters"):
            medians_of(bad)
