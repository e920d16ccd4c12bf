"""How an edge (a straight joint-space motion) is cut into the states that are checked.

Plain Python and numpy, so that exact checking never needs the compiled kernels. The sphere checker's
kernel interpolates the states itself with the same arithmetic as `edge_states` (bit-identical, tested),
so a verdict never depends on which checker answered.
"""

from __future__ import annotations

import math

import numpy as np

Array = np.ndarray


def edge_count(ab: Array, max_step: float, segment: float) -> int:
    """States of the edge ab[0] -> ab[1] (ab: (2, dof) [rad or m]) so that consecutive ones are at most
    `max_step` apart per joint and `segment` apart in Euclidean norm (math.inf: no such limit); >= 1."""
    a, b = ab.tolist()
    d: list[float] = [y - x for x, y in zip(a, b, strict=True)]
    largest = max(map(abs, d))
    length = math.sqrt(sum(x * x for x in d))
    return max(1, math.ceil(largest / max_step - 1e-12), math.ceil(length / segment - 1e-12))


def edge_states(ab: Array, n: int, first: int) -> Array:
    """The states ab[0] + (ab[1] - ab[0]) * (j / n) for j = first..n, shape (n - first + 1, dof)."""
    t = np.arange(first, n + 1, dtype=float) / n
    return np.asarray(ab[0] + (ab[1] - ab[0]) * t[:, None])


__all__ = ["edge_count", "edge_states"]
