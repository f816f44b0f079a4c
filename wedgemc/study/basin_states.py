"""Initial states of a ``[basins]`` study (README, *Basins*).

Instance ``i`` of a basins study is initial state ``s = i % K`` of parameter point
``p = i // K``. Its initial values are a pure function of ``(seed, i)``: five uniform
numbers from a counter-based Philox stream of its own (so the parameter design is the one
the study has without ``[basins]``), mapped through the ``[basins.vary.NAME]``
distributions or, for the values without a table, the default box around the static
equilibrium:

- ``t0 = 0``;
- ``x1_0 = x1_eq + spread * L * (2 u - 1)``, ``x2_0 = x2_eq + spread * L * (2 u - 1)``,
  then ``x2_0 = min(x2_0, x1_0)`` (no penetration: such a draw starts in contact);
- ``y1_0``, ``y2_0 = spread * L * Omega * (2 u - 1)``;

with ``L = (|A0| + |B0| + (m1 + 2 m2) |g|) / (4 k1)`` the point's natural length (the
scale of its static deflection and forced amplitude) and ``L * Omega`` its natural velocity.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from wedgemc.atlas.basins import natural_length
from wedgemc.study.config_basins import BasinsSection
from wedgemc.study.config_vary import INITIAL_NAMES, VarySpec

#: Philox stream of the initial states (distinct from the parameter stream, seeded by the seed alone).
_STATE_STREAM = 0xBA5175


def state_uniforms(seed: int, start: int, n: int) -> np.ndarray:
    """Uniform numbers in (0, 1) for instances ``start .. start+n-1``, five per instance."""
    key = np.random.SeedSequence([seed, _STATE_STREAM]).generate_state(2, np.uint64)
    bit_generator = np.random.Philox(key=key)
    bit_generator.advance(start * 2)  # two counter values (eight words) per instance
    raw = bit_generator.random_raw(n * 8).reshape(n, 8)[:, :len(INITIAL_NAMES)]
    return ((raw >> np.uint64(12)).astype(np.float64) + 0.5) * 2.0**-52


def draw_initial_states(basins: BasinsSection, seed: int, start: int, columns: dict[str, np.ndarray],
                        equilibrium: dict[str, np.ndarray],
                        transform: Callable[[VarySpec, np.ndarray], np.ndarray]) -> dict[str, np.ndarray]:
    """Initial values ``t0 x1_0 y1_0 x2_0 y2_0`` of instances ``start ..`` (one row per ``columns`` row).

    ``columns`` holds the rows' model parameters, ``equilibrium`` their static equilibria;
    ``transform`` maps uniforms through a distribution (:func:`wedgemc.study.sampling.transform`).
    """
    n = len(columns["m1"])
    u = state_uniforms(seed, start, n)
    length = natural_length(columns)
    velocity = length * columns["Omega"]
    half = basins.spread
    default = {
        "t0": np.zeros(n),
        "x1_0": equilibrium["x1_0"] + half * length * (2 * u[:, 1] - 1),
        "y1_0": half * velocity * (2 * u[:, 2] - 1),
        "x2_0": equilibrium["x2_0"] + half * length * (2 * u[:, 3] - 1),
        "y2_0": half * velocity * (2 * u[:, 4] - 1),
    }
    given = {spec.name: spec for spec in basins.vary}
    out = {name: transform(given[name], u[:, j]) if name in given else default[name]
           for j, name in enumerate(INITIAL_NAMES)}
    if "x2_0" not in given:
        out["x2_0"] = np.minimum(out["x2_0"], out["x1_0"])
    return out


__all__ = ["draw_initial_states", "natural_length", "state_uniforms"]
