"""Reading and writing triangle meshes: OBJ, OFF, PLY and STL (numpy and trimesh, no JAX).

Reading keeps the file as it is: :func:`load_mesh` returns a ``trimesh.Trimesh`` (built with
``process=False``) with the file's vertices and faces in the file's order, duplicate vertices,
repeated faces and unreferenced vertices included, so a denoised file has the faces and vertex
numbering of its input (and a noisy file can be compared vertex by vertex with its original).
Polygons become fans of triangles around their first corner. Every failure is a one-line
:class:`~jaxdenoise.mesh.MeshError` that names the file and the problem.

OBJ and OFF are read by small parsers of our own (only ``v``/``f`` records and the counts
matter; trimesh splits OBJ vertices along texture seams); PLY and STL go through trimesh.

Writing is lossless where the format can hold float64: PLY as binary doubles, OBJ and OFF with
the shortest decimal that reads back to the same double. STL holds float32 by definition: it is
written, with a :class:`PrecisionWarning` where that moves vertices by more than a millionth of
the bounding-box diagonal. Files are written to a temporary file beside the target and renamed
into place, so an error or Ctrl-C never leaves a partial or empty file.
"""

from __future__ import annotations

import io as _stdio
import os
import secrets
import warnings
from pathlib import Path

import numpy as np
import trimesh

from jaxdenoise.mesh import MeshError, merge_duplicate_vertices, validate
from jaxdenoise.options import MESH_FORMATS, check_output_path, mesh_format

FORMATS = MESH_FORMATS

# float32 rounding of STL coordinates above this share of the bounding-box diagonal is warned of.
STL_TOLERANCE = 1e-6


class PrecisionWarning(UserWarning):
    """A format that cannot hold the mesh's coordinates exactly (STL: float32)."""


# --------------------------------------------------------------------------------------- reading


def _format(name, file_type) -> str:
    try:
        return mesh_format(name, file_type)
    except ValueError as error:
        raise MeshError(str(error)) from None


def load_mesh(path: str | os.PathLike, file_type: str | None = None, *, merge_vertices: bool = False) -> trimesh.Trimesh:
    """Reads a triangle mesh from an OBJ, OFF, PLY or STL file, keeping it as it is.

    Args:
      path: the file; its extension names the format unless ``file_type`` does.
      file_type: ``"obj"``, ``"off"``, ``"ply"`` or ``"stl"`` (with or without the dot).
      merge_vertices: merge vertices at bit-identical positions (an STL becomes connected);
        off by default, so the mesh is the file's (denoising merges internally anyway).

    Returns a new ``trimesh.Trimesh``; polygons are fan-triangulated, nothing else changes.

    Raises:
      FileNotFoundError: no such file.
      MeshError (a ``ValueError``): an unknown format, an empty, truncated or malformed file, a
        point cloud or any file with no faces, faces that index missing vertices, non-finite
        coordinates on vertices that faces use; the message names the file and the problem.
    """
    path = Path(path)
    chosen = _format(path, file_type)
    if path.is_dir():
        raise MeshError(f"{path}: is a folder, not a mesh file")
    if not path.exists():
        raise FileNotFoundError(f"no mesh file at {path}")
    try:
        data = path.read_bytes()
    except OSError as error:
        raise MeshError(f"{path}: cannot be read ({error.strerror or error})") from None
    return _from_bytes(data, chosen, str(path), merge_vertices)


def load_mesh_bytes(data: bytes, file_type: str, name: str = "<stdin>", *, merge_vertices: bool = False) -> trimesh.Trimesh:
    """:func:`load_mesh` of bytes already in memory (standard input); ``name`` is used in errors."""
    return _from_bytes(bytes(data), _format(name, file_type), name, merge_vertices)


def _from_bytes(data: bytes, chosen: str, name: str, merge_vertices: bool) -> trimesh.Trimesh:
    if not data or data.isspace():  # no copy of a large file
        raise MeshError(f"{name}: the file is empty")
    reader = {".obj": _read_obj, ".off": _read_off, ".ply": _read_ply, ".stl": _read_stl}[chosen]
    vertices, faces = reader(data, name)
    if len(faces) == 0:
        what = f"a point cloud of {len(vertices)} points" if len(vertices) else "no vertices either"
        raise MeshError(f"{name}: no faces, the file holds {what}; jaxdenoise needs a triangle mesh")
    try:
        validate(vertices, faces)
    except MeshError as error:
        raise MeshError(f"{name}: {error}") from None
    if merge_vertices:
        vertices, faces, _ = merge_duplicate_vertices(vertices, faces)
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=False)


