"""Design revisions: a re-import keeps the last analysis, analyze computes only changed pairs
(identical to a full analysis), diff names what changed."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from dspstudio.core.assembly import Part
from dspstudio.core.demo import build_demo
from dspstudio.pipeline.analysis import analyze
from dspstudio.pipeline.product import import_assembly, import_file
from dspstudio.store import Store
from tests.conftest import AS1


def _full_again(store: Store) -> dict:
    """The matrices of a full analysis of the same product (nothing to reuse)."""
    store.delete_result("relations")
    store.delete_result("revision")
    summary = analyze(store, workers=1)
    assert summary.reuse is None
    return store.load_result("relations").arrays


def _same(a: dict, b: dict) -> None:
    for k in ("parts", "if", "cf", "cs", "ct", "joints"):
        assert np.array_equal(a[k], b[k]), k


def test_demo_with_a_changed_pulley(cli, projects):
    demo = build_demo()
    import_assembly(demo, projects_dir=projects)
    store = Store.open(demo.name, projects)
    analyze(store, workers=1)
    revised = build_demo()
    pulley = next(p for p in revised.parts if "outputpulley" in p.name)
    pulley.vertices = pulley.vertices + np.array([0.0, 0.0, 5e-4])  # 0.5 mm up its shaft
    import_assembly(revised, projects_dir=projects, force=True)
    d = json.loads(cli("diff", "-p", demo.name, "--json").stdout)
    assert d["changed"] == [pulley.name] and not d["added"] and not d["removed"]
    out = cli("analyze", "-p", demo.name, "--workers", "1").stdout
    assert "reused 276 of 300 pairs" in out and "saved" in out
    incremental = store.load_result("relations").arrays
    _same(incremental, _full_again(store))
    d = json.loads(cli("diff", "-p", demo.name, "--json").stdout)
    assert not d["changed"] and d["since"] == "relations"


@pytest.mark.slow
def test_as1_with_a_bolt_moved_and_a_part_added(cli, projects, tmp_path):
    import_file(AS1, name="as1", projects_dir=projects)
    store = Store.open("as1", projects)
    analyze(store, workers=1)
    revised = store.load_assembly()
    bolt = next(p for p in revised.parts if p.name == "bolt_1")
    bolt.vertices = bolt.vertices + np.array([0.0, 0.0, 1e-3])
    block = trimesh.creation.box(extents=(0.01, 0.01, 0.01))
    top = max(float(p.vertices[:, 2].max()) for p in revised.parts)
    block.apply_translation([0.0, 0.0, top + 0.005])
    parts = [Part(name=p.name, path=p.path, vertices=p.vertices, faces=p.faces, labels=p.labels)
             for p in revised.parts]
    parts.append(Part(name="spacer_block", path="/spacer_block", vertices=block.vertices,
                      faces=block.faces))
    revised.parts = parts
    import_assembly(revised, projects_dir=projects, force=True)
    d = json.loads(cli("diff", "-p", "as1", "--json").stdout)
    assert d["changed"] == ["bolt_1"] and d["added"] == ["spacer_block"]
    summary = analyze(store, workers=1)
    assert summary.reuse is not None and summary.reuse["changed"] == 2
    _same(store.load_result("relations").arrays, _full_again(store))
