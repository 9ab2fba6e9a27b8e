"""The STEP tessellation cache: a re-read is served by the file's hash, a damaged entry is read
again and rewritten, and the import stores the tessellation settings and its times."""

from __future__ import annotations

import numpy as np

from dspstudio.core import step
from dspstudio.core.cad import read_cad
from dspstudio.pipeline.product import IMPORT_KIND, import_file
from dspstudio.store import Store
from tests.conftest import AS1


def meshes(assembly):
    return {p.name: (p.mesh.vertices.copy(), p.mesh.faces.copy()) for p in assembly.parts}


def same(a, b) -> bool:
    return a.keys() == b.keys() and all(
        np.array_equal(a[k][0], b[k][0]) and np.array_equal(a[k][1], b[k][1]) for k in a
    )


def test_second_read_is_served_by_the_cache_with_the_same_meshes(step_cache, monkeypatch):
    first, warnings = read_cad(AS1)
    assert first.read["cache"] == "miss" and len(list(step_cache.glob("*.glb"))) == 1
    # the reader must not run again: a hit never starts it
    monkeypatch.setattr(step, "start_reader", lambda *a: (_ for _ in ()).throw(AssertionError))
    second, warnings2 = read_cad(AS1)
    assert second.read["cache"] == "hit" and warnings2 == warnings
    assert same(meshes(first), meshes(second))
    assert second.read["sha256"] == first.read["sha256"]
    assert second.read["tessellation"] == step.TESSELLATION.as_dict()


def test_a_damaged_entry_is_ignored_and_rewritten(step_cache):
    first = meshes(read_cad(AS1)[0])
    (glb,) = step_cache.glob("*.glb")
    data = bytearray(glb.read_bytes())
    data[len(data) // 2] ^= 0xFF  # one flipped byte: the GLB still parses, the digest does not
    glb.write_bytes(bytes(data))
    again = read_cad(AS1)[0]
    assert again.read["cache"] == "miss" and same(meshes(again), first)
    glb.write_bytes(b"glTF truncated")
    assert read_cad(AS1)[0].read["cache"] == "miss"
    (step_cache / glb.name.replace(".glb", ".json")).write_text("{not json")
    assert read_cad(AS1)[0].read["cache"] == "miss"
    assert read_cad(AS1)[0].read["cache"] == "hit"  # each miss wrote the entry again


def test_cache_off_and_other_tessellation_settings_miss(step_cache, monkeypatch):
    monkeypatch.setenv("DSP_STEP_CACHE", "off")
    assert read_cad(AS1)[0].read["cache"] == "off"
    assert not list(step_cache.iterdir())
    monkeypatch.setenv("DSP_STEP_CACHE", str(step_cache))
    read_cad(AS1)
    monkeypatch.setattr(step, "TESSELLATION", step.Tessellation(linear=0.05))
    coarse = read_cad(AS1)[0]
    assert coarse.read["cache"] == "miss" and coarse.read["tessellation"]["linear"] == 0.05
    assert len(list(step_cache.glob("*.glb"))) == 2


def test_import_stores_the_tessellation_and_its_times(tmp_path, step_cache):
    summary = import_file(AS1, name="as1", projects_dir=tmp_path)
    assert "in " in summary.describe() and "tessellation cached" in summary.describe()
    with Store.open("as1", tmp_path) as store:
        meta = store.load_result(IMPORT_KIND).meta
        assert not store.is_stale(store.load_result(IMPORT_KIND))
    assert meta["tessellation"] == {"linear": 0.01, "linear_unit": "mm", "angular": 0.5,
                                    "angular_unit": "rad", "relative": False}
    assert meta["cache"] == "miss" and 0 < meta["read_s"] <= meta["import_s"]
    again = import_file(AS1, name="as1", projects_dir=tmp_path, force=True)
    assert again.read["cache"] == "hit" and "from the cache" in again.describe()
