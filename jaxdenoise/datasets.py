"""Datasets of (noisy, original) mesh pairs: the CNR file layout and procedural shapes.

The CNR layout (Wang et al. 2016; ``shared/meshes/synthetic`` follows it)::

    ROOT/{train,test}/original/NAME.ext
    ROOT/{train,test}/noisy/NAME_nK.ext     same faces and vertex order as NAME.ext

:class:`CNRDataset` lists the files of one split, pairs every noisy file with its original and,
when loading a pair, checks that the two share faces. :meth:`CNRDataset.fresh_pairs` draws new
noise on every original instead (the training set's originals mostly have no noisy file).
"""

from __future__ import annotations

import os
import re
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Sequence

import numpy as np
import trimesh

from jaxdenoise.io import FORMATS, load_mesh
from jaxdenoise.mesh import MeshError
from jaxdenoise.noise import add_noise

_NOISY_NAME = re.compile(r"^(?P<name>.+)_(?P<level>n\d+)$")


def default_meshes_dir() -> Path | None:
    """The reference meshes: ``$JAXDENOISE_MESHES`` where it is set (and only there), else
    ``../shared/meshes`` beside the repository; None where that folder is absent."""
    env = os.environ.get("JAXDENOISE_MESHES")
    candidate = Path(env) if env else Path(__file__).resolve().parent.parent.parent / "shared" / "meshes"
    return candidate if (candidate / "synthetic").is_dir() else None


@dataclass(frozen=True)
class PairEntry:
    """A noisy file and its original, not yet loaded."""

    name: str
    level: str
    noisy_path: Path
    original_path: Path


@dataclass
class MeshPair:
    """A loaded pair: ``noisy`` and ``original`` have the same faces in the same order."""

    name: str
    level: str | float
    noisy: trimesh.Trimesh
    original: trimesh.Trimesh
    seed: int | None = None  # the noise seed for a fresh pair, None for a file
    draw: int | None = None  # which draw of this mesh for a fresh pair, None for a file


def check_same_faces(noisy: trimesh.Trimesh, original: trimesh.Trimesh, what: str = "pair") -> None:
    """Raises :class:`MeshError` unless both meshes have identical faces and vertex counts."""
    if len(noisy.vertices) != len(original.vertices) or not np.array_equal(noisy.faces, original.faces):
        raise MeshError(
            f"{what}: the noisy mesh ({len(noisy.vertices)} vertices, {len(noisy.faces)} faces) and the original "
            f"({len(original.vertices)} vertices, {len(original.faces)} faces) do not share faces and vertex order"
        )


def noise_seed_of(seed: int, name: str, draw: int) -> int:
    """The noise seed of draw ``draw`` of mesh ``name`` under a run seed."""
    return int(np.random.SeedSequence([seed, zlib.crc32(name.encode()), draw]).generate_state(1)[0])


def _mesh_files(folder: Path) -> dict[str, Path]:
    if not folder.is_dir():
        return {}
    return {p.stem: p for p in sorted(folder.iterdir()) if p.is_file() and p.suffix.lower() in FORMATS}


class CNRDataset:
    """One split of a CNR-layout folder.

    Args:
      root: the folder holding ``train/`` and ``test/`` (e.g. ``shared/meshes/synthetic``).
      split: ``"train"`` or ``"test"``.
      levels: keep only noisy files of these levels (``("n2",)``); None keeps all.
      names: keep only these mesh names; None keeps all.

    Attributes:
      originals: ``{name: path}`` of every clean mesh of the split, paired or not.
      entries: the :class:`PairEntry` of every noisy file with an original, sorted by name, level.
      unpaired: noisy files with no original (reported, not an error).
    """

    def __init__(self, root: str | os.PathLike, split: str = "train", levels: Sequence[str] | None = None,
                 names: Sequence[str] | None = None):
        if split not in ("train", "test"):
            raise ValueError(f"split must be 'train' or 'test', got {split!r}")
        self.root = Path(root)
        folder = self.root / split
        if not (folder / "original").is_dir():
            raise FileNotFoundError(f"{folder / 'original'} does not exist: not a CNR-layout folder")
        self.split = split
        self.originals = _mesh_files(folder / "original")
        if names is not None:
            self.originals = {n: p for n, p in self.originals.items() if n in set(names)}
        self.entries: list[PairEntry] = []
        self.unpaired: list[Path] = []
        for stem, path in _mesh_files(folder / "noisy").items():
            match = _NOISY_NAME.match(stem)
            if match is None:
                self.unpaired.append(path)
                continue
            name, level = match["name"], match["level"]
            if levels is not None and level not in levels:
                continue
            if name not in self.originals:
                if names is None:
                    self.unpaired.append(path)
                continue
            self.entries.append(PairEntry(name, level, path, self.originals[name]))
        self.entries.sort(key=lambda e: (e.name, e.level))

    def __len__(self) -> int:
        return len(self.entries)

    def __getitem__(self, index: int) -> MeshPair:
        """Loads the index-th file pair; raises :class:`MeshError` if they do not share faces."""
        entry = self.entries[index]
        noisy, original = load_mesh(entry.noisy_path), load_mesh(entry.original_path)
        check_same_faces(noisy, original, f"{entry.noisy_path.name} vs {entry.original_path.name}")
        return MeshPair(entry.name, entry.level, noisy, original)

    def __iter__(self) -> Iterator[MeshPair]:
        for i in range(len(self)):
            yield self[i]

    def load_original(self, name: str) -> trimesh.Trimesh:
        if name not in self.originals:
            raise ValueError(f"no original named {name!r} in this split; it has {len(self.originals)}: "
                             f"{', '.join(sorted(self.originals))}")
        return load_mesh(self.originals[name])

    def fresh_pairs(self, level: str | float = "n2", seed: int = 0, draws: int = 1, kind: str = "normal",
                    names: Sequence[str] | None = None) -> Iterator[MeshPair]:
        """Noisy versions of every original (or of ``names``) drawn afresh with :func:`add_noise`.

        The noise of draw d of mesh NAME is seeded by ``(seed, crc32(NAME), d)``: a run is
        reproducible, every mesh and draw gets its own noise, and a mesh's noise does not depend
        on which other meshes are chosen.
        """
        chosen = sorted(self.originals) if names is None else list(names)
        for name in chosen:
            original = self.load_original(name)
            for d in range(draws):
                noise_seed = noise_seed_of(seed, name, d)
                yield MeshPair(name, level, add_noise(original, level, kind=kind, seed=noise_seed), original, noise_seed, d)


def fresh_pairs(originals: Sequence[tuple[str, trimesh.Trimesh]], level: str | float = "n2", seed: int = 0,
                draws: int = 1, kind: str = "normal") -> list[MeshPair]:
    """Noisy versions of in-memory ``(name, mesh)`` originals, seeded as in :meth:`CNRDataset.fresh_pairs`."""
    out = []
    for name, original in originals:
        for d in range(draws):
            noise_seed = noise_seed_of(seed, name, d)
            out.append(MeshPair(name, level, add_noise(original, level, kind=kind, seed=noise_seed), original, noise_seed, d))
    return out


def procedural_pairs(n_meshes: int = 12, level: str | float = "n2", seed: int = 0, min_faces: int = 5_000,
                     max_faces: int = 50_000) -> list[MeshPair]:
    """Pairs over :func:`jaxdenoise.procedural.procedural_dataset`: needs no files."""
    from jaxdenoise.procedural import procedural_dataset

    return fresh_pairs(procedural_dataset(n_meshes, seed, min_faces, max_faces), level, seed=seed)
