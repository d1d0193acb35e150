"""FeaSt graph convolution (Verma et al. 2018; paper eq. 1-2) on a :class:`PaddedGraph`.

    y_i = b + (1 / |S_i|) sum_{j in S_i} sum_m q_m(x_i, x_j) W_m x_j
    q(x_i, x_j) = softmax over m of  u_m.x_i + v_m.x_j + c_m        (assignment="paper")
                                 or  u_m.(x_j - x_i) + c_m           (assignment="translation_invariant")

The softmax runs over the M weight matrices, never over neighbours. Shapes: ``x [n_node_pad, D]``,
``W [M, D, E]``, ``u, v [D, M]``, ``c [M]``, ``b [E]``; edges are the graph's (sender j, receiver i)
pairs, sorted by receiver, self-loops included.

Two layouts compute the same sum in different orders over the graph's neighbour table
(``graph.neighbours [n_node, K]``; see :class:`jaxdenoise.graph.PaddedGraph`), with the few edges
that do not fit the table (nodes of degree > K) summed over an edge list:

- ``"aggregate_first"`` (narrow input): per receiver, ``sum_k q_k (outer) x_{j_k}``
  (``[n_node, M, D]``, a small contraction over the table), then one matmul with
  ``W [M*D, E]``. Moves ``K*D`` numbers per node.
- ``"transform_first"`` (wide input): ``Z = x W`` (``[n_node, M, E]``); every sender computes its
  messages to all its table neighbours with one small contraction (``[n_node, K, E]``), and
  the E-wide messages are taken in receiver order and summed with a sorted segment sum. Moves
  ``K*E`` numbers per node instead of the ``K*M*E`` of gathering Z per edge.

The assignment logits are computed per node first (``x u`` and ``x v`` are ``[n_node, M]``),
so a logit costs O(M) per edge, not O(M D). The per-edge part runs under
:func:`jax.checkpoint`, so backward recomputes it instead of storing ``[n_node, K, ...]``
residuals.

``"edges_aggregate_first"`` and ``"edges_transform_first"`` compute the same two orders over the
edge list alone (gathering ``x_j`` or ``Z[j]`` per edge): the straightforward form, kept as a
reference and for the benchmark's comparison.

Padding: empty table slots and padding edges point at the last (padding) node, whose input row
is zeroed first, so real rows never see padding; padding rows of the output are exactly zero.
"""

from __future__ import annotations

from functools import partial
from typing import Literal

import jax
import jax.numpy as jnp

from jaxdenoise.graph import PaddedGraph

Assignment = Literal["paper", "translation_invariant"]
Layout = Literal["auto", "aggregate_first", "transform_first", "edges", "edges_aggregate_first", "edges_transform_first"]

ASSIGNMENTS = ("paper", "translation_invariant")
LAYOUTS = ("auto", "aggregate_first", "transform_first", "edges", "edges_aggregate_first", "edges_transform_first")

WEIGHT_STD = 0.05
BIAS_STD = 0.01


def pick_layout(d_in: int, d_out: int, m: int) -> str:
    """The layout that moves fewer numbers for a layer of shape ``d_in -> d_out``.

    Aggregate-first gathers ``K*D`` numbers per node and transform-first moves ``K*E`` (see the
    module docstring), and measured times on CPU follow that count (``python -m benchmarks.bench_network``):
    aggregate-first unless the input is the wider side.
    """
    del m
    return "aggregate_first" if d_in <= d_out else "transform_first"


def n_params(d_in: int, d_out: int, m: int = 9, assignment: Assignment = "paper") -> int:
    """Closed-form parameter count of one layer: ``M D E + E + (2 or 1) M D + M``."""
    n_assign = 2 if assignment == "paper" else 1
    return m * d_in * d_out + d_out + n_assign * m * d_in + m


def he_std(d_in: int, m: int) -> float:
    """The spread of each ``W_m`` that keeps a layer's output as large as its input through a
    leaky ReLU (He et al. 2015) while the assignment is uniform: the layer then applies the mean
    ``(1/M) sum_m W_m``, whose entries have variance ``std^2 / M``, and He asks ``2 / d_in``."""
    return float((2.0 * m / d_in) ** 0.5)