def _fan(corners: list[int]) -> list[tuple[int, int, int]]:
    return [(corners[0], corners[k], corners[k + 1]) for k in range(1, len(corners) - 1)]


def _read_obj(data: bytes, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Only ``v`` and ``f`` records are read (``vt``, ``vn``, materials and groups are ignored,
    so a missing material file does not matter). Face tokens may be ``i``, ``i/t``, ``i//n`` or
    ``i/t/n``, 1-based or negative (counting back from the vertices read so far)."""
    vertices: list[list[float]] = []
    triangles: list[tuple[int, int, int]] = []
    line_number, line = 0, ""
    try:
        for line_number, line in enumerate(data.decode("utf-8", errors="replace").splitlines(), start=1):
            if line.startswith("v ") or line.startswith("v\t"):
                parts = line.split()
                if len(parts) < 4:
                    raise MeshError("a vertex needs 3 coordinates")
                vertices.append([float(parts[1]), float(parts[2]), float(parts[3])])
            elif line.startswith("f ") or line.startswith("f\t"):
                corners = []
                for token in line.split()[1:]:
                    index = int(token.split("/", 1)[0])
                    if index == 0:
                        raise MeshError("OBJ indices start at 1, found 0")
                    corners.append(index - 1 if index > 0 else len(vertices) + index)
                if len(corners) < 3:
                    raise MeshError("a face needs at least 3 corners")
                triangles.extend(_fan(corners))
    except (ValueError, OverflowError) as error:
        problem = str(error) if isinstance(error, MeshError) else "not a number where one is expected"
        raise MeshError(f"{name}: malformed OBJ, line {line_number}: {problem}: {line.strip()[:60]!r}") from None
    return np.asarray(vertices, dtype=np.float64).reshape(-1, 3), np.asarray(triangles, dtype=np.int64).reshape(-1, 3)


def _read_off(data: bytes, name: str) -> tuple[np.ndarray, np.ndarray]:
    """OFF and its variants (COFF, NOFF, STOFF...: extra values after a vertex's three
    coordinates and after a face's indices are ignored); comments start with ``#``."""
    text = data.decode("utf-8", errors="replace")
    rows = ((n, line.split("#", 1)[0].split()) for n, line in enumerate(text.splitlines(), start=1))
    rows = [(n, tokens) for n, tokens in rows if tokens]
    if not rows or not rows[0][1][0].upper().endswith("OFF"):
        raise MeshError(f"{name}: not an OFF file (it does not begin with OFF)")
    if "BINARY" in (t.upper() for t in rows[0][1]):
        raise MeshError(f"{name}: binary OFF is not supported; write it as text OFF, OBJ or PLY")
    counts_row = 0 if len(rows[0][1]) > 1 else 1
    n = 0
    try:
        n, counts = rows[counts_row][0], rows[counts_row][1][1 if counts_row == 0 else 0:]
        n_vertex, n_face = int(counts[0]), int(counts[1])
        if n_vertex < 0 or n_face < 0:
            raise ValueError
    except (IndexError, ValueError):
        raise MeshError(f"{name}: malformed OFF, line {n}: expected the counts 'vertices faces edges'") from None
    body = rows[counts_row + 1:]
    if len(body) < n_vertex + n_face:
        raise MeshError(f"{name}: truncated OFF: it declares {n_vertex} vertices and {n_face} faces, "
                        f"but has {len(body)} lines of data")
    vertices = np.empty((n_vertex, 3))
    triangles: list[tuple[int, int, int]] = []
    expected = "3 coordinates"
    try:
        for i, (n, tokens) in enumerate(body[:n_vertex]):
            vertices[i] = [float(t) for t in tokens[:3]]
        expected = "a corner count of at least 3 and that many indices"
        for n, tokens in body[n_vertex:n_vertex + n_face]:
            k = int(tokens[0])
            corners = [int(t) for t in tokens[1:k + 1]]
            if k < 3 or len(corners) < k:
                raise ValueError
            triangles.extend(_fan(corners))
    except (ValueError, OverflowError):
        raise MeshError(f"{name}: malformed OFF, line {n}: expected {expected}") from None
    return vertices, np.asarray(triangles, dtype=np.int64).reshape(-1, 3)


def _trimesh_arrays(data: bytes, kind: str, name: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            loaded = trimesh.load(file_obj=_stdio.BytesIO(data), file_type=kind, process=False)
    except Exception as error:  # trimesh raises many types for malformed files
        detail = str(error).strip().splitlines()[0][:80] if str(error).strip() else type(error).__name__
        raise MeshError(f"{name}: malformed {kind.upper()} file, truncated or not a {kind.upper()} file ({detail})") from None
    if isinstance(loaded, trimesh.Scene):
        meshes = [g for g in loaded.geometry.values() if isinstance(g, trimesh.Trimesh)]
        if not meshes:
            raise MeshError(f"{name}: no triangles could be read: truncated or not a {kind.upper()} file")
        loaded = meshes[0] if len(meshes) == 1 else trimesh.util.concatenate(meshes)
    if isinstance(loaded, trimesh.PointCloud):
        return np.asarray(loaded.vertices, dtype=np.float64), np.zeros((0, 3), dtype=np.int64)
    if not isinstance(loaded, trimesh.Trimesh):
        raise MeshError(f"{name}: holds a {type(loaded).__name__}, not a triangle mesh")
    vertices = np.asarray(loaded.vertices, dtype=np.float64).reshape(-1, 3)
    return vertices, np.asarray(loaded.faces, dtype=np.int64).reshape(-1, 3)


def _read_ply(data: bytes, name: str) -> tuple[np.ndarray, np.ndarray]:
    if data[:3] != b"ply" or data[3:4] not in (b"\n", b"\r"):
        raise MeshError(f"{name}: not a PLY file (it does not begin with the line 'ply')")
    if b"end_header" not in data[:1 << 16]:
        raise MeshError(f"{name}: malformed PLY file: its header has no end_header line")
    return _trimesh_arrays(data, "ply", name)


def _read_stl(data: bytes, name: str) -> tuple[np.ndarray, np.ndarray]:
    return _trimesh_arrays(data, "stl", name)


# --------------------------------------------------------------------------------------- writing


def check_output(path: str | os.PathLike, file_type: str | None = None, input_path=None, force: bool = False) -> str:
    """The format (``".ply"``) an output file will be written in, after refusing, before any
    work: an unsupported format (listing the supported ones), a path that is a folder, a folder
    that is missing or not writable, and ``input_path`` itself unless ``force``."""
    try:
        return check_output_path(path, file_type, input_path, force)
    except ValueError as error:
        raise MeshError(str(error)) from None


def _arrays_for_writing(mesh) -> tuple[np.ndarray, np.ndarray]:
    vertices = np.asarray(getattr(mesh, "vertices", None), dtype=np.float64)
    faces = np.asarray(getattr(mesh, "faces", None))
    if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
        raise MeshError(f"cannot write {type(mesh).__name__}: expected a triangle mesh with [n, 3] vertices and faces")
    faces = faces.astype(np.int64)
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise MeshError(f"cannot write the mesh: faces index vertices outside [0, {len(vertices) - 1}]")
    return vertices, faces


def _text_vertices(prefix: str, vertices: np.ndarray) -> str:
    # repr of a Python float is the shortest decimal that reads back to the same double.
    return "".join(f"{prefix}{x!r} {y!r} {z!r}\n" for x, y, z in vertices.tolist())


def _obj_bytes(vertices, faces) -> bytes:
    face_lines = "".join(f"f {a} {b} {c}\n" for a, b, c in (faces + 1).tolist())
    return (f"# {len(vertices)} vertices, {len(faces)} faces\n" + _text_vertices("v ", vertices) + face_lines).encode()


def _off_bytes(vertices, faces) -> bytes:
    face_lines = "".join(f"3 {a} {b} {c}\n" for a, b, c in faces.tolist())
    return (f"OFF\n{len(vertices)} {len(faces)} 0\n" + _text_vertices("", vertices) + face_lines).encode()


def _ply_bytes(vertices, faces) -> bytes:
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment written by jaxdenoise\n"
        f"element vertex {len(vertices)}\nproperty double x\nproperty double y\nproperty double z\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    rows = np.empty(len(faces), dtype=[("count", "u1"), ("index", "<i4", (3,))])
    rows["count"], rows["index"] = 3, faces
    return header.encode() + vertices.astype("<f8").tobytes() + rows.tobytes()


def _stl_bytes(vertices, faces, name: str) -> bytes:
    corners = vertices[faces]
    rounded = corners.astype(np.float32)
    if len(faces):
        diagonal = float(np.linalg.norm(corners.reshape(-1, 3).max(axis=0) - corners.reshape(-1, 3).min(axis=0)))
        moved = float(np.abs(rounded - corners).max())
        if moved > STL_TOLERANCE * diagonal:
            warnings.warn(
                f"{name}: STL holds float32 coordinates, which moves vertices by up to {moved:.3g} "
                f"({moved / diagonal:.2g} of the bounding-box diagonal); write .ply or .obj to keep them exactly",
                PrecisionWarning, stacklevel=3)
    # Normals of the corners as stored, so that a file read and written again is the same file.
    stored = rounded.astype(np.float64)
    cross = np.cross(stored[:, 1] - stored[:, 0], stored[:, 2] - stored[:, 0])
    length = np.linalg.norm(cross, axis=1, keepdims=True)
    normals = np.divide(cross, length, out=np.zeros_like(cross), where=length > 0)
    rows = np.zeros(len(faces), dtype=[("normal", "<f4", (3,)), ("corners", "<f4", (3, 3)), ("attribute", "<u2")])
    rows["normal"], rows["corners"] = normals, rounded
    header = b"binary STL written by jaxdenoise".ljust(80, b" ")
    return header + np.uint32(len(faces)).tobytes() + rows.tobytes()


def mesh_bytes(mesh: trimesh.Trimesh, file_type: str, name: str | None = None) -> bytes:
    """The bytes of ``mesh`` as a file of ``file_type`` (for standard output); vertex and face
    order are kept. OBJ, OFF and PLY are lossless; STL rounds to float32 (see the module)."""
    chosen = _format(name or "<stdout>", file_type)
    vertices, faces = _arrays_for_writing(mesh)
    if chosen == ".stl":
        return _stl_bytes(vertices, faces, name or "<stdout>")
    return {".obj": _obj_bytes, ".off": _off_bytes, ".ply": _ply_bytes}[chosen](vertices, faces)


def write_atomically(path: str | os.PathLike, data: bytes) -> Path:
    """Writes ``data`` to a temporary file beside ``path`` and renames it into place: an error
    or Ctrl-C leaves either the old file or the new one, never a partial or empty file."""
    path = Path(path)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    except OSError as error:
        raise MeshError(f"{path}: cannot be written ({error.strerror or error})") from None
    try:
        with os.fdopen(descriptor, "wb") as out:
            out.write(data)
        os.replace(temporary, path)
    except BaseException as error:
        try:
            os.unlink(temporary)
        except OSError:
            pass
        if isinstance(error, OSError):
            raise MeshError(f"{path}: cannot be written ({error.strerror or error})") from None
        raise
    return path


def save_mesh(mesh: trimesh.Trimesh, path: str | os.PathLike, file_type: str | None = None) -> Path:
    """Writes a triangle mesh in the format ``file_type`` names, else the extension; vertex and
    face order are kept, nothing (normals, materials) is added.

    Coordinates are exact in OBJ, OFF and PLY (binary float64); STL cannot hold float64 and
    warns (:class:`PrecisionWarning`) where float32 moves vertices noticeably. Refuses, with a
    one-line MeshError, an unsupported format (``.dae``, ``.3mf``, ``.xyz``, none), a folder, or
    a missing or unwritable folder; the file appears whole or not at all.
    """
    path = Path(path)
    chosen = check_output(path, file_type)
    return write_atomically(path, mesh_bytes(mesh, chosen, str(path)))
