"""Graph-cut labelling: Potts energies on the pixel grid (uniform or depth-edge weights),
minimised by alpha-expansion, each expansion move a binary graph cut by PyMaxflow
(docs/method.md#graph-cuts).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ..errors import DataError, JaxsegError

try:
    import maxflow
except ImportError:  # PyMaxflow comes with the "variants" extra
    maxflow = None

P_SAME = 0.99
P_SAME_DEPTH = 0.997  # neighbours of similar depth
P_SAME_NO_DEPTH = 0.95  # either neighbour without depth
P_SAME_DEPTH_EDGE = 0.5  # across a depth jump
DEPTH_JUMP_M = 0.02
MIN_POSTERIOR = 0.01
MAX_CYCLES = 5  # as pygco's default; alpha-expansion stops earlier after a cycle without gain


class PottsGrid(NamedTuple):
    """Potts weights of a grid's 4-neighbour edges.

    Attributes:
      horizontal: (h, w - 1) weights between pixels (r, c) and (r, c + 1).
      vertical: (h - 1, w) weights between pixels (r, c) and (r + 1, c).
    """

    horizontal: np.ndarray
    vertical: np.ndarray

    @property
    def shape(self) -> tuple[int, int]:
        return self.vertical.shape[0] + 1, self.horizontal.shape[1] + 1


def potts_weight(p_same: float) -> float:
    """The Potts weight of a neighbour pair that shares a label with probability ``p_same``.

    >>> round(potts_weight(0.99), 4), potts_weight(0.5)
    (4.5951, 0.0)
    """
    return float(np.log(p_same) - np.log1p(-p_same))


def uniform_grid(shape: tuple[int, int], p_same: float = P_SAME) -> PottsGrid:
    """The simple cut's grid: the same weight on every edge."""
    h, w = shape
    weight = potts_weight(p_same)
    return PottsGrid(np.full((h, w - 1), weight), np.full((h - 1, w), weight))


def depth_edge_grid(depth: np.ndarray | None, shape: tuple[int, int] | None = None) -> PottsGrid:
    """The depth-edge cut's grid from a depth image in metres (NaN: no depth).

    ``depth`` None (a data set without depth) gives the no-depth weight everywhere.

    >>> grid = depth_edge_grid(np.array([[1.0, 1.01, 1.5, np.nan]]))
    >>> grid.horizontal[0].round(2).tolist()
    [5.81, 0.0, 2.94]
    """
    if depth is None:
        return uniform_grid(shape, P_SAME_NO_DEPTH)
    depth = np.asarray(depth, np.float64)

    def weights(a, b):
        with np.errstate(invalid="ignore"):
            jump = np.abs(a - b) > DEPTH_JUMP_M
        missing = ~(np.isfinite(a) & np.isfinite(b))
        similar, edge = potts_weight(P_SAME_DEPTH), potts_weight(P_SAME_DEPTH_EDGE)
        return np.where(missing, potts_weight(P_SAME_NO_DEPTH), np.where(jump, edge, similar))

    return PottsGrid(weights(depth[:, :-1], depth[:, 1:]), weights(depth[:-1, :], depth[1:, :]))


def unary_costs(posterior: np.ndarray) -> np.ndarray:
    """(O, h, w) posteriors -> (O, h, w) float64 costs -log clip(P, 0.01, 1)."""
    return -np.log(np.clip(np.asarray(posterior, np.float64), MIN_POSTERIOR, 1.0))


def energy(unary: np.ndarray, labels: np.ndarray, grid: PottsGrid) -> float:
    """E(labels) for unaries (O, h, w) and a grid."""
    data = np.take_along_axis(unary, labels[None], axis=0).sum()
    pairwise = np.sum(grid.horizontal * (labels[:, :-1] != labels[:, 1:]))
    pairwise += np.sum(grid.vertical * (labels[:-1, :] != labels[1:, :]))
    return float(data + pairwise)


def _check(unary: np.ndarray, labels: np.ndarray, grid: PottsGrid) -> None:
    if unary.ndim != 3 or labels.shape != unary.shape[1:] or grid.shape != labels.shape:
        raise DataError(
            f"graph cut: unaries {unary.shape}, labels {labels.shape} and grid {grid.shape} "
            "do not fit together"
        )
    if not np.all(np.isfinite(unary)):
        raise DataError("graph cut: unary costs must be finite")


RIGHT = np.array([[0, 0, 0], [0, 0, 1], [0, 0, 0]])  # PyMaxflow structures: edge to (r, c + 1)
DOWN = np.array([[0, 0, 0], [0, 0, 0], [0, 1, 0]])  # and to (r + 1, c)


