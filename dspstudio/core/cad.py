"""Importers: STEP (cascadio in a child process), GLB/GLTF scenes, OBJ/STL files or folders.

Every part comes out as one mesh in the product frame, in metres, with its vertices merged; what
the user should know about the file (parts missed, triangles dropped, open meshes) comes back as
one-line warnings beside the Assembly.
"""

from __future__ import annotations

import hashlib
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

from dspstudio.core import step, step_cache
from dspstudio.core.assembly import Assembly, Part
from dspstudio.core.labels import labels_from_name
from dspstudio.errors import DspError

STEP_SUFFIXES = (".stp", ".step")
SCENE_SUFFIXES = (".glb", ".gltf")
MESH_SUFFIXES = (".obj", ".stl")
SUPPORTED = STEP_SUFFIXES + SCENE_SUFFIXES + MESH_SUFFIXES
UNITS = {"m": 1.0, "mm": 1e-3, "cm": 1e-2, "in": 0.0254}


def load_cad(path: str | Path, name: str | None = None, units: str | None = None) -> Assembly:
    """Read a CAD file or a folder of OBJ/STL files into an Assembly (see read_cad)."""
    return read_cad(path, name=name, units=units)[0]


def read_cad(
    path: str | Path, name: str | None = None, units: str | None = None
) -> tuple[Assembly, list[str]]:
    """Read a CAD file or a folder of OBJ/STL files: the Assembly and warnings for the user.

    units    : scale of OBJ/STL coordinates ("m", "mm", "cm", "in"); STEP and GLB carry their own
               units (metres). Default for OBJ/STL: "mm", the usual unit of CAD mesh exports.
    warnings : one line each, what was left out or is doubtful (parts the file declares but the
               reader did not return, dropped degenerate triangles, parts that are not watertight)
    """
    path = Path(path)
    if not path.exists():
        raise DspError(f"file not found: {path}; check the path")
    if units is not None and units not in UNITS:
        raise DspError(f"unknown units {units!r}; use one of: {', '.join(UNITS)}")
    name = name or path.stem
    warnings: list[str] = []
    read: dict = {}
    start = time.perf_counter()
    if path.is_dir():
        parts = _load_mesh_folder(path, UNITS[units or "mm"], warnings)
    else:
        suffix = path.suffix.lower()
        if suffix in STEP_SUFFIXES:
            parts = _load_step(path, warnings, read)
        elif suffix in SCENE_SUFFIXES:
            parts = _load_scene_file(path, suffix)
        elif suffix in MESH_SUFFIXES:
            parts = [_load_mesh_file(path, UNITS[units or "mm"], warnings)]
        else:
            raise DspError(
                f"{path.name} is not a CAD file dspstudio reads (suffix {suffix or 'none'}); "
                f"use STEP (.stp/.step), GLB/GLTF, OBJ/STL or a folder of OBJ/STL files"
            )
    _unique_names(parts)
    for part in parts:
        part.labels = labels_from_name(part.name)
    warnings += _watertight_warnings(parts)
    read["read_s"] = round(time.perf_counter() - start, 4)
    return Assembly(name=name, parts=parts, source=str(path.resolve()), read=read), warnings


