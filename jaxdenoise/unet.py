"""The three-level graph U-Net of paper 4.1 / 6.1 (reference.md, "Network").

    level 0: conv 6->32 lrelu                         --skip0-->  concat(up0, skip0) conv 64->32 lrelu -> head
      max-pool                                                    unpool, conv 64->32
    level 1: conv 32->64 lrelu                        --skip1-->  concat(up1, skip1) conv 128->64 lrelu
      max-pool                                                    unpool, conv 128->64
    level 2: conv 64->128 lrelu, conv 128->128 lrelu  ----------^

Head: dense 32->1024 lrelu, dense 1024->3, normalised to unit length. Every conv is FeaSt
(:mod:`jaxdenoise.feast`). Pooling is a max over each coarse node's children
(``hierarchy.clusters``), unpooling copies a coarse node's features to its children.

Functional API: :func:`init_params` and :func:`apply` on a nested dict of arrays, so the
parameters are a plain pytree for optax and checkpoints; :class:`UNetConfig` is static under jit.
Padding rows of every level stay exactly zero.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import jax
import jax.numpy as jnp

from jaxdenoise import feast as fst
from jaxdenoise import frame as frames
from jaxdenoise.blend_bases import BLEND_BILATERAL, blending_normals, unit
from jaxdenoise.graph import Hierarchy, PaddedGraph

N_LEVELS = 3
FRAMES = frames.FRAMES
WEIGHT_INITS = ("reference", "he")
COARSE_HEADS = ("direct", "residual")
BIAS_INITS = ("random", "zero")
EDGE_INPUTS = ("none", "bilateral")
POSITIONS = ("features", "assignment")
HEAD_OUTPUTS = ("free", "blend")
NEIGHBOUR_WEIGHTS = ("uniform", "bilateral")
NEIGHBOUR_STARTS = ("uniform", "spread")
# The level each convolution runs on (conv_shapes' names).
CONV_LEVELS = {"down0": 0, "down1": 1, "bottom0": 2, "bottom1": 2, "up1": 1, "fuse1": 1, "up0": 0, "fuse0": 0}


# Fields of older model files and checkpoints that no longer exist, with the one value under which
# the network computed what it computes now; the research that used other values is in
# experiments/FINDINGS.md ("Archived").
RETIRED_FIELDS = {"frame_rings": 1, "assignment_init_std": fst.WEIGHT_STD, "barycentre_features": True,
                  "prefilter": "none", "head_sees_bases": False}


@dataclass(frozen=True)
class UNetConfig:
    """Network options (hashable: pass as a static argument to jit).

    Attributes:
      m: FeaSt weight matrices per convolution (paper 6.1: 9).
      widths: feature widths of levels 0, 1, 2 (32, 64, 128).
      head_width: hidden width of the per-face dense head (1024).
      in_features: input width: 6 for ``[normal, barycentre]``, one more with ``border_channel``
        and one more with ``noise_channel``. Stated, not derived, so a saved config says what its
        first layer takes; a mismatch is refused.
      assignment: FeaSt assignment, ``"paper"`` (eq. 2) or ``"translation_invariant"`` (FeaStNet).
      layout: FeaSt layout (:data:`jaxdenoise.feast.LAYOUTS`); ``"auto"`` picks by layer shape.
      multi_scale: dense heads at levels 1 and 2 too (paper 6.5); :func:`apply` then returns the
        normals of every level, finest first.
      negative_slope: leaky ReLU slope (0.1).
      checkpoint: recompute each convolution's per-edge work in backward (less memory).
      frame: ``"none"`` (the paper: absolute coordinates) or ``"principal_axes"``: inputs are
        expressed in the principal-axis frame of the barycentres and the normals rotated back
        (:mod:`jaxdenoise.frame`), so the network is rotation-equivariant by construction.
      head_sees_normal: the level-0 head also gets each face's own input normal (not in the
        paper): a FeaSt layer only sees a face's normal mixed with its neighbours'.
      weight_init: ``"reference"`` (every weight ~ N(0, 0.05), the authors') or ``"he"``: each
        layer scaled to its width, so the signal keeps its size down the U-Net.
      coarse_heads: ``"direct"`` (the paper) or ``"residual"``: each coarse head corrects the
        pooled normals of the level above, starting at zero, so eq. 10 starts from known normals.
      filter_blend: 0 (the paper) or K >= 1: the level-0 head also adds a learned per-face blend
        of the face's noisy normal and its 1..K-pass neighbourhood means (not in the paper; the
        blend weights start at zero, so a network trained without them keeps its output).
      blend_bilateral: with ``filter_blend``, B more blend bases: the normal after 1..B passes of
        bilateral normal filtering (:func:`jaxdenoise.blend_bases.bilateral_passes`), which keeps the
        creases a mean blurs.
      border_channel: a seventh input (paper 7.3, for scans with holes and loose parts): 1 on
        faces with an edge on the mesh's boundary, 0 elsewhere (:func:`jaxdenoise.mesh.border_faces`
        of the whole mesh, also in patches); needs ``in_features=7``. Like the other inputs it
        goes through the convolutions and the coarsening; frames rotate only the first six.
      bias_init: ``"random"`` (the reference: every bias and assignment constant ~ N(0, 0.01)) or
        ``"zero"``: the FeaSt biases ``b``, assignment constants ``c`` and the dense heads' biases
        start at 0 (every weight is drawn as with ``"random"``).
      edge_inputs: ``"none"`` (the paper) or ``"bilateral"``, an extension beyond the paper: the
        assignment of each level-0 convolution (``down0``, ``up0``, ``fuse0``) also gets
        ``|n_i - n_j|^2`` and ``|p_i - p_j|^2`` in local spacings, from the input normals and
        barycentres (:func:`jaxdenoise.feast.edge_features`), so a layer can weigh a neighbour as
        a bilateral filter does. Rotation-invariant; the coarse levels keep the paper's assignment
        (their pooled normals are means over clusters, already blurred across creases). Their
        weights start at zero, so the network starts as it would without them.
      positions: ``"features"`` (the paper: the barycentres are input features of ``down0``) or
        ``"assignment"`` (the authors' architecture 9): the weight matrices see the normals only,
        and every convolution's assignment gets the offsets ``(p_j - p_i)`` in local spacings,
        translation-invariant, from the barycentres at level 0 and their cluster means at levels
        1 and 2 (:func:`jaxdenoise.feast.edge_features`, ``"offsets"``).
      noise_channel: one more input after the others (beyond the paper): the input's estimated
        noise level (:func:`jaxdenoise.noise_level.noise_channel`, from the mesh alone: near 0 on
        a clean mesh, about 0.45 / 0.85 / 1.2 at the paper's n1 / n2 / n3), the same on every face
        of the whole mesh (of the training example's patch in training), so the network can
        filter as hard as the noise asks and leave a clean mesh alone. Not rotated by a frame.
      head_output: ``"free"`` (the paper's head, plus the blend where ``filter_blend`` is on) or
        ``"blend"`` (beyond the paper; needs ``filter_blend``): the level-0 head's normal is the
        blend of its bases alone, with no free output of its own, and the blend starts at the noisy
        normal (weight one on it), so the network starts as the identity and can only weigh
        filtered normals, never make up one. A crease kept by the noisy normal or a bilateral
        pass stays a blend weight away.
      neighbour_weights: ``"uniform"`` (the paper: each convolution takes the plain mean over a
        face's neighbours) or ``"bilateral"``, an extension beyond the paper: each level-0
        convolution's mean is weighted per weight matrix by ``exp(-g r_m . f_ij)``, with ``f_ij``
        the input normals' ``|n_i - n_j|^2`` and the barycentres' ``|p_i - p_j|^2`` in local
        spacings and ``r`` learned (:mod:`jaxdenoise.feast`), normalised over the neighbours, so a
        matrix can filter as a bilateral filter does and leave out the far side of a crease,
        which the assignment's softmax over matrices cannot. ``r`` starts at zero, so the network
        starts as the paper's. Rotation-invariant; the coarse levels keep the plain mean.
      neighbour_start: where ``neighbour_weights`` start: ``"uniform"`` (``r = 0``, the paper's
        mean) or ``"spread"``: the matrices' range coefficients spread from 0 to twice the blend's
        bilateral passes' (:data:`jaxdenoise.blend_bases.BLEND_BILATERAL`), so the layers have range-filtered
        neighbourhoods of several strengths from the first step instead of having to find them.
    """

    m: int = 9
    widths: tuple[int, int, int] = (32, 64, 128)
    head_width: int = 1024
    in_features: int = 6
    assignment: str = "paper"
    layout: str = "auto"
    multi_scale: bool = False
    negative_slope: float = 0.1
    checkpoint: bool = True
    frame: str = "none"
    head_sees_normal: bool = False
    weight_init: str = "reference"
    coarse_heads: str = "direct"
    filter_blend: int = 0
    blend_bilateral: int = 0
    border_channel: bool = False
    bias_init: str = "random"
    edge_inputs: str = "none"
    positions: str = "features"
    head_output: str = "free"
    noise_channel: bool = False
    neighbour_weights: str = "uniform"
    neighbour_start: str = "uniform"

    def __post_init__(self):
        if len(self.widths) != N_LEVELS:
            raise ValueError(f"widths needs {N_LEVELS} entries, got {self.widths}")
        if self.in_features < 6:
            raise ValueError(f"in_features must be at least 6 (normal and barycentre), got {self.in_features}")
        for name in ("border_channel", "noise_channel"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        # Nothing builds other inputs, so any other width would fail deep in the first convolution.
        inputs = ["normal", "barycentre"] + ["border"] * self.border_channel + ["noise"] * self.noise_channel
        wanted = 6 + self.border_channel + self.noise_channel
        if self.in_features != wanted:
            raise ValueError(f"in_features={self.in_features} does not match border_channel={self.border_channel}, "
                             f"noise_channel={self.noise_channel}: the inputs are {', '.join(inputs)} ({wanted}), "
                             f"so set in_features={wanted}")
        if self.frame not in FRAMES:
            raise ValueError(f"frame must be one of {FRAMES}, got {self.frame!r}")
        if self.weight_init not in WEIGHT_INITS:
            raise ValueError(f"weight_init must be one of {WEIGHT_INITS}, got {self.weight_init!r}")
        if self.coarse_heads not in COARSE_HEADS:
            raise ValueError(f"coarse_heads must be one of {COARSE_HEADS}, got {self.coarse_heads!r}")
        for name in ("filter_blend", "blend_bilateral"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be 0 (off) or a whole number of passes >= 1, got {value!r}")
        if self.blend_bilateral and not self.filter_blend:
            raise ValueError(f"blend_bilateral={self.blend_bilateral} adds bases to the blend of filter_blend, "
                             f"which is off (0): set filter_blend >= 1 too")
        for name, allowed in (("bias_init", BIAS_INITS), ("edge_inputs", EDGE_INPUTS), ("positions", POSITIONS),
                              ("head_output", HEAD_OUTPUTS), ("neighbour_weights", NEIGHBOUR_WEIGHTS),
                              ("neighbour_start", NEIGHBOUR_STARTS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")
        if self.head_output == "blend" and not self.filter_blend:
            raise ValueError("head_output='blend' makes the head's normal a blend of filtered normals, and "
                             "filter_blend is off (0): set filter_blend >= 1 too")
        if self.neighbour_start != "uniform" and self.neighbour_weights == "uniform":
            raise ValueError(f"neighbour_start={self.neighbour_start!r} starts neighbour weights, which are off "
                             f"(neighbour_weights='uniform'): set neighbour_weights='bilateral' too")
        fst.check_options(self.assignment, self.layout)

    @property
    def blend_bases(self) -> int:
        """How many normals the level-0 head blends: the noisy one, ``filter_blend`` means and
        ``blend_bilateral`` bilateral passes (0 without the blend)."""
        return self.filter_blend + 1 + self.blend_bilateral if self.filter_blend else 0

    def replace(self, **changes) -> "UNetConfig":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """JSON-able fields (tuples as lists)."""
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}

    @classmethod
    def from_dict(cls, fields: dict, source: str = "config") -> "UNetConfig":
        """The config of a saved dict; retired fields (:data:`RETIRED_FIELDS`) are accepted only at
        the value under which they change nothing, so an old file is read exactly or refused."""
        fields = dict(fields)
        for name, neutral in RETIRED_FIELDS.items():
            if name in fields and fields.pop(name) != neutral:
                raise ValueError(f"{source} uses the retired network option {name}; it is archived "
                                 f"(experiments/FINDINGS.md) and this version cannot run it")
        if "widths" in fields:
            fields["widths"] = tuple(int(w) for w in fields["widths"])
        unknown = sorted(set(fields) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise ValueError(f"{source} has unknown network options: {', '.join(unknown)}")
        return cls(**fields)


def conv_shapes(config: UNetConfig) -> dict[str, tuple[int, int]]:
    """``name -> (d_in, d_out)`` of every convolution, in the order they run."""
    w0, w1, w2 = config.widths
    # With positions="assignment" the barycentres (columns 3-5) go to the assignment only.
    first = config.in_features - (3 if config.positions == "assignment" else 0)
    return {
        "down0": (first, w0),
        "down1": (w0, w1),
        "bottom0": (w1, w2),
        "bottom1": (w2, w2),
        "up1": (w2, w1),
        "fuse1": (2 * w1, w1),
        "up0": (w1, w0),
        "fuse0": (2 * w0, w0),
    }


def head_inputs(config: UNetConfig) -> dict[str, int]:
    """``head name -> input width``: the level-0 head, plus levels 1 and 2 when multi-scale."""
    w0, w1, w2 = config.widths
    heads = {"head0": w0 + (3 if config.head_sees_normal else 0)}
    if config.multi_scale:
        heads.update({"head1": w1, "head2": w2})
    return heads


def edge_kinds(config: UNetConfig, name: str) -> tuple[str, ...]:
    """The edge features (:data:`jaxdenoise.feast.EDGE_KINDS`) the assignment of convolution
    ``name`` gets: ``"bilateral"`` at level 0 with ``edge_inputs``, ``"offsets"`` everywhere
    with ``positions="assignment"``."""
    kinds = ()
    if config.edge_inputs == "bilateral" and CONV_LEVELS[name] == 0:
        kinds += ("bilateral",)
    if config.positions == "assignment":
        kinds += ("offsets",)
    return kinds


def neighbour_weighted(config: UNetConfig, name: str) -> bool:
    """Whether convolution ``name`` weighs its neighbours (``neighbour_weights``: level 0 only)."""
    return config.neighbour_weights == "bilateral" and CONV_LEVELS[name] == 0


def n_params(config: UNetConfig) -> int:
    """Closed-form parameter count."""
    convs = sum(fst.n_params(d, e, config.m, config.assignment, fst.n_edge_features(edge_kinds(config, name)),
                             neighbour_weighted(config, name))
                for name, (d, e) in conv_shapes(config).items())
    h = config.head_width
    heads = sum(d * h + h + h * 3 + 3 for d in head_inputs(config).values())
    blend = (h + 1) * config.blend_bases
    free = h * 3 + 3 if config.head_output == "blend" else 0  # head0 has no free output
    return convs + heads + blend - free


def _dense_init(key, d_in, d_out, std=fst.WEIGHT_STD, bias_std=fst.BIAS_STD):
    k_w, k_b = jax.random.split(key)
    return {
        "w": std * jax.random.normal(k_w, (d_in, d_out), jnp.float32),
        "b": bias_std * jax.random.normal(k_b, (d_out,), jnp.float32),
    }


def init_params(key: jax.Array, config: UNetConfig = UNetConfig()) -> dict:
    """A nested dict: one FeaSt layer per name of :func:`conv_shapes`, and the dense heads."""
    convs = conv_shapes(config)
    heads = head_inputs(config)
    keys = jax.random.split(key, len(convs) + 2 * len(heads))
    params = {}
    he = config.weight_init == "he"
    bias_std = 0.0 if config.bias_init == "zero" else fst.BIAS_STD
    # "spread": up to twice the coefficient of |n_i - n_j|^2 in the blend's bilateral passes.
    range_start = 2.0 / (2.0 * BLEND_BILATERAL["sigma_range"] ** 2) if config.neighbour_start == "spread" else 0.0
    for k, (name, (d_in, d_out)) in zip(keys, convs.items()):
        std = fst.he_std(d_in, config.m) if he else fst.WEIGHT_STD
        params[name] = fst.init_params(k, d_in, d_out, config.m, config.assignment, weight_std=std, bias_std=bias_std,
                                       edge_features=fst.n_edge_features(edge_kinds(config, name)),
                                       neighbour_weights=neighbour_weighted(config, name),
                                       range_start=range_start if neighbour_weighted(config, name) else 0.0)
    head_keys = keys[len(convs):]
    for i, (name, d_in) in enumerate(heads.items()):
        params[name] = {
            "hidden": _dense_init(head_keys[2 * i], d_in, config.head_width,
                                  (2.0 / d_in) ** 0.5 if he else fst.WEIGHT_STD, bias_std),
            "out": _dense_init(head_keys[2 * i + 1], config.head_width, 3,
                               (1.0 / config.head_width) ** 0.5 if he else fst.WEIGHT_STD, bias_std),
        }
        if name != "head0" and config.coarse_heads == "residual":  # starts at the pooled normals
            params[name]["out"] = jax.tree_util.tree_map(jnp.zeros_like, params[name]["out"])
    if config.filter_blend:  # zero: the head's normal is at first its own output alone
        params["head0"]["blend"] = {"w": jnp.zeros((config.head_width, config.blend_bases), jnp.float32),
                                    "b": jnp.zeros((config.blend_bases,), jnp.float32)}
    if config.head_output == "blend":  # no free output; the blend starts at the noisy normal (basis 0)
        del params["head0"]["out"]
        params["head0"]["blend"]["b"] = params["head0"]["blend"]["b"].at[0].set(1.0)
    return params


def max_pool(x: jnp.ndarray, cluster: jnp.ndarray, coarse: PaddedGraph) -> jnp.ndarray:
    """``[n_fine_pad, C] -> [n_coarse_pad, C]``: max over each coarse node's children.

    Coarse nodes with no child (segment max gives -inf) and padding nodes get 0.
    """
    n_coarse = coarse.node_mask.shape[0]
    pooled = jax.ops.segment_max(x, cluster, num_segments=n_coarse)
    keep = coarse.node_mask[:, None] & jnp.isfinite(pooled)
    return jnp.where(keep, pooled, 0.0)


def unpool(x: jnp.ndarray, cluster: jnp.ndarray, fine: PaddedGraph) -> jnp.ndarray:
    """``[n_coarse_pad, C] -> [n_fine_pad, C]``: each fine node copies its cluster's features."""
    return jnp.where(fine.node_mask[:, None], x[cluster], 0.0)


# Rows per block of a dense head. Its hidden layer is ``head_width`` numbers per row, hundreds of
# MB over a large mesh at once; block by block it stays in the processor's cache (with the
# overlap in pipeline.denoise, part of what start_ab.json measures at 100k faces).
HEAD_BLOCK_ROWS = 1024


def _head_block(params, x, slope, bases):
    hidden = jax.nn.leaky_relu(x @ params["hidden"]["w"] + params["hidden"]["b"], slope)
    if bases is None:
        return hidden @ params["out"]["w"] + params["out"]["b"]
    if "out" not in params:  # UNetConfig.head_output="blend": the blend alone
        weights = hidden @ params["blend"]["w"] + params["blend"]["b"]
        return jnp.einsum("kp,kpc->kc", weights, bases)
    # The output and the blend weights in one product: the hidden rows are read once.
    w = jnp.concatenate([params["out"]["w"], params["blend"]["w"]], axis=1)
    b = jnp.concatenate([params["out"]["b"], params["blend"]["b"]])
    both = hidden @ w + b
    return both[:, :3] + jnp.einsum("kp,kpc->kc", both[:, 3:], bases)


def _head_output(params, x, slope, bases=None, block_rows: int | None = None):
    """A dense head's output before normalising; with ``bases`` ``[k, config.blend_bases, 3]``
    (:func:`jaxdenoise.blend_bases.blending_normals`) plus its per-row blend of them. Rows are independent, so they run
    in blocks of ``block_rows`` (the result does not depend on it beyond rounding)."""
    n, block_rows = x.shape[0], block_rows or HEAD_BLOCK_ROWS
    if n <= block_rows:
        return _head_block(params, x, slope, bases)
    pad = -n % block_rows
    blocks = lambda a: jnp.pad(a, [(0, pad)] + [(0, 0)] * (a.ndim - 1)).reshape(  # noqa: E731
        (n + pad) // block_rows, block_rows, *a.shape[1:])
    xs = (blocks(x), None if bases is None else blocks(bases))
    out = jax.lax.map(lambda xb: _head_block(params, xb[0], slope, xb[1]), xs)
    return out.reshape(n + pad, -1)[:n]


def _head(params, x, slope, bases=None):
    return unit(_head_output(params, x, slope, bases))


def mean_pool_normals(normals: jnp.ndarray, cluster: jnp.ndarray, coarse: PaddedGraph) -> jnp.ndarray:
    """``[n_fine_pad, 3] -> [n_coarse_pad, 3]``: the normalised mean of each cluster's normals
    (padding rows are zero, so they add nothing); zero on padding nodes."""
    pooled = jax.ops.segment_sum(normals, cluster, num_segments=coarse.node_mask.shape[0])
    return jnp.where(coarse.node_mask[:, None], unit(pooled), 0.0)


def mean_pool_positions(positions: jnp.ndarray, cluster: jnp.ndarray, fine: PaddedGraph,
                        coarse: PaddedGraph) -> jnp.ndarray:
    """``[n_fine_pad, 3] -> [n_coarse_pad, 3]``: the mean position of each cluster's children
    (the fine level's padding rows left out); zero on padding nodes and childless ones."""
    n_coarse = coarse.node_mask.shape[0]
    real = fine.node_mask.astype(positions.dtype)
    positions = jnp.where(fine.node_mask[:, None], positions, 0.0)
    summed = jax.ops.segment_sum(positions, cluster, num_segments=n_coarse)
    count = jax.ops.segment_sum(real, cluster, num_segments=n_coarse)
    return jnp.where(coarse.node_mask[:, None] & (count[:, None] > 0), summed / jnp.maximum(count, 1.0)[:, None], 0.0)


def level_guides(features: jnp.ndarray, hierarchy: Hierarchy) -> tuple[fst.EdgeGuide, ...]:
    """The :class:`jaxdenoise.feast.EdgeGuide` of each level: the input normals and barycentres of
    ``features`` at level 0, their cluster means (normals normalised) at levels 1 and 2."""
    graphs, clusters = hierarchy.graphs, hierarchy.clusters
    mask = graphs[0].node_mask[:, None]
    normals, positions = jnp.where(mask, features[:, :3], 0.0), jnp.where(mask, features[:, 3:6], 0.0)
    guides = [fst.edge_guide(normals, positions, graphs[0])]
    for cluster, fine, coarse in zip(clusters, graphs[:-1], graphs[1:]):
        normals = mean_pool_normals(normals, cluster, coarse)
        positions = mean_pool_positions(positions, cluster, fine, coarse)
        guides.append(fst.edge_guide(normals, positions, coarse))
    return tuple(guides)


def apply(
    params: dict,
    features: jnp.ndarray,
    hierarchy: Hierarchy,
    config: UNetConfig = UNetConfig(),
    rows: jnp.ndarray | None = None,
    frame_rotation: jnp.ndarray | None = None,
    patch: jnp.ndarray | None = None,
):
    """Denoised unit normals.

    Args:
      params: from :func:`init_params` with the same ``config``.
      features: ``[n_node_pad, in_features]`` of level 0, ``[normal, barycentre]`` per face.
      hierarchy: the padded three-level :class:`Hierarchy` (a pytree; fine to pass through jit).
      config: static options.
      rows: optional ``[k]`` int32 level-0 rows; the head then runs on those rows only (training
        on sampled faces) and the result is ``[k, 3]``. Ignored for the coarse heads.
      frame_rotation: optional ``[3, 3]`` rotation: the network then works in the frame
        ``frame_rotation @ axes`` and rotates its normals back (test-time frame averaging, and
        training in every sign choice of the principal axes).
      patch: optional ``[n_node_pad]`` int, the patch of each level-0 row when ``hierarchy`` holds
        several disjoint patches (a training batch), for the bilateral blend's per-patch spacing.

    Returns:
      ``[n_node_pad, 3]`` (or ``[k, 3]``) unit normals, zero on padding rows; with
      ``multi_scale``, a tuple of the normals of levels 0, 1, 2.
    """
    g0, g1, g2 = hierarchy.graphs
    c0, c1 = hierarchy.clusters
    slope = config.negative_slope

    def conv(name, x, graph):
        kinds, weighted = edge_kinds(config, name), neighbour_weighted(config, name)
        return fst.feast(
            params[name], x, graph, assignment=config.assignment, layout=config.layout, checkpoint=config.checkpoint,
            edge_kinds=kinds, guide=guides[CONV_LEVELS[name]] if kinds or weighted else None,
            neighbour_weights=weighted,
        )

    act = lambda x: jax.nn.leaky_relu(x, slope)  # noqa: E731
    axes = frames.principal_axes(features[:, 3:6], g0.node_mask) if config.frame == "principal_axes" else None
    if frame_rotation is not None:
        axes = frame_rotation if axes is None else frame_rotation @ axes
    if axes is not None:
        features = frames.to_frame(features, axes)
        back = lambda normals: frames.from_frame(normals, axes)  # noqa: E731
    else:
        back = lambda normals: normals  # noqa: E731
    # The noisy normals in the frame the network works in, so the blend is there too.
    bases = blending_normals(features, g0, config, patch) if config.filter_blend else None
    guided = config.edge_inputs != "none" or config.positions != "features" or config.neighbour_weights != "uniform"
    guides = level_guides(features, hierarchy) if guided else None
    first = features
    if config.positions == "assignment":  # the barycentres reach the assignment only, through the guides
        first = jnp.concatenate([features[:, :3], features[:, 6:]], axis=-1)
    skip0 = act(conv("down0", first, g0))
    skip1 = act(conv("down1", max_pool(skip0, c0, g1), g1))
    x2 = act(conv("bottom0", max_pool(skip1, c1, g2), g2))
    x2 = act(conv("bottom1", x2, g2))
    x1 = conv("up1", unpool(x2, c1, g1), g1)
    x1 = act(conv("fuse1", jnp.concatenate([x1, skip1], axis=-1), g1))
    x0 = conv("up0", unpool(x1, c0, g0), g0)
    x0 = act(conv("fuse0", jnp.concatenate([x0, skip0], axis=-1), g0))

    if config.head_sees_normal:  # appended last, so a head trained without it is the first rows
        x0 = jnp.concatenate([x0, features[:, :3]], axis=-1)
    if rows is None:
        normals0 = jnp.where(g0.node_mask[:, None], _head(params["head0"], x0, slope, bases), 0.0)
    else:
        bases = None if bases is None else bases[rows]
        normals0 = jnp.where(g0.node_mask[rows][:, None], _head(params["head0"], x0[rows], slope, bases), 0.0)
    if not config.multi_scale:
        return back(normals0)
    if config.coarse_heads == "direct":
        normals1 = jnp.where(g1.node_mask[:, None], _head(params["head1"], x1, slope), 0.0)
        normals2 = jnp.where(g2.node_mask[:, None], _head(params["head2"], x2, slope), 0.0)
    else:
        if rows is not None:
            raise ValueError("coarse_heads='residual' pools every face's normal: call apply without rows")
        # In the frame the network works in (normals0 is still there), so the residual is too.
        normals1 = unit(mean_pool_normals(normals0, c0, g1) + _head_output(params["head1"], x1, slope))
        normals1 = jnp.where(g1.node_mask[:, None], normals1, 0.0)
        normals2 = unit(mean_pool_normals(normals1, c1, g2) + _head_output(params["head2"], x2, slope))
        normals2 = jnp.where(g2.node_mask[:, None], normals2, 0.0)
    return back(normals0), back(normals1), back(normals2)
