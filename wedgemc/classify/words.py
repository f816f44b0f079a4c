"""Mapping words -> canonical strings (README, *Statuses and structures*).

A *word* is the cyclic list of mapping labels (README, *Mapping labels*, single digits 0..7) of one
period of an attractor, in **application order** (the first label acts first). The
dissertation writes compositions right to left, ``P_{n_k ... n_1 n_0}`` with ``n_0``
acting first, so the canonical string is written in **composition order**.

All functions here are pure and work on plain sequences of ints (lists, tuples, NumPy
arrays); the results of the two string builders are memoised on the word because an
ensemble produces very few distinct words for very many instances.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from typing import Any

import numpy as np

from wedgemc.contract.records import MappingLabel

__all__ = [
    "CAPTURE_LABELS",
    "IMPACT_LABEL",
    "canonical_structure",
    "label_histogram",
    "minimal_rotation",
    "minimal_rotation_index",
    "parse_structure",
    "structure_family",
]

#: Label of a FREE mapping from impact to impact; its runs are the chatter runs.
IMPACT_LABEL = int(MappingLabel.FREE_AFTER_IMPACT)
#: Labels that can start at a capture (README, *Statuses and structures*): stuck 0, up 1 or 3, down 6 or 7.
CAPTURE_LABELS = frozenset(int(label) for label in (
    MappingLabel.STUCK, MappingLabel.STICK_UP, MappingLabel.STICK_UP_SEPARATING,
    MappingLabel.STICK_DOWN_AFTER_CAPTURE, MappingLabel.STICK_DOWN_SEPARATING))

# Below this length the quadratic "compare every rotation" search runs in C (bytes
# comparisons) and beats the linear but interpreted algorithm.
_BRUTE_FORCE_MAX = 48


def _as_labels(word: Sequence[int] | Any) -> tuple[int, ...]:
    """Plain tuple of ints; labels must be single digits so the strings can be parsed back."""
    labels = tuple(int(v) for v in (word.tolist() if hasattr(word, "tolist") else word))
    if labels and (min(labels) < 0 or max(labels) > 9):
        raise ValueError(f"`word` = {labels!r} is not allowed: expected mapping labels in 0..9.")
    return labels


def minimal_rotation_index(seq: Sequence[Any]) -> int:
    """Start index of the lexicographically smallest rotation of a cyclic sequence.

    Linear time (the Lyndon-factorisation form of Duval's algorithm, which finds the same
    rotation as Booth's); short sequences use a direct comparison of all rotations.

    Parameters
    ----------
    seq
        Elements that support ``<`` and ``==`` (mapping labels, usually).

    Returns
    -------
    int
        The smallest ``i`` such that ``seq[i:] + seq[:i]`` is the smallest rotation
        (0 for an empty sequence).
    """
    s = seq.tolist() if hasattr(seq, "tolist") else list(seq)
    n = len(s)
    if n <= 1:
        return 0
    if n <= _BRUTE_FORCE_MAX:
        doubled = s + s
        # min() keeps the first minimum, so ties resolve to the smallest index.
        return min(range(n), key=lambda i: doubled[i : i + n])
    doubled = s + s
    i = 0
    best = 0
    while i < n:
        best = i
        j, k = i + 1, i
        while j < 2 * n and doubled[k] <= doubled[j]:
            k = i if doubled[k] < doubled[j] else k + 1
            j += 1
        while i <= k:
            i += j - k
    # Duval returns the start of the last Lyndon factor before n, which is the smallest
    # rotation; for a power word (u^m) that is a later copy of u -- reduce it to the first.
    period = _smallest_period(s)
    return best % period


def _smallest_period(s: list[Any]) -> int:
    """Smallest ``d`` dividing ``len(s)`` with ``s`` a power of ``s[:d]`` (prefix function)."""
    n = len(s)
    fail = [0] * n
    k = 0
    for i in range(1, n):
        while k and s[i] != s[k]:
            k = fail[k - 1]
        if s[i] == s[k]:
            k += 1
        fail[i] = k
    d = n - fail[-1]
    return d if n % d == 0 else n


def minimal_rotation(seq: Sequence[Any]) -> tuple[Any, ...]:
    """The lexicographically smallest rotation of a cyclic sequence, as a tuple.

    Parameters
    ----------
    seq
        A cyclic sequence (e.g. a word in application order).

    Returns
    -------
    tuple
        ``seq[i:] + seq[:i]`` for ``i = minimal_rotation_index(seq)``.
    """
    s = tuple(seq.tolist() if hasattr(seq, "tolist") else seq)
    i = minimal_rotation_index(s)
    return s[i:] + s[:i]


def _runs(seq: Sequence[Any]) -> list[list[Any]]:
    """Run-length encoding ``[[item, count], ...]`` of a *linear* (not cyclic) sequence."""
    runs: list[list[Any]] = []
    for item in seq:
        if runs and runs[-1][0] == item:
            runs[-1][1] += 1
        else:
            runs.append([item, 1])
    return runs


def _format(tokens: list[tuple[str, str]]) -> str:
    """``P_{...}`` from ``(label, exponent)`` tokens in composition order (exponent '' = none).

    A space follows every exponent except the last token's, so that ``5^20`` and a
    following ``4`` cannot be read as ``5^204``.
    """
    parts = []
    last = len(tokens) - 1
    for i, (label, exponent) in enumerate(tokens):
        if exponent:
            parts.append(f"{label}^{exponent}" + (" " if i < last else ""))
        else:
            parts.append(label)
    return "P_{" + "".join(parts) + "}"


@lru_cache(maxsize=8192)
def _canonical_cached(labels: tuple[int, ...]) -> str:
    composition = minimal_rotation(labels)[::-1]
    return _format([(str(lab), str(cnt) if cnt >= 2 else "") for lab, cnt in _runs(composition)])


def canonical_structure(word: Sequence[int]) -> str:
    """Canonical string of a cyclic word (README, *Statuses and structures*).

    Take the lexicographically smallest rotation of the application-order word, reverse
    it into composition order and write each run of one label as ``label^count``
    (``count >= 2``), with a space after an exponent unless it is the last thing
    before ``}``.

    Runs are grouped on the reversed rotation as a *linear* string: a run that would wrap
    around the end is not merged. With the smallest rotation this never matters: if that
    rotation started and ended with the same label ``a``, moving the last ``a`` to the
    front would give a smaller rotation, unless the word is ``a`` repeated (one run).

    Parameters
    ----------
    word
        Mapping labels (0..9) of one period in application order.

    Returns
    -------
    str
        For example ``[0, 3, 4] + [5] * 20 + [6]`` -> ``"P_{65^20 430}"``,
        ``[0, 1, 2]`` -> ``"P_{210}"``, ``[5, 5]`` -> ``"P_{5^2}"``; the empty word gives
        ``"P_{}"``.
    """
    return _canonical_cached(_as_labels(word))


def _fold_chatter(labels: tuple[int, ...]) -> list[int]:
    """Tokens of the word with every capture-ending run of 5 folded into one token.

    Tokens are ``2 * label`` for a label and ``2 * 5 + 1`` for a folded run, so a folded
    run orders just after a plain 5 and before 6 -- any fixed order would do, this one
    keeps the rotation the canonical string uses whenever that choice does not depend on
    chatter counts.
    """
    n = len(labels)
    if all(lab == IMPACT_LABEL for lab in labels):
        return [2 * lab for lab in labels]  # pure impact word: nothing ends in a capture
    # Start just after a non-5 label so that no run of 5 wraps around the end.
    start = next(i for i in range(n) if labels[i - 1] != IMPACT_LABEL)
    rotated = labels[start:] + labels[:start]
    tokens: list[int] = []
    i = 0
    while i < n:
        if rotated[i] != IMPACT_LABEL:
            tokens.append(2 * rotated[i])
            i += 1
            continue
        j = i
        while j < n and rotated[j] == IMPACT_LABEL:
            j += 1
        # j < n always: the rotation ends with a non-5 label.
        if rotated[j] in CAPTURE_LABELS:
            tokens.append(2 * IMPACT_LABEL + 1)
        else:
            tokens.extend([2 * IMPACT_LABEL] * (j - i))
        i = j
    return tokens


@lru_cache(maxsize=8192)
def _family_cached(labels: tuple[int, ...]) -> str:
    tokens = _fold_chatter(labels)
    composition = minimal_rotation(tokens)[::-1]
    out: list[tuple[str, str]] = []
    for token, cnt in _runs(composition):
        if token % 2:  # a folded chatter run; never adjacent to another one
            out.extend([(str(IMPACT_LABEL), "n")] * cnt)
        else:
            out.append((str(token // 2), str(cnt) if cnt >= 2 else ""))
    return _format(out)


def structure_family(word: Sequence[int]) -> str:
    """Structure family of a cyclic word: chatter counts before captures folded (README, *Statuses and structures*).

    A *capture run* is a maximal cyclic run of label 5 in the application-order word whose
    next label (cyclically) is a capture label 0, 1, 3, 6 or 7. The family is the
    canonical string in which the exponent of every capture run is written ``n``; a
    capture run of length 1 also becomes ``5^n``. Runs of 5 not followed by a capture
    label (a pure impact word such as ``P_{5^3}``) keep their exponents.

    Precisely, the capture runs are first folded into one token each, the smallest
    rotation is taken over the folded word (a folded run ordering between ``5`` and ``6``)
    and the string is written as in :func:`canonical_structure`. This makes the family
    invariant under any change of chatter counts. It equals "the canonical string with
    the capture exponents replaced by ``n``" whenever the canonical rotation does not
    depend on the chatter counts -- e.g. whenever the smallest label occurs once, as in
    every validation case; only words whose rotation is decided *by* a chatter count
    (two candidate starts whose comparison first differs inside a capture run) can differ,
    and there the folded form is the one that groups such words together.

    Parameters
    ----------
    word
        Mapping labels (0..9) of one period in application order.

    Returns
    -------
    str
        For example ``[5] * 17 + [6, 3, 4]`` -> ``"P_{65^n 43}"``, ``[5] * 6`` ->
        ``"P_{5^6}"``, ``[2, 0, 1]`` -> ``"P_{210}"``.
    """
    return _family_cached(_as_labels(word))


def parse_structure(structure: str) -> list[int]:
    """Labels of a canonical string, in composition order (inverse of the run encoding).

    Parameters
    ----------
    structure
        A string as written by :func:`canonical_structure`, e.g. ``"P_{65^20 430}"``.

    Returns
    -------
    list of int
        ``[6, 5, ..., 5, 4, 3, 0]``; reversed, it is a rotation of the application-order
        word that produced the string.

    Raises
    ------
    ValueError
        If the string is not of that form (a family string with ``n``, ``NM`` or a label
        histogram, a missing or misplaced space, an exponent below 2).
    """
    if not (structure.startswith("P_{") and structure.endswith("}")):
        raise ValueError(f"`structure` = {structure!r} is not allowed: expected 'P_{{...}}'.")
    body = structure[3:-1]
    labels: list[int] = []
    i, n = 0, len(body)
    while i < n:
        if not body[i].isdigit():
            raise ValueError(f"`structure` = {structure!r}: expected a label digit at {body[i:]!r}.")
        label = int(body[i])
        i += 1
        count = 1
        if i < n and body[i] == "^":
            j = i + 1
            while j < n and body[j].isdigit():
                j += 1
            if j == i + 1 or int(body[i + 1 : j]) < 2:
                raise ValueError(f"`structure` = {structure!r}: expected an exponent >= 2 after '^'.")
            count = int(body[i + 1 : j])
            i = j
            if i < n:  # an exponent that is not last must be followed by exactly one space
                if body[i] != " " or i + 1 == n:
                    raise ValueError(f"`structure` = {structure!r}: expected one space after '^{count}'.")
                i += 1
        labels.extend([label] * count)
    return labels


def label_histogram(labels: Sequence[int] | Any) -> str:
    """Histogram of mapping labels in label order, ``{label:count, ...}`` (README, *Statuses and structures*).

    Parameters
    ----------
    labels
        Labels of the mappings that start in the window (any order).

    Returns
    -------
    str
        For example ``"{4:3, 5:199}"``; ``"{}"`` when there are none.
    """
    values = np.asarray(labels, dtype=np.int64).ravel()
    if values.size == 0:
        return "{}"
    if values.min() >= 0:  # the usual case: bincount is one C pass
        counts = np.bincount(values)
        present = np.flatnonzero(counts)
        pairs = zip(present.tolist(), counts[present].tolist())
    else:
        unique, counts = np.unique(values, return_counts=True)
        pairs = zip(unique.tolist(), counts.tolist())
    return "{" + ", ".join(f"{lab}:{cnt}" for lab, cnt in pairs) + "}"
