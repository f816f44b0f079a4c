"""Canonical strings, families and histograms of mapping words (README, *Statuses and structures*)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wedgemc.classify import (
    CAPTURE_LABELS,
    canonical_structure,
    label_histogram,
    minimal_rotation,
    minimal_rotation_index,
    parse_structure,
    structure_family,
)

# (application-order word, canonical string, family); from README, *Statuses and structures*, and tests/data.
EXAMPLES = [
    ([0, 3, 4] + [5] * 20 + [6], "P_{65^20 430}", "P_{65^n 430}"),
    ([0, 1, 2], "P_{210}", "P_{210}"),
    ([0, 1, 0, 2], "P_{2010}", "P_{2010}"),
    ([1, 2], "P_{21}", "P_{21}"),
    ([5], "P_{5}", "P_{5}"),
    ([5, 5], "P_{5^2}", "P_{5^2}"),
    ([5] * 6, "P_{5^6}", "P_{5^6}"),
    ([5] * 17 + [6, 3, 4], "P_{65^17 43}", "P_{65^n 43}"),
    ([5] * 8 + [7, 4], "P_{75^8 4}", "P_{75^n 4}"),
    ([5] * 9 + [6, 0, 2, 0, 3, 4], "P_{65^9 43020}", "P_{65^n 43020}"),
    ([5] * 6 + [6, 0, 2, 0, 3, 4], "P_{65^6 43020}", "P_{65^n 43020}"),
    ([2, 0, 1], "P_{210}", "P_{210}"),
    ([2, 1], "P_{21}", "P_{21}"),
    ([4] + [5] * 14 + [6, 3], "P_{65^14 43}", "P_{65^n 43}"),
]

labels = st.integers(min_value=0, max_value=7)
words = st.lists(labels, min_size=1, max_size=60)


def rotations(word):
    return [tuple(word[i:] + word[:i]) for i in range(len(word))]


@pytest.mark.parametrize(("word", "canonical", "family"), EXAMPLES)
def test_examples(word, canonical, family):
    assert canonical_structure(word) == canonical
    assert structure_family(word) == family


def test_accepts_numpy_arrays():
    word = np.array([5] * 17 + [6, 3, 4], dtype=np.int32)
    assert canonical_structure(word) == "P_{65^17 43}"
    assert structure_family(word) == "P_{65^n 43}"


def test_single_capture_impact_is_folded():
    # One impact, then capture: the run of 5 has length 1 and still becomes 5^n.
    assert canonical_structure([3, 4, 5, 6]) == "P_{6543}"
    assert structure_family([3, 4, 5, 6]) == "P_{65^n 43}"


def test_pure_impact_runs_keep_exponents():
    assert structure_family([5, 5, 5]) == "P_{5^3}"
    # A run of 5 followed by something that is not a capture label keeps its count.
    assert structure_family([5, 5, 4, 2]) == "P_{45^2 2}"


def test_empty_word():
    assert canonical_structure([]) == "P_{}"
    assert structure_family([]) == "P_{}"
    assert parse_structure("P_{}") == []


def test_labels_must_be_digits():
    with pytest.raises(ValueError, match="word"):
        canonical_structure([1, 12])
    with pytest.raises(ValueError, match="word"):
        structure_family([-1])


def test_exponent_spacing():
    # Two exponent runs in a row: space after each except the last before '}'.
    assert canonical_structure([5, 5, 6, 6, 1, 1]) == "P_{6^2 5^2 1^2}"
    assert canonical_structure([1, 1, 2]) == "P_{21^2}"
    assert canonical_structure([2, 2, 1]) == "P_{2^2 1}"


@pytest.mark.parametrize(
    "bad",
    ["65^20 430", "P_{5^}", "P_{5^1}", "P_{5^2 }", "P_{5^24}x", "P_{5^n 4}", "NM", "{5:3}", "P_{5^2  4}", "P_{a}"],
)
def test_parse_rejects_malformed(bad):
    with pytest.raises(ValueError):
        parse_structure(bad)


def test_parse_examples():
    assert parse_structure("P_{65^3 430}") == [6, 5, 5, 5, 4, 3, 0]
    assert parse_structure("P_{5^12}") == [5] * 12


@given(st.lists(labels, min_size=0, max_size=120))
def test_minimal_rotation_matches_brute_force(seq):
    expected = min(rotations(seq)) if seq else ()
    assert minimal_rotation(seq) == expected
    if seq:
        # The smallest index among equal rotations (power words have several).
        assert minimal_rotation_index(seq) == rotations(seq).index(expected)


@given(st.lists(st.integers(0, 2), min_size=1, max_size=30), st.integers(1, 6))
def test_minimal_rotation_of_powers(unit, power):
    seq = unit * power
    assert minimal_rotation(seq) == min(rotations(seq))
    assert minimal_rotation_index(seq) == rotations(seq).index(min(rotations(seq)))


@given(words, st.integers(min_value=0, max_value=1000))
def test_canonical_invariant_under_rotation(word, shift):
    k = shift % len(word)
    rotated = word[k:] + word[:k]
    assert canonical_structure(rotated) == canonical_structure(word)
    assert structure_family(rotated) == structure_family(word)


@given(words)
def test_canonical_determines_word_up_to_rotation(word):
    parsed = parse_structure(canonical_structure(word))
    assert tuple(parsed[::-1]) in rotations(word)


@given(words, words)
def test_equal_canonical_iff_rotation(a, b):
    same = canonical_structure(a) == canonical_structure(b)
    assert same == (tuple(b) in rotations(a))


def _capture_runs(word):
    """(rotation offset, runs) with each maximal cyclic run of 5 as [start, length, captured]."""
    n = len(word)
    if all(v == 5 for v in word):
        return 0, []
    off = next(i for i in range(n) if word[i - 1] != 5)
    rot = word[off:] + word[:off]
    runs, i = [], 0
    while i < n:
        if rot[i] != 5:
            i += 1
            continue
        j = i
        while rot[j] == 5:
            j += 1
        runs.append([i, j - i, rot[j] in CAPTURE_LABELS])
        i = j
    return off, runs


def _rebuild(word, new_counts):
    off, runs = _capture_runs(word)
    rot = word[off:] + word[:off]
    out, i, r = [], 0, 0
    while i < len(rot):
        if r < len(runs) and runs[r][0] == i:
            start, length, captured = runs[r]
            out.extend([5] * (new_counts[r] if captured else length))
            i += length
            r += 1
        else:
            out.append(rot[i])
            i += 1
    return out


@given(words, st.lists(st.integers(min_value=1, max_value=40), min_size=60, max_size=60))
def test_family_invariant_under_chatter_counts(word, counts):
    changed = _rebuild(word, counts)
    assert structure_family(changed) == structure_family(word)


@given(st.lists(st.integers(1, 30), min_size=1, max_size=4), st.lists(st.sampled_from([0, 1, 3, 6, 7]), min_size=4, max_size=4))
def test_family_of_chatter_words(counts, captures):
    # Physical-looking words: [4, 5^k, capture label, ...]; every chatter exponent folds.
    word = []
    for k, c in zip(counts, captures):
        word += [4] + [5] * k + [c]
    family = structure_family(word)
    assert "5^n" in family
    assert re.search(r"5\^\d", family) is None
    assert family.count("5^n") == len(counts)


def _replace_capture_exponents(canonical):
    """The literal rule of README, *Statuses and structures* applied to a canonical string (composition order)."""
    tokens = re.findall(r"(\d)(?:\^(\d+))? ?", canonical[3:-1])
    out = []
    for i, (label, exponent) in enumerate(tokens):
        # In composition order, the label *after* a run in application order is the one
        # written *before* it (cyclically).
        prev_label = int(tokens[i - 1][0])
        if label == "5" and prev_label in CAPTURE_LABELS:
            out.append(("5", "n"))
        else:
            out.append((label, exponent))
    text = "".join(f"{lab}^{exp} " if exp else lab for lab, exp in out)
    return "P_{" + text.rstrip(" ") + "}"


@given(words)
def test_family_is_canonical_with_capture_exponents_replaced(word):
    # Where the smallest label occurs once (every validation case), the rotation cannot
    # depend on chatter counts and the family is literally the canonical string with
    # the capture exponents replaced by n.
    if word.count(min(word)) != 1:
        return
    assert structure_family(word) == _replace_capture_exponents(canonical_structure(word))


def test_label_histogram_format():
    assert label_histogram([5] * 199 + [4] * 3) == "{4:3, 5:199}"
    assert label_histogram(np.array([5] * 199)) == "{5:199}"
    assert label_histogram([]) == "{}"
    assert label_histogram([2, 0, 1, 0]) == "{0:2, 1:1, 2:1}"


@settings(max_examples=50)
@given(st.lists(labels, max_size=200))
def test_label_histogram_counts(seq):
    text = label_histogram(seq)
    assert text.startswith("{") and text.endswith("}")
    pairs = [p.split(":") for p in text[1:-1].split(", ")] if seq else []
    assert [int(a) for a, _ in pairs] == sorted(set(seq))
    assert sum(int(b) for _, b in pairs) == len(seq)
    assert all(int(b) == seq.count(int(a)) for a, b in pairs)


def test_long_word_is_fast():
    word = [4] + [5] * 100_000 + [6, 3]
    assert canonical_structure(word) == "P_{65^100000 43}"
    assert structure_family(word) == "P_{65^n 43}"


def test_family_groups_words_whose_rotation_depends_on_chatter_counts():
    # The smallest label 4 occurs twice; which occurrence starts the canonical rotation
    # is decided by the chatter counts, yet both words belong to one family.
    a = [4, 5, 5, 5, 6, 4, 5, 5, 7]
    b = [4, 5, 6, 4, 5, 5, 5, 5, 7]
    assert canonical_structure(a) == "P_{75^2 465^3 4}"
    assert canonical_structure(b) == "P_{65475^4 4}"
    assert structure_family(a) == structure_family(b) == "P_{75^n 465^n 4}"


def test_label_histogram_negative_labels():
    # Not a mapping label, but the histogram must not fail on it (it is only counted).
    assert label_histogram([-1, 5, 5]) == "{-1:1, 5:2}"
