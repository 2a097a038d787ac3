"""PLY mesh reader (ascii and binary, vertex colours), numpy only.

BOP meshes are PLY in millimetres with per-vertex ``red, green, blue[, alpha]``.
Faces are returned as triangles; polygons are fan-triangulated.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import DatasetError

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip


@dataclass
class Mesh:
    """A triangle mesh.

    Attributes:
        vertices: (N, 3) float64 mm.
        faces: (F, 3) int64 vertex indices.
        colors: (N, 3) uint8 RGB, or None when the file has no vertex colours.
        normals: (N, 3) float64 unit normals, or None.
    """

    vertices: np.ndarray
    faces: np.ndarray
    colors: np.ndarray | None = None
    normals: np.ndarray | None = None


@dataclass
class _Element:
    name: str
    count: int
    properties: list[tuple[str, str]]  # (name, numpy dtype) for scalars
    list_types: tuple[str, str] | None = None  # (count dtype, item dtype) for a list property


def _parse_header(path: Path, raw: bytes) -> tuple[str, list[_Element], int]:
    end = raw.find(b"end_header")
    if not raw.startswith(b"ply") or end < 0:
        raise DatasetError(f"{path}: not a PLY file (no 'ply' magic or 'end_header')")
    body_start = raw.index(b"\n", end) + 1
    fmt, elements = "", []
    for line in raw[:end].decode("ascii", errors="replace").splitlines()[1:]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            fmt = words[1]
        elif words[0] == "element":
            if len(words) != 3 or not words[2].isdigit():
                raise ValueError(f"header line {line.strip()!r}: expected 'element NAME COUNT'")
            elements.append(_Element(words[1], int(words[2]), []))
        elif words[0] == "property" and elements:
            if words[1] == "list":
                elements[-1].list_types = (_type(words[2]), _type(words[3]))
            else:
                elements[-1].properties.append((words[-1], _type(words[1])))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise DatasetError(f"{path}: unsupported PLY format {fmt!r}")
    return fmt, elements, body_start


def _type(name: str) -> str:
    """numpy dtype of a PLY property type name."""
    if name not in _PLY_TYPES:
        raise ValueError(f"unknown property type {name!r}")
    return _PLY_TYPES[name]


def _check_room(buf: bytes, offset: int, size: int, el: _Element) -> None:
    """Check that ``size`` bytes of element ``el`` follow ``offset``."""
    if offset + size > len(buf):
        raise ValueError(f"the file ends inside the {el.count} {el.name} records")


def _triangulate(polygons: list[np.ndarray]) -> np.ndarray:
    tris = [np.stack([p[0].repeat(len(p) - 2), p[1:-1], p[2:]], axis=1) for p in polygons]
    return np.concatenate(tris) if tris else np.zeros((0, 3), np.int64)


def _read_binary(buf: bytes, offset: int, el: _Element, endian: str) -> tuple[dict, int]:
    if el.list_types is None:
        dtype = np.dtype([(n, endian + t) for n, t in el.properties])
        _check_room(buf, offset, dtype.itemsize * el.count, el)
        data = np.frombuffer(buf, dtype=dtype, count=el.count, offset=offset)
        return {n: data[n] for n, _ in el.properties}, offset + dtype.itemsize * el.count
    count_t, item_t = el.list_types
    count_size, item_size = np.dtype(count_t).itemsize, np.dtype(item_t).itemsize
    if el.count:
        _check_room(buf, offset, count_size, el)
    first = int(np.frombuffer(buf, endian + count_t, count=1, offset=offset)[0]) if el.count else 3
    tri = np.dtype([("n", endian + count_t), ("v", endian + item_t, (first,))])
    if el.count and offset + tri.itemsize * el.count <= len(buf) and not el.properties:
        data = np.frombuffer(buf, dtype=tri, count=el.count, offset=offset)
        if np.all(data["n"] == first):
            return {"faces": data["v"].astype(np.int64)}, offset + tri.itemsize * el.count
    # Mixed polygon sizes: walk the records (rare in practice, never in BOP meshes).
    polys = []
    for _ in range(el.count):
        _check_room(buf, offset, count_size, el)
        n = int(np.frombuffer(buf, endian + count_t, count=1, offset=offset)[0])
        offset += count_size
        _check_room(buf, offset, item_size * n, el)
        polys.append(np.frombuffer(buf, endian + item_t, count=n, offset=offset).astype(np.int64))
        offset += item_size * n
    return {"faces": _polys_to_faces(polys)}, offset


def _polys_to_faces(polys: list[np.ndarray]) -> np.ndarray:
    return _triangulate([p for p in polys if len(p) >= 3])


def _read_ascii(lines: list[bytes], start: int, el: _Element) -> tuple[dict, int]:
    rows = [r.split() for r in lines[start : start + el.count]]
    if len(rows) < el.count:
        raise ValueError(f"the file ends after {len(rows)} of {el.count} {el.name} rows")
    if el.list_types is None:
        width = len(el.properties)
        short = next((i for i, r in enumerate(rows) if len(r) != width), None)
        if short is not None:
            raise ValueError(
                f"{el.name} row {short + 1} has {len(rows[short])} values, expected {width}"
            )
        table = _numbers(rows, np.float64, el).reshape(el.count, width)
        cols = {n: table[:, i] for i, (n, _) in enumerate(el.properties)}
        return cols, start + el.count
    counts = _numbers([r[0] for r in rows], np.int64, el)
    polys = [_numbers(r[1:], np.int64, el) for r in rows]
    wrong = np.flatnonzero(counts != np.array([len(p) for p in polys], np.int64))
    if len(wrong):
        row = wrong[0]
        raise ValueError(
            f"{el.name} row {row + 1} announces {counts[row]} indices and holds {len(polys[row])}"
        )
    return {"faces": _polys_to_faces(polys)}, start + el.count


def _numbers(values: list, dtype: type, el: _Element) -> np.ndarray:
    """``values`` (ascii words, nested lists allowed) as an array of ``dtype``."""
    try:
        return np.array(values, dtype=dtype)
    except ValueError:
        raise ValueError(f"{el.name} rows hold values that are not numbers") from None


def read_ply(path: str | Path) -> Mesh:
    """Read a PLY mesh; raise DatasetError naming the file if it is not one."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"{path}: mesh file not found")
    raw = path.read_bytes()
    try:
        fmt, elements, body = _parse_header(path, raw)
        columns: dict[str, dict] = {}
        if fmt == "ascii":
            lines = [ln for ln in raw[body:].splitlines() if ln.strip()]
            pos = 0
            for el in elements:
                columns[el.name], pos = _read_ascii(lines, pos, el)
        else:
            endian = "<" if fmt == "binary_little_endian" else ">"
            pos = body
            for el in elements:
                columns[el.name], pos = _read_binary(raw, pos, el, endian)
    except (ValueError, KeyError, IndexError) as exc:
        raise DatasetError(f"{path}: malformed PLY: {exc}") from None
    return _mesh_from_columns(path, columns)


