"""FeaSt graph convolution (Verma et al. 2018; paper eq. 1-2) on a :class:`PaddedGraph`.

    y_i = b + (1 / |S_i|) sum_{j in S_i} sum_m q_m(x_i, x_j) W_m x_j
    q(x_i, x_j) = softmax over m of  u_m.x_i + v_m.x_j + c_m        (assignment="paper")
                                 or  u_m.(x_j - x_i) + c_m           (assignment="translation_invariant")

With ``edge_kinds`` (:data:`EDGE_KINDS`, an extension beyond the paper) the logits gain
``e_m . f_ij``, where ``f_ij`` are features of the edge computed from an :class:`EdgeGuide` of the
level rather than from ``x``: ``"bilateral"`` gives ``|n_i - n_j|^2`` and ``|p_i - p_j|^2 / s_ij^2``
(rotation-invariant), ``"offsets"`` gives ``(p_j - p_i) / s_ij`` (translation-invariant), with
``s_ij`` the mean of the two nodes' local spacings. A logit linear in the two squared distances is
the logarithm of a bilateral filter's weight (a Gaussian in each), so the softmax can give a
matrix the weight a bilateral filter gives a neighbour, which ``u.x_i + v.x_j`` cannot form.

With ``neighbour_weights`` (an extension beyond the paper) the mean ``1 / |S_i|`` becomes a
weighted mean per weight matrix: neighbour j of i counts ``w_ijm / sum_{k in S_i} w_ikm`` with
``w_ijm = exp(-g r_m . f_ij)``, ``f_ij`` the two ``"bilateral"`` features and ``r [2, M]``
learned (``g``, :data:`NEIGHBOUR_WEIGHT_GAIN`, lets Adam's steps reach a bilateral filter's
scales in a few hundred steps). This is what the edge terms cannot give: a softmax over matrices
shares one neighbourhood among all of them, so a logit can pick a matrix for an edge but never make
an edge count less than another in the mean. Started at ``r = 0`` every weight is 1 and the layer
is the paper's; a matrix with large ``r`` is a bilateral filter of its input, one with ``r = 0``
a plain mean. The self-loop has ``f = 0``, so every sum is at least 1.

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
from typing import Literal, NamedTuple

import jax
import jax.numpy as jnp

from jaxdenoise.graph import PaddedGraph

Assignment = Literal["paper", "translation_invariant"]
Layout = Literal["auto", "aggregate_first", "transform_first", "edges", "edges_aggregate_first", "edges_transform_first"]

ASSIGNMENTS = ("paper", "translation_invariant")
LAYOUTS = ("auto", "aggregate_first", "transform_first", "edges", "edges_aggregate_first", "edges_transform_first")

WEIGHT_STD = 0.05
BIAS_STD = 0.01

#: Edge features an assignment can add (see the module docstring), and how many numbers each gives.
EDGE_KINDS = {"bilateral": 2, "offsets": 3}
#: ``g`` of the neighbour weights: ``w = exp(-g r . f)``. A bilateral filter tuned on the training
#: meshes weighs by ``exp(-|n_i - n_j|^2 / (2 * 0.6^2))`` (``r`` of about 0.28 per unit of ``g``);
#: at Adam's 1e-3 a step moves ``r`` by about 1e-3, so that scale is a few hundred steps away.
NEIGHBOUR_WEIGHT_GAIN = 5.0
# exp of at most this: finite weights (in float32) even for a large negative r.
_MAX_WEIGHT_EXPONENT = 30.0


class EdgeGuide(NamedTuple):
    """Per-node data the edge features of a level are computed from (not the layer's input).

    Attributes:
      normals: ``[n_node_pad, 3]`` unit normals (zero on padding).
      positions: ``[n_node_pad, 3]`` positions.
      spacing: ``[n_node_pad]`` a positive length per node: distances are divided by the mean
        of two nodes' spacings, so the features count local edge lengths (1 on padding).
    """

    normals: jnp.ndarray
    positions: jnp.ndarray
    spacing: jnp.ndarray


def local_spacing(positions: jnp.ndarray, graph: PaddedGraph) -> jnp.ndarray:
    """``[n_node_pad]`` each node's mean distance to the positions of its graph neighbours
    (self-loops left out): on a facet graph of barycentres, about the local edge length. Nodes
    with no other neighbour, and padding, get 1, so that a division by it stays finite."""
    s, r = graph.senders, graph.receivers
    n = positions.shape[0]
    off = (s != r).astype(positions.dtype)  # padding edges are self-loops of the padding node
    d2 = jnp.sum((positions[s] - positions[r]) ** 2, axis=-1)
    # sqrt of a floored square: a finite gradient where two positions coincide.
    distance = jnp.sqrt(jnp.maximum(d2, 1e-24)) * off
    total = jax.ops.segment_sum(distance, r, num_segments=n, indices_are_sorted=True)
    count = jax.ops.segment_sum(off, r, num_segments=n, indices_are_sorted=True)
    mean = total / jnp.maximum(count, 1.0)
    return jnp.where(graph.node_mask & (count > 0) & (mean > 0), mean, 1.0)


def edge_guide(normals: jnp.ndarray, positions: jnp.ndarray, graph: PaddedGraph) -> EdgeGuide:
    """The :class:`EdgeGuide` of a level from its normals and positions."""
    return EdgeGuide(normals, positions, local_spacing(positions, graph))


def edge_features(kinds: tuple[str, ...], guide: EdgeGuide, receivers: jnp.ndarray, senders: jnp.ndarray) -> jnp.ndarray:
    """``[..., F]`` features of the edges ``senders -> receivers`` (index arrays of one shape),
    the kinds' features concatenated in order (:data:`EDGE_KINDS` gives their sizes)."""
    scale = 0.5 * (guide.spacing[receivers] + guide.spacing[senders])
    offset = (guide.positions[senders] - guide.positions[receivers]) / scale[..., None]
    parts = []
    for kind in kinds:
        if kind == "bilateral":
            dn = guide.normals[senders] - guide.normals[receivers]
            parts += [jnp.sum(dn * dn, axis=-1, keepdims=True), jnp.sum(offset * offset, axis=-1, keepdims=True)]
        elif kind == "offsets":
            parts.append(offset)
        else:
            raise ValueError(f"unknown edge feature kind {kind!r}; expected one of {', '.join(EDGE_KINDS)}")
    return jnp.concatenate(parts, axis=-1)


def n_edge_features(kinds: tuple[str, ...]) -> int:
    """How many edge features ``kinds`` give (the rows of a layer's ``e``)."""
    unknown = [k for k in kinds if k not in EDGE_KINDS]
    if unknown:
        raise ValueError(f"unknown edge feature kinds {unknown}; expected some of {', '.join(EDGE_KINDS)}")
    return sum(EDGE_KINDS[k] for k in kinds)


def pick_layout(d_in: int, d_out: int, m: int) -> str:
    """The layout that moves fewer numbers for a layer of shape ``d_in -> d_out``.

    Aggregate-first gathers ``K*D`` numbers per node and transform-first moves ``K*E`` (see the
    module docstring), and measured times on CPU follow that count (``python -m benchmarks.bench_network``):
    aggregate-first unless the input is the wider side.
    """
    del m
    return "aggregate_first" if d_in <= d_out else "transform_first"


def n_params(d_in: int, d_out: int, m: int = 9, assignment: Assignment = "paper", edge_features: int = 0,
             neighbour_weights: bool = False) -> int:
    """Closed-form parameter count of one layer: ``M D E + E + (2 or 1) M D + M``, plus ``F M``
    with ``edge_features`` F and ``2 M`` with ``neighbour_weights``."""
    n_assign = 2 if assignment == "paper" else 1
    return (m * d_in * d_out + d_out + n_assign * m * d_in + m + edge_features * m
            + (2 * m if neighbour_weights else 0))


def he_std(d_in: int, m: int) -> float:
    """The spread of each ``W_m`` that keeps a layer's output as large as its input through a
    leaky ReLU (He et al. 2015) while the assignment is uniform: the layer then applies the mean
    ``(1/M) sum_m W_m``, whose entries have variance ``std^2 / M``, and He asks ``2 / d_in``."""
    return float((2.0 * m / d_in) ** 0.5)


def init_params(key: jax.Array, d_in: int, d_out: int, m: int = 9, assignment: Assignment = "paper",
                weight_std: float = WEIGHT_STD, bias_std: float = BIAS_STD, edge_features: int = 0,
                neighbour_weights: bool = False, range_start: float = 0.0) -> dict:
    """Layer parameters: weights ~ N(0, ``weight_std``) (0.05, as the reference), biases (``b``,
    ``c``) ~ N(0, ``bias_std``) (0.01, the reference's; 0 starts them at zero), the assignment
    weights ``u`` and ``v`` ~ N(0, 0.05) (the reference's).

    Returns ``{"W": [M, D, E], "b": [E], "u": [D, M], "c": [M]}`` plus ``"v": [D, M]`` for the
    ``"paper"`` assignment, ``"e": [F, M]`` of zeros with ``edge_features`` F > 0 and ``"r": [2, M]``
    with ``neighbour_weights``, zeros except with ``range_start`` > 0: matrix m's coefficient of
    ``|n_i - n_j|^2`` (``g r``) then starts at ``range_start * m / (M - 1)``, from a plain mean to a
    range filter of that strength. At zeros the layer starts as it would without them. The other
    parameters are drawn as without them.
    """
    check_options(assignment=assignment)
    k_w, k_b, k_u, k_v, k_c = jax.random.split(key, 5)
    params = {
        "W": weight_std * jax.random.normal(k_w, (m, d_in, d_out), jnp.float32),
        "b": bias_std * jax.random.normal(k_b, (d_out,), jnp.float32),
        "u": WEIGHT_STD * jax.random.normal(k_u, (d_in, m), jnp.float32),
        "c": bias_std * jax.random.normal(k_c, (m,), jnp.float32),
    }
    if assignment == "paper":
        params["v"] = WEIGHT_STD * jax.random.normal(k_v, (d_in, m), jnp.float32)
    if edge_features:
        params["e"] = jnp.zeros((edge_features, m), jnp.float32)
    if neighbour_weights:
        spread = jnp.linspace(0.0, range_start, m) if m > 1 else jnp.full((1,), range_start)
        params["r"] = jnp.zeros((EDGE_KINDS["bilateral"], m), jnp.float32).at[0].set(spread / NEIGHBOUR_WEIGHT_GAIN)
    elif range_start:
        raise ValueError(f"range_start={range_start} starts neighbour weights, which are off (neighbour_weights=False)")
    return params


def check_options(assignment: str | None = None, layout: str | None = None) -> None:
    """Refuses an unknown assignment or layout, naming the known ones."""
    if assignment is not None and assignment not in ASSIGNMENTS:
        raise ValueError(f"assignment must be one of {ASSIGNMENTS}, got {assignment!r}")
    if layout is not None and layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")


class _EdgeTerms(NamedTuple):
    """What a layer adds to the paper's per edge: the edge-feature ``kinds`` of its logits, the
    level's ``guide``, and with neighbour weights ``inv_total [n_node_pad, M]``, one over each
    receiver's sum of weights (None without)."""

    kinds: tuple
    guide: EdgeGuide
    inv_total: jnp.ndarray | None


def assignment_logits(params: dict, x: jnp.ndarray, graph: PaddedGraph, assignment: Assignment,
                      edges: tuple | None = None) -> jnp.ndarray:
    """``[n_edge_pad, M]`` logits of eq. 2 on the edge list (the reference form); ``edges`` is
    ``(edge_kinds, guide)`` or None (see :func:`feast`)."""
    terms = None if edges is None else _EdgeTerms(edges[0], edges[1], None)
    return _edge_logits(params, x, graph.senders, graph.receivers, assignment, terms)


def unnormalised_weights(params: dict, guide: EdgeGuide, receivers: jnp.ndarray, senders: jnp.ndarray) -> jnp.ndarray:
    """``[..., M]`` the unnormalised weights ``w_ijm = exp(-g r_m . f_ij)`` of the edges
    ``senders -> receivers`` (see the module docstring)."""
    f = edge_features(("bilateral",), guide, receivers, senders)
    return jnp.exp(jnp.minimum(-NEIGHBOUR_WEIGHT_GAIN * (f @ params["r"]), _MAX_WEIGHT_EXPONENT))


def _inverse_totals(params, guide, graph: PaddedGraph) -> jnp.ndarray:
    """``[n_node_pad, M]``: one over each receiver's sum of neighbour weights over its edges (the
    self-loop's weight is 1, so the sum is at least 1 on real nodes); 0 on padding."""
    w = unnormalised_weights(params, guide, graph.receivers, graph.senders)
    total = jax.ops.segment_sum(w, graph.receivers, num_segments=graph.node_mask.shape[0], indices_are_sorted=True)
    return jnp.where(graph.node_mask[:, None], 1.0 / jnp.maximum(total, 1.0), 0.0)


def _with_edge_terms(logits, params, edges, receivers, senders):
    """``logits`` plus ``e_m . f_ij`` for the edges ``senders -> receivers`` (no kinds: as is)."""
    if edges is None or not edges.kinds:
        return logits
    return logits + edge_features(edges.kinds, edges.guide, receivers, senders) @ params["e"]


def _coefficients(logits, params, edges, receivers, senders):
    """What multiplies ``W_m x_j`` for the edges ``senders -> receivers``: the assignment's
    softmax, times the normalised neighbour weight where the layer has them (the uniform mean's
    ``1 / |S_i|`` is applied by :func:`feast` afterwards)."""
    q = jax.nn.softmax(logits, axis=-1)
    if edges is None or edges.inv_total is None:
        return q
    return q * unnormalised_weights(params, edges.guide, receivers, senders) * edges.inv_total[receivers]


def _edge_logits(params, x, senders, receivers, assignment, edges=None):
    # Per-node projections first ([n_node, M]), then gathered: O(M) per edge, not O(M D).
    xu = x @ params["u"]
    if assignment == "paper":
        logits = xu[receivers] + (x @ params["v"])[senders] + params["c"]
    else:
        # u.(x_j - x_i) = u.x_j - u.x_i: exact translation invariance up to rounding.
        logits = xu[senders] - xu[receivers] + params["c"]
    return _with_edge_terms(logits, params, edges, receivers, senders)


def _edge_coefficients(params, x, senders, receivers, assignment, edges=None):
    """``[n_edge, M]`` coefficients (:func:`_coefficients`) of an edge list."""
    logits = _edge_logits(params, x, senders, receivers, assignment, edges)
    return _coefficients(logits, params, edges, receivers, senders)


def _table_coefficients(params, x, neighbours, assignment, rows_are, edges=None):
    """``[n_node, K, M]`` coefficients (:func:`_coefficients`) of the table's edges.

    ``rows_are="receivers"``: entry (i, k) is the edge neighbours[i, k] -> i;
    ``rows_are="senders"``: entry (j, k) is the edge j -> neighbours[j, k] (the same edges in a
    symmetric graph, seen from the other end).
    """
    xu = x @ params["u"]
    own, other = xu[:, None, :], xu[neighbours]
    if assignment == "paper":
        xv = x @ params["v"]
        if rows_are == "receivers":
            logits = own + xv[neighbours] + params["c"]
        else:
            logits = other + xv[:, None, :] + params["c"]
    elif rows_are == "receivers":
        logits = other - own + params["c"]
    else:
        logits = own - other + params["c"]
    if edges is None:  # the paper's layer: nothing per edge but the softmax
        return jax.nn.softmax(logits, axis=-1)
    rows = jnp.broadcast_to(jnp.arange(x.shape[0])[:, None], neighbours.shape)
    receivers, senders = (rows, neighbours) if rows_are == "receivers" else (neighbours, rows)
    logits = _with_edge_terms(logits, params, edges, receivers, senders)
    return _coefficients(logits, params, edges, receivers, senders)


def _aggregate_first(params, x, graph: PaddedGraph, assignment, edges=None):
    """``[n_node, M*D]``: sum_j q_m(i, j) x_j per receiver, over the table then the overflow."""
    n_node, d_in = x.shape
    q = _table_coefficients(params, x, graph.neighbours, assignment, "receivers", edges)
    summed = jnp.einsum("nkm,nkd->nmd", q, x[graph.neighbours]).reshape(n_node, -1)
    return summed + _edges_aggregate(params, x, graph.overflow_senders, graph.overflow_receivers, assignment, True,
                                     edges)


def _edges_aggregate(params, x, s, r, assignment, sorted_receivers, edges=None):
    """``[n_node, M*D]`` of aggregate-first over an edge list: per edge ``q (outer) x_j``."""
    q = _edge_coefficients(params, x, s, r, assignment, edges)
    outer = (q[:, :, None] * x[s][:, None, :]).reshape(s.shape[0], -1)
    return jax.ops.segment_sum(outer, r, num_segments=x.shape[0], indices_are_sorted=sorted_receivers)


def _edges_transform(params, z, x, s, r, assignment, sorted_receivers, edges=None):
    """``[n_node, E]`` of transform-first over an edge list: gathers the M*E-wide ``Z[j]`` per edge."""
    q = _edge_coefficients(params, x, s, r, assignment, edges)
    messages = jnp.einsum("em,emf->ef", q, z[s])
    return jax.ops.segment_sum(messages, r, num_segments=x.shape[0], indices_are_sorted=sorted_receivers)


def _transform_first(params, z, x, graph: PaddedGraph, assignment, edges=None):
    """``[n_node, E]``: sum_j sum_m q_m(i, j) Z[j, m] with ``Z = x W`` (``z [n_node, M, E]``).

    Each sender computes the messages to all its table neighbours with one small contraction
    (no gather of the M*E-wide Z); the E-wide messages are then taken in receiver order and
    summed with a sorted segment sum.
    """
    n_node, _, d_out = z.shape
    q = _table_coefficients(params, x, graph.neighbours, assignment, "senders", edges)
    messages = jnp.einsum("nkm,nme->nke", q, z).reshape(-1, d_out)
    summed = jax.ops.segment_sum(
        messages[graph.edge_slots], graph.receivers, num_segments=n_node, indices_are_sorted=True
    )
    # Overflow edges of the receiver table, reversed, are the edges missing from sender rows.
    return summed + _edges_transform(params, z, x, graph.overflow_receivers, graph.overflow_senders, assignment, False,
                                     edges)


def _summed(params, x, guide, *, graph: PaddedGraph, assignment, layout, edge_kinds, weighted) -> jnp.ndarray:
    """``[n_node, E]``: sum over j in S_i and over m of q_m(x_i, x_j) W_m x_j, by ``layout``
    (with ``weighted``, each term times its normalised neighbour weight)."""
    w = params["W"]
    m, d_in, d_out = w.shape
    edges = None
    if edge_kinds or weighted:
        edges = _EdgeTerms(edge_kinds, guide, _inverse_totals(params, guide, graph) if weighted else None)
    if layout.endswith("transform_first"):
        z = jnp.einsum("nd,mde->nme", x, w)
        if layout == "transform_first":
            return _transform_first(params, z, x, graph, assignment, edges)
        return _edges_transform(params, z, x, graph.senders, graph.receivers, assignment, True, edges)
    if layout == "aggregate_first":
        aggregated = _aggregate_first(params, x, graph, assignment, edges)
    else:
        aggregated = _edges_aggregate(params, x, graph.senders, graph.receivers, assignment, True, edges)
    return aggregated @ w.reshape(m * d_in, d_out)


def _check_guided(params: dict, guide, key: str, wanted: tuple, option: str) -> None:
    """Refuses a guided option (``option`` names it, ending in "need(s)") without a guide or without
    ``params[key]`` of shape ``wanted``."""
    if guide is None:
        raise ValueError(f"{option} an EdgeGuide of the level (guide=...)")
    got = tuple(params[key].shape) if key in params else None
    if got != wanted:
        raise ValueError(f"{option} params['{key}'] of shape {wanted}, got {got}")


def feast(
    params: dict,
    x: jnp.ndarray,
    graph: PaddedGraph,
    *,
    assignment: Assignment = "paper",
    layout: Layout = "auto",
    checkpoint: bool = True,
    edge_kinds: tuple[str, ...] = (),
    guide: EdgeGuide | None = None,
    neighbour_weights: bool = False,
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
      edge_kinds: edge features added to the assignment (:data:`EDGE_KINDS`; an extension beyond
        the paper), from ``guide``; ``params`` then holds ``"e"`` (:func:`init_params` with
        ``edge_features=n_edge_features(edge_kinds)``).
      guide: the level's :class:`EdgeGuide`, needed with ``edge_kinds`` or ``neighbour_weights``.
      neighbour_weights: the mean over neighbours weighted per matrix by the learned
        ``exp(-g r_m . f_ij)`` (the module docstring; an extension beyond the paper); ``params``
        then holds ``"r"`` (:func:`init_params` with ``neighbour_weights=True``).
    """
    check_options(assignment, layout)
    w = params["W"]
    m, d_in, d_out = w.shape
    if x.shape[-1] != d_in:
        raise ValueError(f"x has {x.shape[-1]} features, W expects {d_in}")
    if edge_kinds:
        _check_guided(params, guide, "e", (n_edge_features(edge_kinds), m), f"edge_kinds {edge_kinds} need")
    if neighbour_weights:
        _check_guided(params, guide, "r", (EDGE_KINDS["bilateral"], m), "neighbour_weights=True needs")
    if layout == "auto":
        layout = pick_layout(d_in, d_out, m)
    elif layout == "edges":
        layout = "edges_" + pick_layout(d_in, d_out, m)
    # Empty table slots and padding edges read the padding node: it must hold zeros.
    x = jnp.where(graph.node_mask[:, None], x, 0.0)
    summed_fn = partial(_summed, graph=graph, assignment=assignment, layout=layout, edge_kinds=tuple(edge_kinds),
                        weighted=bool(neighbour_weights))
    # Recomputing the per-edge part in backward keeps no [n_node, K, ...] residuals.
    summed = (jax.checkpoint(summed_fn) if checkpoint else summed_fn)(
        params, x, guide if edge_kinds or neighbour_weights else None)
    # The weighted mean is normalised per edge already; the paper's mean divides by |S_i| here.
    if not neighbour_weights:
        summed = summed * graph.inv_support[:, None]
    y = summed + params["b"]
    return jnp.where(graph.node_mask[:, None], y, 0.0)