def _listing(names: list[str], limit: int = 10) -> str:
    shown = ", ".join(names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


def _watertight_warnings(parts: list[Part]) -> list[str]:
    """A warning naming the parts whose mesh is open (their volume comes from the convex hull)."""
    open_parts = [p.name for p in parts if not p.mesh.is_watertight]
    if not open_parts:
        return []
    if len(open_parts) == 1:
        return [f"1 part is not watertight (volume from its convex hull): {open_parts[0]}"]
    return [f"{len(open_parts)} parts are not watertight (volume from their convex hull): "
            + _listing(open_parts)]


def _load_step(path: Path, warnings: list[str], read: dict) -> list[Part]:
    """The parts of a STEP file, tessellated in a child process or taken from the tessellation
    cache (step_cache); warns of declared parts missed. `read` gets how it was read."""
    text = path.read_bytes()
    if not text[:64].lstrip().upper().startswith(b"ISO-10303-21"):
        raise DspError(
            f"{path.name} is not a STEP file (no ISO-10303-21 header); export the model as "
            "STEP AP203/AP214/AP242 and import that"
        )
    if b"END-ISO-10303-21" not in text[-256:].upper():
        raise DspError(
            f"{path.name} is truncated (no END-ISO-10303-21 at its end); copy or export the "
            "file again"
        )
    if not _step_has_solids(text):
        raise DspError(f"{path.name} has no solids to import; export the solid bodies as STEP")
    tessellation = step.TESSELLATION
    digest = hashlib.sha256(text).hexdigest()
    cache = step_cache.cache_dir()
    key = step_cache.entry_key(digest, tessellation)
    read.update(format="step", sha256=digest, tessellation=tessellation.as_dict())
    hit = step_cache.lookup(cache, key)
    scene = None
    if hit is not None:
        glb, declared = hit
        try:
            scene = _load_glb(glb, path)
        except DspError:  # a damaged entry is a miss, written again below
            scene = hit = None
    if scene is None:
        with tempfile.TemporaryDirectory(prefix="dspstudio-step-") as folder:
            glb = Path(folder) / "meshes.glb"
            child = step.start_reader(path, glb, tessellation)
            try:
                declared = step.declared(text)  # read the text while the child tessellates
            except BaseException:
                child.kill()
                child.wait()
                raise
            step.finish_reader(child, path)
            scene = _load_glb(glb, path)
            step_cache.save(cache, key, glb, declared, str(path.resolve()))
    read["cache"] = "off" if cache is None else ("hit" if hit is not None else "miss")
    parts = _parts_from_scene(scene, scale=1.0, name_from="geometry")
    if not parts:
        raise DspError(f"{path.name} has no solids to import; export the solid bodies as STEP")
    warnings += _step_warnings(path, declared, [p.name for p in parts])
    return parts


def _load_glb(glb: Path, path: Path) -> trimesh.Scene:
    try:
        return trimesh.load(str(glb), force="scene", file_type="glb", merge_primitives=True)
    except Exception as exc:  # the GLB reader's own errors are not ours to type
        raise DspError(
            f"{path.name} could not be read as STEP ({type(exc).__name__}); check it opens in "
            "a CAD program and export it again"
        ) from None


def _step_warnings(path: Path, declared: step.Declared, names: list[str]) -> list[str]:
    """Warnings for a damaged STEP text and for declared part instances the reader missed."""
    out = []
    if len(names) < declared.total:
        # the reader may name a part other than its product (a body of a multi-body part), so
        # names are compared only once the counts show that parts are missing
        missing = step.missing_instances(declared, names)
        listing = _listing([f"{name!r}" + (f" ({count - read} of {count})" if count > 1 else "")
                            for name, (read, count) in missing.items()], limit=5)
        out.append(
            f"{path.name} declares {declared.total} part instances, {len(names)} were read: "
            f"missing {listing or 'parts the reader could not name'}; re-export the file from "
            "your CAD system if those parts matter"
        )
    damage = step.damage(declared)
    if damage:
        out.append(
            f"{path.name} is damaged: {damage}; parts may be missing or wrong — check them, or "
            "re-export the file from your CAD system"
        )
    return out


STEP_SOLID_ENTITIES = (b"MANIFOLD_SOLID_BREP", b"BREP_WITH_VOIDS", b"FACETED_BREP",
                       b"SHELL_BASED_SURFACE_MODEL", b"TESSELLATED_SOLID", b"TESSELLATED_SHELL")


def _step_has_solids(text: bytes) -> bool:
    """Whether the STEP text defines any solid or shell a mesh can be made of."""
    text = text.upper()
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


def _load_mesh_file(path: Path, scale: float, warnings: list[str]) -> Part:
    """One part from an OBJ/STL file: finite coordinates, degenerate triangles dropped, a volume."""
    try:
        with np.errstate(all="ignore"):
            mesh = trimesh.load(str(path), force="mesh", file_type=path.suffix[1:].lower(),
                                process=False)
    except Exception as exc:
        raise DspError(
            f"{path.name} could not be read as {path.suffix[1:].upper()} ({type(exc).__name__}); "
            "export it again"
        ) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise DspError(f"{path.name} has no triangles to import; export the body as a mesh")
    vertices = np.asarray(mesh.vertices, dtype=np.float64) * scale
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        raise DspError(
            f"{path.name} has {int(bad.sum())} vertex(es) with NaN or infinite coordinates; "
            "repair the mesh (or export it again from the CAD system) and import it again"
        )
    part = _make_part(path.stem, path.name, vertices, mesh.faces, np.eye(4))
    keep = _nondegenerate(part.vertices, part.faces)
    if not keep.all():
        if not keep.any():
            raise DspError(f"{path.name} has only degenerate triangles (no area); export the body "
                           "again as a closed mesh")
        warnings.append(f"{path.name}: dropped {int((~keep).sum())} degenerate triangle(s) "
                        "(no area)")
        part = _make_part(part.name, part.path, part.vertices, part.faces[keep], part.pose)
    if _is_flat(part.vertices):
        raise DspError(f"{path.name} is flat (all its vertices lie in one plane), so it has no "
                       "volume; export the body as a closed solid mesh")
    return part


def _nondegenerate(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(m,) bool: triangles with three distinct corners and an area.

    vertices : (n, 3) float64, faces : (m, 3) int64
    """
    with np.errstate(all="ignore"):
        mesh = trimesh.Trimesh(vertices, faces, process=False)
        return np.asarray(mesh.nondegenerate_faces(height=trimesh.tol.merge), dtype=bool)


def _is_flat(vertices: np.ndarray) -> bool:
    """Whether the (n, 3) vertices lie in one plane (or a line, or a point): no volume."""
    centred = vertices - vertices.mean(axis=0)
    if len(centred) < 4:
        return True
    normal = np.linalg.svd(centred, full_matrices=False)[2][-1]
    return float(np.ptp(centred @ normal)) <= trimesh.tol.merge


def _load_mesh_folder(folder: Path, scale: float, warnings: list[str]) -> list[Part]:
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in MESH_SUFFIXES)
    if not files:
        raise DspError(
            f"folder {folder} has no .obj or .stl files; put one file per part in it"
        )
    return [_load_mesh_file(p, scale, warnings) for p in files]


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