def init_params(key: jax.Array, d_in: int, d_out: int, m: int = 9, assignment: Assignment = "paper",
                weight_std: float = WEIGHT_STD) -> dict:
    """Layer parameters: weights ~ N(0, ``weight_std``) (0.05, as the reference), biases (``b``,
    ``c``) ~ N(0, 0.01), the assignment weights ``u`` and ``v`` ~ N(0, 0.05) (the reference's).

    Returns ``{"W": [M, D, E], "b": [E], "u": [D, M], "c": [M]}`` plus ``"v": [D, M]`` for the
    ``"paper"`` assignment.
    """
    check_options(assignment=assignment)
    k_w, k_b, k_u, k_v, k_c = jax.random.split(key, 5)
    params = {
        "W": weight_std * jax.random.normal(k_w, (m, d_in, d_out), jnp.float32),
        "b": BIAS_STD * jax.random.normal(k_b, (d_out,), jnp.float32),
        "u": WEIGHT_STD * jax.random.normal(k_u, (d_in, m), jnp.float32),
        "c": BIAS_STD * jax.random.normal(k_c, (m,), jnp.float32),
    }
    if assignment == "paper":
        params["v"] = WEIGHT_STD * jax.random.normal(k_v, (d_in, m), jnp.float32)
    return params


def check_options(assignment: str | None = None, layout: str | None = None) -> None:
    """Refuses an unknown assignment or layout, naming the known ones."""
    if assignment is not None and assignment not in ASSIGNMENTS:
        raise ValueError(f"assignment must be one of {ASSIGNMENTS}, got {assignment!r}")
    if layout is not None and layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")


def assignment_logits(params: dict, x: jnp.ndarray, graph: PaddedGraph, assignment: Assignment) -> jnp.ndarray:
    """``[n_edge_pad, M]`` logits of eq. 2 on the edge list (the reference form)."""
    return _edge_logits(params, x, graph.senders, graph.receivers, assignment)


def _edge_logits(params, x, senders, receivers, assignment):
    # Per-node projections first ([n_node, M]), then gathered: O(M) per edge, not O(M D).
    xu = x @ params["u"]
    if assignment == "paper":
        return xu[receivers] + (x @ params["v"])[senders] + params["c"]
    # u.(x_j - x_i) = u.x_j - u.x_i: exact translation invariance up to rounding.
    return xu[senders] - xu[receivers] + params["c"]


def _table_logits(params, x, neighbours, assignment, rows_are):
    """``[n_node, K, M]`` logits for the table's edges.

    ``rows_are="receivers"``: entry (i, k) is the edge neighbours[i, k] -> i;
    ``rows_are="senders"``: entry (j, k) is the edge j -> neighbours[j, k] (the same edges in a
    symmetric graph, seen from the other end).
    """
    xu = x @ params["u"]
    own, other = xu[:, None, :], xu[neighbours]
    if assignment == "paper":
        xv = x @ params["v"]
        if rows_are == "receivers":
            return own + xv[neighbours] + params["c"]
        return other + xv[:, None, :] + params["c"]
    if rows_are == "receivers":
        return other - own + params["c"]
    return own - other + params["c"]


def _aggregate_first(params, x, graph: PaddedGraph, assignment):
    """``[n_node, M*D]``: sum_j q_m(i, j) x_j per receiver, over the table then the overflow."""
    n_node, d_in = x.shape
    q = jax.nn.softmax(_table_logits(params, x, graph.neighbours, assignment, "receivers"), axis=-1)
    summed = jnp.einsum("nkm,nkd->nmd", q, x[graph.neighbours]).reshape(n_node, -1)
    return summed + _edges_aggregate(params, x, graph.overflow_senders, graph.overflow_receivers, assignment, True)


def _edges_aggregate(params, x, s, r, assignment, sorted_receivers):
    """``[n_node, M*D]`` of aggregate-first over an edge list: per edge ``q (outer) x_j``."""
    q = jax.nn.softmax(_edge_logits(params, x, s, r, assignment), axis=-1)
    outer = (q[:, :, None] * x[s][:, None, :]).reshape(s.shape[0], -1)
    return jax.ops.segment_sum(outer, r, num_segments=x.shape[0], indices_are_sorted=sorted_receivers)


