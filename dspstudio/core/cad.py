"""Importers: STEP (trimesh + cascadio), GLB/GLTF scenes, OBJ/STL files or folders -> Assembly.

Every part comes out as one mesh in the product frame, in metres, with its vertices merged.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import trimesh

from dspstudio.core.assembly import Assembly, Part
from dspstudio.core.labels import labels_from_name
from dspstudio.errors import DspError

STEP_SUFFIXES = (".stp", ".step")
SCENE_SUFFIXES = (".glb", ".gltf")
MESH_SUFFIXES = (".obj", ".stl")
SUPPORTED = STEP_SUFFIXES + SCENE_SUFFIXES + MESH_SUFFIXES
UNITS = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "in": 0.0254}


def load_cad(path: str | Path, name: str | None = None, units: str | None = None) -> Assembly:
    """Read a CAD file or a folder of OBJ/STL files into an Assembly.

    units : scale of OBJ/STL coordinates ("m", "mm", "cm", "in"); STEP and GLB carry their own
            units (metres). Default for OBJ/STL: "mm", the usual unit of CAD mesh exports.
    """
    path = Path(path)
    if not path.exists():
        raise DspError(f"file not found: {path}; check the path")
    if units is not None and units not in UNITS:
        raise DspError(f"unknown units {units!r}; use one of: {', '.join(UNITS)}")
    name = name or path.stem
    if path.is_dir():
        parts = _load_mesh_folder(path, UNITS[units or "mm"])
    else:
        suffix = path.suffix.lower()
        if suffix in STEP_SUFFIXES:
            parts = _load_step(path)
        elif suffix in SCENE_SUFFIXES:
            parts = _load_scene_file(path, suffix)
        elif suffix in MESH_SUFFIXES:
            parts = [_load_mesh_file(path, UNITS[units or "mm"])]
        else:
            raise DspError(
                f"{path.name} is not a CAD file dspstudio reads (suffix {suffix or 'none'}); "
                f"use STEP (.stp/.step), GLB/GLTF, OBJ/STL or a folder of OBJ/STL files"
            )
    _unique_names(parts)
    for part in parts:
        part.labels = labels_from_name(part.name)
    return Assembly(name=name, parts=parts, source=str(path.resolve()))


@contextmanager
def _quiet_native_output() -> Iterator[None]:
    """Silence what native readers (OpenCASCADE) print straight to file descriptors 1 and 2."""
    saved = [os.dup(1), os.dup(2)]
    with tempfile.TemporaryFile() as sink:
        try:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            yield
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)


def _load_step(path: Path) -> list[Part]:
    with open(path, "rb") as f:
        head = f.read(64)
        f.seek(0, os.SEEK_END)
        size = f.tell()
        f.seek(max(0, size - 256))
        tail = f.read()
    if not head.lstrip().upper().startswith(b"ISO-10303-21"):
        raise DspError(
            f"{path.name} is not a STEP file (no ISO-10303-21 header); export the model as "
            "STEP AP203/AP214/AP242 and import that"
        )
    if b"END-ISO-10303-21" not in tail.upper():
        raise DspError(
            f"{path.name} is truncated (no END-ISO-10303-21 at its end); copy or export the "
            "file again"
        )
    if not _step_has_solids(path):
        raise DspError(f"{path.name} has no solids to import; export the solid bodies as STEP")
    try:
        with _quiet_native_output():
            scene = trimesh.load(str(path), force="scene")
    except Exception as exc:  # the reader's own errors are not ours to type
        raise DspError(
            f"{path.name} could not be read as STEP ({type(exc).__name__}); check it opens in a "
            "CAD program and export it again"
        ) from None
    parts = _parts_from_scene(scene, scale=1.0, name_from="geometry")
    if not parts:
        raise DspError(f"{path.name} has no solids to import; export the solid bodies as STEP")
    return parts


STEP_SOLID_ENTITIES = (b"MANIFOLD_SOLID_BREP", b"BREP_WITH_VOIDS", b"FACETED_BREP",
                       b"SHELL_BASED_SURFACE_MODEL", b"TESSELLATED_SOLID", b"TESSELLATED_SHELL")


def _step_has_solids(path: Path) -> bool:
    """Whether the STEP text defines any solid or shell a mesh can be made of."""
    text = path.read_bytes().upper()
    return any(entity in text for entity in STEP_SOLID_ENTITIES)


def _load_scene_file(path: Path, suffix: str) -> list[Part]:
    try:
        scene = trimesh.load(str(path), force="scene", file_type=suffix[1:])
    except Exception as exc:
        raise DspError(
            f"{path.name} could not be read as {suffix[1:].upper()} ({type(exc).__name__}: "
            f"{exc}); export it again"
        ) from None
    parts = _parts_from_scene(scene, scale=1.0, name_from="node")
    if not parts:
        raise DspError(f"{path.name} has no meshes to import; export the bodies as meshes")
    return parts


def _load_mesh_file(path: Path, scale: float) -> Part:
    try:
        mesh = trimesh.load(str(path), force="mesh", file_type=path.suffix[1:].lower())
    except Exception as exc:
        raise DspError(
            f"{path.name} could not be read as {path.suffix[1:].upper()} ({type(exc).__name__}); "
            "export it again"
        ) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise DspError(f"{path.name} has no triangles to import; export the body as a mesh")
    return _make_part(path.stem, path.name, mesh.vertices * scale, mesh.faces, np.eye(4))


def _load_mesh_folder(folder: Path, scale: float) -> list[Part]:
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in MESH_SUFFIXES)
    if not files:
        raise DspError(
            f"folder {folder} has no .obj or .stl files; put one file per part in it"
        )
    return [_load_mesh_file(p, scale) for p in files]


def _parts_from_scene(scene: trimesh.Scene, scale: float, name_from: str) -> list[Part]:
    """One part per geometry instance of the scene graph, transformed into the product frame.

    name_from : "geometry" (STEP: the product's name) or "node" (GLB: the instance's name)
    """
    parts = []
    graph = scene.graph
    for node in graph.nodes_geometry:
        transform, geometry_name = graph[node]
        mesh = scene.geometry.get(geometry_name)
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            continue
        transform = np.asarray(transform, dtype=np.float64).copy()
        transform[:3, 3] *= scale
        vertices = trimesh.transform_points(mesh.vertices * scale, transform)
        path = "/".join(_node_path(graph, node))
        name = str(geometry_name) if name_from == "geometry" else str(node)
        parts.append(_make_part(name, path, vertices, mesh.faces, transform))
    return parts


def _node_path(graph, node: str) -> list[str]:
    """Names from the scene's root to `node`, the root frame itself left out."""
    chain = [node]
    parents = graph.transforms.parents
    while chain[-1] in parents and parents[chain[-1]] != graph.base_frame:
        chain.append(parents[chain[-1]])
    return chain[::-1]


def _make_part(name: str, path: str, vertices, faces, pose) -> Part:
    mesh = trimesh.Trimesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces), process=False)
    mesh.merge_vertices()
    mesh.remove_unreferenced_vertices()
    return Part(
        name=name,
        path=path,
        vertices=np.ascontiguousarray(mesh.vertices, dtype=np.float64),
        faces=np.ascontiguousarray(mesh.faces, dtype=np.int64),
        pose=np.asarray(pose, dtype=np.float64),
    )


def _unique_names(parts: list[Part]) -> None:
    """Make part names unique by suffixing repeats with `.2`, `.3`, ..."""
    seen: dict[str, int] = {}
    for part in parts:
        count = seen.get(part.name, 0) + 1
        seen[part.name] = count
        if count > 1:
            part.name = f"{part.name}.{count}"
