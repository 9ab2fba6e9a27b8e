"""Record the relation matrices of the analysis before issue 14's speed-up (run by hand).

    .venv/bin/python tests/core/data/make_before.py     # relations_before.npz, tilted_before.npz

The relation module of commit BEFORE (today's code when the speed-up began) is loaded from git
under another name and run on AS1, the demo and one real-CAD corpus file; the test
`test_relations_before.py` then asks the current code for the same matrices, bit for bit.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[2]
BEFORE = "4030271"  # the last commit before the box hierarchy of the narrow phase


def module_at(rev: str, name: str = "relations_before"):
    """The relation code as it was at git revision `rev`, imported as `name`: the module
    dspstudio/core/relations.py of revisions before it was split, else the package
    dspstudio/core/relations/ (its modules' imports of each other pointed at `name`)."""
    def show(path: str) -> str:
        return subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:{path}"],
                              capture_output=True, text=True, check=True).stdout

    folder = Path(tempfile.mkdtemp())
    listing = subprocess.run(
        ["git", "-C", str(ROOT), "ls-tree", "--name-only", f"{rev}:dspstudio/core/relations"],
        capture_output=True, text=True,
    )
    if listing.returncode:  # one module
        path = folder / f"{name}.py"
        path.write_text(show("dspstudio/core/relations.py"))
    else:  # a package of topic modules
        (folder / name).mkdir()
        for file in listing.stdout.split():
            text = show(f"dspstudio/core/relations/{file}")
            (folder / name / file).write_text(text.replace("dspstudio.core.relations.",
                                                           f"{name}."))
        path = folder / name / "__init__.py"
        sys.path.insert(0, str(folder))
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def products() -> dict[str, list[tuple[np.ndarray, np.ndarray]]]:
    """(vertices, faces) of the non-ignored parts of each recorded product, as the test reads
    them (file coordinates, no product frame)."""
    sys.path.insert(0, str(ROOT))
    from dspstudio.core.cad import load_cad
    from dspstudio.core.demo import build_demo
    from tests.conftest import AS1, ASSEMBLIES

    corpus = ASSEMBLIES / "corpus" / "v0_adxl_mount_lis3dh.step"
    out = {}
    for name, parts in (
        ("as1", load_cad(AS1).parts),
        ("demo", build_demo().parts),
        ("v0_adxl", load_cad(corpus).parts),
    ):
        out[name] = [(p.vertices, p.faces) for p in parts if "ignore" not in p.name]
    return out


# rotations (scipy seeds) of `tilted_pairs`, among them the 9 of 600 where heights computed in
# another order than the clip's put a face exactly at the clearance (or the overlap depth) on
# the other side of it
TILTED_SEEDS = (0, 1, 2, 3, 43, 104, 139, 232, 253, 255, 293, 6, 145)


def tilted_pairs() -> list[tuple[float, int, tuple]]:
    """(gap, seed, (vk, fk, vi, fi)): a 20 x 20 mm box on a 40 x 30 mm one, its bottom at
    exactly the clearance above the other's top (gap 1e-4) or the overlap depth into it
    (-1e-3), the pair turned by a random rotation: face pairs that lie exactly at the limits
    of the contact slab, in float coordinates."""
    import trimesh
    from scipy.spatial.transform import Rotation

    bk, bi = trimesh.creation.box((0.04, 0.03, 0.01)), trimesh.creation.box((0.02, 0.02, 0.01))
    out = []
    for gap in (1e-4, -1e-3):
        for seed in TILTED_SEEDS:
            rot = Rotation.random(random_state=seed).as_matrix()
            vi = (bi.vertices + [0.003, 0.002, 0.01 + gap]) @ rot.T
            out.append((gap, seed, (bk.vertices @ rot.T, bk.faces, vi, bi.faces)))
    return out


def record_tilted(old) -> None:
    """tilted_before.npz: `contact_moves` of each tilted pair by the code before."""
    touch, blk_k, blk_i = [], [], []
    for _, _, (vk, fk, vi, fi) in tilted_pairs():
        t, bk, bi, _ = old.contact_moves(old.part_geometry(vk, fk), old.part_geometry(vi, fi),
                                         old.RelationSettings())
        touch.append(t)
        blk_k.append(bk)
        blk_i.append(bi)
    np.savez_compressed(HERE / "tilted_before.npz", touching=np.array(touch),
                        blocked_k=np.array(blk_k), blocked_i=np.array(blk_i))


def main() -> None:
    old = module_at(BEFORE)
    record_tilted(old)
    arrays = {}
    for name, meshes in products().items():
        rel = old.relations([old.part_geometry(v, f) for v, f in meshes])
        for m in ("IF", "CF", "CS", "CT"):
            arrays[f"{name}_{m}"] = getattr(rel, m)
    np.savez_compressed(HERE / "relations_before.npz", **arrays)


if __name__ == "__main__":
    main()