def _edges_transform(params, z, x, s, r, assignment, sorted_receivers):
    """``[n_node, E]`` of transform-first over an edge list: gathers the M*E-wide ``Z[j]`` per edge."""
    q = jax.nn.softmax(_edge_logits(params, x, s, r, assignment), axis=-1)
    messages = jnp.einsum("em,emf->ef", q, z[s])
    return jax.ops.segment_sum(messages, r, num_segments=x.shape[0], indices_are_sorted=sorted_receivers)


def _transform_first(params, z, x, graph: PaddedGraph, assignment):
    """``[n_node, E]``: sum_j sum_m q_m(i, j) Z[j, m] with ``Z = x W`` (``z [n_node, M, E]``).

    Each sender computes the messages to all its table neighbours with one small contraction
    (no gather of the M*E-wide Z); the E-wide messages are then taken in receiver order and
    summed with a sorted segment sum.
    """
    n_node, _, d_out = z.shape
    q = jax.nn.softmax(_table_logits(params, x, graph.neighbours, assignment, "senders"), axis=-1)
    messages = jnp.einsum("nkm,nme->nke", q, z).reshape(-1, d_out)
    summed = jax.ops.segment_sum(
        messages[graph.edge_slots], graph.receivers, num_segments=n_node, indices_are_sorted=True
    )
    # Overflow edges of the receiver table, reversed, are the edges missing from sender rows.
    return summed + _edges_transform(params, z, x, graph.overflow_receivers, graph.overflow_senders, assignment, False)


def _summed(params, x, *, graph: PaddedGraph, assignment, layout) -> jnp.ndarray:
    """``[n_node, E]``: sum over j in S_i and over m of q_m(x_i, x_j) W_m x_j, by ``layout``."""
    w = params["W"]
    m, d_in, d_out = w.shape
    if layout.endswith("transform_first"):
        z = jnp.einsum("nd,mde->nme", x, w)
        if layout == "transform_first":
            return _transform_first(params, z, x, graph, assignment)
        return _edges_transform(params, z, x, graph.senders, graph.receivers, assignment, True)
    if layout == "aggregate_first":
        aggregated = _aggregate_first(params, x, graph, assignment)
    else:
        aggregated = _edges_aggregate(params, x, graph.senders, graph.receivers, assignment, True)
    return aggregated @ w.reshape(m * d_in, d_out)


def feast(
    params: dict,
    x: jnp.ndarray,
    graph: PaddedGraph,
    *,
    assignment: Assignment = "paper",
    layout: Layout = "auto",
    checkpoint: bool = True,
) -> jnp.ndarray:
    """One FeaSt convolution: ``x [n_node_pad, D] -> [n_node_pad, E]``, zero on padding rows.

    Args:
      params: from :func:`init_params` (the same ``assignment``).
      x: node features; padding rows may hold anything finite (they are ignored).
      graph: the level's padded graph.
      assignment: ``"paper"`` (eq. 2, the default) or ``"translation_invariant"``.
      layout: ``"auto"`` (:func:`pick_layout`), ``"aggregate_first"`` or ``"transform_first"``
        over the neighbour table, or ``"edges_aggregate_first"`` / ``"edges_transform_first"``
        over the plain edge list (slower on CPU; kept as the reference and for comparison);
        ``"edges"`` picks between those two as ``"auto"`` does.
      checkpoint: recompute the per-edge part in backward instead of storing it.
    """
    check_options(assignment, layout)
    w = params["W"]
    m, d_in, d_out = w.shape
    if x.shape[-1] != d_in:
        raise ValueError(f"x has {x.shape[-1]} features, W expects {d_in}")
    if layout == "auto":
        layout = pick_layout(d_in, d_out, m)
    elif layout == "edges":
        layout = "edges_" + pick_layout(d_in, d_out, m)
    # Empty table slots and padding edges read the padding node: it must hold zeros.
    x = jnp.where(graph.node_mask[:, None], x, 0.0)
    summed_fn = partial(_summed, graph=graph, assignment=assignment, layout=layout)
    # Recomputing the per-edge part in backward keeps no [n_node, K, ...] residuals.
    summed = (jax.checkpoint(summed_fn) if checkpoint else summed_fn)(params, x)
    y = summed * graph.inv_support[:, None] + params["b"]
    return jnp.where(graph.node_mask[:, None], y, 0.0)