def expansion_move(
    unary: np.ndarray,
    labels: np.ndarray,
    alpha: int,
    grid: PottsGrid,
    *,
    active: np.ndarray | None = None,
) -> np.ndarray:
    """The lowest-energy labelling in which every pixel keeps its label or takes ``alpha``;
    pixels outside ``active`` (h, w) bool, if given, keep theirs.

    One binary max-flow: x_p = 1 (sink side) means "take alpha". A pair's term E(x_p, x_q) with
    A = E(0, 0), B = E(0, 1), C = E(1, 0), D = E(1, 1) = 0 is written as
    A + (C - A) x_p + (D - C) x_q + (B + C - A - D) (1 - x_p) x_q; the last coefficient is
    >= 0 for Potts weights (the triangle inequality), so the cut is exact. A pair with one
    pixel held (x = 0) becomes a unary term of the other; held pixels are isolated nodes.
    """
    _check(unary, labels, grid)
    if maxflow is None:
        raise JaxsegError("graph cuts need PyMaxflow: pip install 'jaxseg[variants]'")
    labels = np.asarray(labels, np.int32)
    free = np.ones(labels.shape, bool) if active is None else np.asarray(active, bool)
    if not free.any():
        return labels.copy()
    keep = np.take_along_axis(unary, labels[None], axis=0)[0].copy()
    take = unary[alpha].copy()
    graph = maxflow.Graph[float]()
    nodes = graph.add_grid_nodes(labels.shape)
    for weights, first, second, structure in (
        (grid.horizontal, np.s_[:, :-1], np.s_[:, 1:], RIGHT),
        (grid.vertical, np.s_[:-1, :], np.s_[1:, :], DOWN),
    ):
        lp, lq = labels[first], labels[second]
        a = weights * (lp != lq)
        b = weights * (lp != alpha)  # p keeps, q takes alpha
        c = weights * (lq != alpha)  # p takes alpha, q keeps
        p_free, q_free = free[first], free[second]
        both, q_only = p_free & q_free, q_free & ~p_free
        keep[first] += a * p_free  # A, with C - A on p's side
        take[first] += c * p_free
        take[second] -= c * both  # D - C
        keep[second] += a * q_only  # p held at "keep": E(0, x_q) = A (1 - x_q) + B x_q
        take[second] += b * q_only
        capacity = np.zeros(labels.shape)
        capacity[first] = (b + c - a) * both
        graph.add_grid_edges(nodes, weights=capacity, structure=structure, symmetric=False)
    shift = np.minimum(keep, take)
    graph.add_grid_tedges(nodes, np.where(free, take - shift, 1.0), np.where(free, keep - shift, 0))
    graph.maxflow()
    return np.where(free & graph.get_grid_segments(nodes), np.int32(alpha), labels)


def alpha_expansion(
    unary: np.ndarray,
    grid: PottsGrid,
    *,
    labels: np.ndarray | None = None,
    alphas: Sequence[int] | None = None,
    active: np.ndarray | None = None,
    max_cycles: int = MAX_CYCLES,
) -> np.ndarray:
    """Minimise the Potts energy by cycles of expansion moves (h, w) int32.

    Starts from ``labels`` (default: the per-pixel cheapest label) and stops after a cycle
    without improvement or after ``max_cycles`` cycles; a move is kept only if it lowers the
    energy, so the energy never rises. ``alphas`` limits the labels expanded (default: all),
    ``active`` (h, w) bool the pixels that may change.

    >>> unary = np.zeros((2, 1, 3)); unary[1, 0, 1] = 1.0; unary[0, 0, 1] = 0.5
    >>> alpha_expansion(unary, uniform_grid((1, 3))).tolist()  # doctest: +SKIP
    [[0, 0, 0]]
    """
    unary = np.asarray(unary, np.float64)
    if labels is None:
        labels = np.argmin(unary, axis=0).astype(np.int32)
    labels = np.asarray(labels, np.int32)
    _check(unary, labels, grid)
    free = np.ones(labels.shape, bool) if active is None else np.asarray(active, bool)
    best = energy(unary, labels, grid)
    for _ in range(max_cycles):
        improved = False
        for alpha in range(len(unary)) if alphas is None else alphas:
            # pixels labelled alpha already need no node
            moved = expansion_move(unary, labels, alpha, grid, active=free & (labels != alpha))
            moved_energy = energy(unary, moved, grid)
            if moved_energy < best - 1e-9 * max(1.0, abs(best)):
                labels, best, improved = moved, moved_energy, True
        if not improved:
            break
    return labels