def _mesh_from_columns(path: Path, columns: dict[str, dict]) -> Mesh:
    vert = columns.get("vertex")
    if not vert or not all(k in vert for k in "xyz"):
        raise DatasetError(f"{path}: PLY has no vertex x, y, z")
    vertices = np.stack([vert[k] for k in "xyz"], axis=1).astype(np.float64)
    faces = columns.get("face", {}).get("faces", np.zeros((0, 3), np.int64))
    if faces.size and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise DatasetError(f"{path}: face indices outside the {len(vertices)} vertices")
    colors = None
    if all(k in vert for k in ("red", "green", "blue")):
        colors = np.stack([vert[k] for k in ("red", "green", "blue")], axis=1).astype(np.uint8)
    normals = None
    if all(k in vert for k in ("nx", "ny", "nz")):
        normals = np.stack([vert[k] for k in ("nx", "ny", "nz")], axis=1).astype(np.float64)
    return Mesh(vertices, faces.astype(np.int64), colors, normals)


def write_ply(path: str | Path, mesh: Mesh) -> None:
    """Write a binary little-endian PLY (vertices, optional colours, triangles)."""
    path = Path(path)
    props = [("x", "f4"), ("y", "f4"), ("z", "f4")]
    if mesh.normals is not None:
        props += [("nx", "f4"), ("ny", "f4"), ("nz", "f4")]
    if mesh.colors is not None:
        props += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    vdata = np.zeros(len(mesh.vertices), dtype=[(n, "<" + t) for n, t in props])
    for i, k in enumerate("xyz"):
        vdata[k] = mesh.vertices[:, i]
    if mesh.normals is not None:
        for i, k in enumerate(("nx", "ny", "nz")):
            vdata[k] = mesh.normals[:, i]
    if mesh.colors is not None:
        for i, k in enumerate(("red", "green", "blue")):
            vdata[k] = mesh.colors[:, i]
    fdata = np.zeros(len(mesh.faces), dtype=[("n", "u1"), ("v", "<i4", (3,))])
    fdata["n"], fdata["v"] = 3, mesh.faces
    names = {"f4": "float", "u1": "uchar"}
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(vdata)}"]
    header += [f"property {names[t]} {n}" for n, t in props]
    header += [f"element face {len(fdata)}", "property list uchar int vertex_indices"]
    header += ["end_header"]
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(("\n".join(header) + "\n").encode("ascii"))
        f.write(vdata.tobytes())
        f.write(fdata.tobytes())
    tmp.replace(path)
