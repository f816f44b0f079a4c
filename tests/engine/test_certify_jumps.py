"""The kernel's jump test (wedgemc.engine.certify) against the reference's form of the same bound.

``provable_extent`` decides every certified jump and every single step of the kernel; it must
give the reference's answer on random cubics (including the degenerate M = 0 and tiny-M
cases), and ``jump_level`` must pick the largest proven power of two.
"""

import numpy as np

from wedgemc.engine.runtime import ensure_taichi
from wedgemc.reference.certify import provable_extent


def random_cases(n: int = 4000) -> np.ndarray:
    rng = np.random.default_rng(11)
    rows = np.column_stack([rng.uniform(-1.0, 10.0, n), rng.uniform(-10.0, 10.0, n), rng.uniform(-100.0, 100.0, n),
                            10.0 ** rng.uniform(-300.0, 3.0, n), 10.0 ** rng.uniform(-3.0, 0.7, n)])
    rows[::7, 3] = 0.0
    return rows


def kernel_answers(rows: np.ndarray, top: int = 10):
    ensure_taichi()
    import taichi as ti

    from wedgemc.engine.certify import jump_level
    from wedgemc.engine.certify import provable_extent as kernel_provable

    @ti.kernel
    def run(rows: ti.types.ndarray(dtype=ti.f64, ndim=2), proven: ti.types.ndarray(dtype=ti.i32, ndim=1),
            levels: ti.types.ndarray(dtype=ti.i32, ndim=1), top: ti.i32):
        for n in range(rows.shape[0]):
            proven[n] = kernel_provable(rows[n, 0], rows[n, 1], rows[n, 2], rows[n, 3], 0.0, rows[n, 4])
            levels[n] = jump_level(rows[n, 0], rows[n, 1], rows[n, 2], rows[n, 3], 0.0, rows[n, 4] / 1024.0, top)

    proven = np.zeros(len(rows), np.int32)
    levels = np.zeros(len(rows), np.int32)
    run(np.ascontiguousarray(rows), proven, levels, top)
    return proven, levels


def test_kernel_proof_matches_the_reference():
    rows = random_cases()
    proven, levels = kernel_answers(rows)
    expected = np.array([provable_extent(*r[:4], 0.0, r[4]) for r in rows.tolist()], dtype=bool)
    # Same bound, same arithmetic: the answers agree except where L sits at the threshold to round-off.
    assert (proven.astype(bool) == expected).mean() > 0.999
    assert 0.2 < expected.mean() < 0.9  # both answers are exercised
    for r, level in zip(rows.tolist(), levels.tolist()):
        h = r[4] / 1024.0
        if level > 0:
            assert provable_extent(r[0], r[1], r[2], r[3], 0.0, h * 2 ** level)
        if level < 10:  # proofs are monotone in the length: the next level is not proven
            assert not provable_extent(r[0], r[1], r[2], r[3], 0.0, h * 2 ** (level + 1))
