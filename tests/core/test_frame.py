"""The product's own frame and the fasteners' own axes (METHOD section 3, issue 9 item 3): a
turned file plans as the unturned one; an oblique screw leaves along its own axis."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dspstudio.core.assembly import Assembly, Part
from dspstudio.core.cad import load_cad
from dspstudio.core.demo import build_demo, rect, region
from dspstudio.core.frame import fastener_axis, product_frame
from dspstudio.core.joints import OWN
from dspstudio.core.plan_settings import PlanSettings
from dspstudio.core.search import run_search
from dspstudio.core.sequence import check_sequence, evaluate
from dspstudio.pipeline.analysis import analyze, matrices_json
from dspstudio.pipeline.plan_input import load_plan_input
from dspstudio.pipeline.product import import_assembly
from dspstudio.store import Store
from tests.conftest import AS1
from tests.core.test_relations_tessellation import circle, solid

TURNS = {
    "z30": Rotation.from_euler("z", 30, degrees=True).as_matrix(),
    "oblique20": Rotation.from_rotvec(np.radians(20) * np.array([1, 2, 3]) / np.sqrt(14))
    .as_matrix(),
}


def _turned(assembly: Assembly, M: np.ndarray | None, name: str) -> Assembly:
    parts = [
        Part(p.name, p.path, p.vertices if M is None else p.vertices @ M.T, p.faces, p.pose)
        for p in assembly.parts
    ]
    return Assembly(name, parts, assembly.source)


def _analysed(assembly: Assembly, folder):
    import_assembly(assembly, projects_dir=folder)
    with Store.open(assembly.name, folder) as store:
        analyze(store, workers=1)
        rel = store.load_result("relations")
        return rel, load_plan_input(store).inp, matrices_json(store)[0]


@pytest.fixture(scope="module")
def sources():
    return {"as1": load_cad(AS1), "demo": build_demo()}


@pytest.mark.slow
@pytest.mark.parametrize(
    ("product", "turn"),
    [("as1", "z30"), ("as1", "oblique20"), ("demo", "z30"),
     ("demo", "oblique20")],
)
def test_turned_files_give_the_same_matrices_and_plan(sources, product, turn, tmp_path):
    base, M = sources[product], TURNS[turn]
    settings = PlanSettings(generations=15, iterations=1, population=40, seed=3)
    rel0, inp0, _ = _analysed(_turned(base, None, f"{product}-0"), tmp_path)
    assert np.array_equal(np.asarray(rel0.meta["frame"]), np.eye(3))  # aligned: kept exactly
    rel, inp, data = _analysed(_turned(base, M, f"{product}-{turn}"), tmp_path)
    frame = np.asarray(rel.meta["frame"])
    # the product's frame is the file's turned: the directions map back one to one
    assert np.abs(frame - M.T).max() < 1e-9
    assert np.asarray(data["frame"]).shape == (3, 3)
    for key in ("if", "cf", "cs", "ct", "if_axis"):
        assert np.array_equal(rel.arrays[key], rel0.arrays[key]), key
    assert rel.meta["joints"] == rel0.meta["joints"]
    assert np.array_equal(inp.if_, inp0.if_)
    assert np.array_equal(run_search(inp, settings).best, run_search(inp0, settings).best)


def _oblique_screw(tilt_deg: float = 45.0) -> Assembly:
    """A 200 mm base (axis-aligned, it sets the frame), a 23 mm plate 0.5 mm above it tilted by
    `tilt_deg` about y, and an M3-like screw line-to-line in the plate's hole, head on top."""
    r = 1.5
    sq = rect(-11.5, -11.5, 11.5, 11.5)
    plate = solid([(region(sq, [circle(r, 24)]), 0.0, 8.0)])
    screw = solid([(region(circle(r, 24)), 2.0, 8.0), (region(circle(2.8, 24)), 8.0, 10.0)])
    M = Rotation.from_euler("y", tilt_deg, degrees=True).as_matrix()
    low = float((plate.vertices @ M.T)[:, 2].min()) * 1e3 - 0.5  # 0.5 mm below: kept
    base = solid([(region(rect(-100, -100, 100, 100)), low - 20.0, low)])
    parts = [
        Part("B1_base", "/B1", base.vertices, base.faces),
        Part("P1_plate", "/P1", plate.vertices @ M.T, plate.faces),
        Part("S1_screw", "/S1", screw.vertices @ M.T, screw.faces),
    ]
    return Assembly("oblique", parts), M


def test_fastener_axis_is_the_axis_of_revolution():
    asm, M = _oblique_screw(37.0)
    u = fastener_axis(asm.parts[2].vertices, asm.parts[2].faces)
    assert np.abs(u - M[:, 2]).max() < 1e-9  # towards the head
    frame = product_frame([(p.vertices, p.faces) for p in asm.parts])
    assert np.array_equal(frame, np.eye(3))  # the base's faces win the vote


def test_oblique_screw_leaves_along_its_own_axis_only(tmp_path):
    asm, M = _oblique_screw()
    import_assembly(asm, projects_dir=tmp_path)
    with Store.open("oblique", tmp_path) as store:
        analyze(store, workers=1)
        rel = store.load_result("relations")
        names = rel.meta["names"]
        s, p = names.index("S1_screw"), names.index("P1_plate")
        axes = rel.arrays["axes"]
        assert np.abs(axes[s] - M[:, 2]).max() < 1e-9 and not axes[p].any()
        IF, IFa = rel.arrays["if"].astype(bool), rel.arrays["if_axis"].astype(bool)
        assert not IF[:, p, s].any()  # sideways along every frame axis: into the hole's wall
        assert IFa[0, p, s] and not IFa[1, p, s]  # out head first, not through the plate
        holes = [j for j in rel.meta["joints"] if j["kind"] == "hole"]
        assert [(j["fastener_name"], j["other_name"], j["axis"], j["direction"]) for j in holes] \
            == [("S1_screw", "P1_plate", OWN, "axis+")]
        inp = load_plan_input(store).inp
    assert inp.if_.shape == (8, 3, 3)
    b = names.index("B1_base")
    seq = np.array([s, p, b])
    ev = evaluate(inp, seq[None])
    assert ev.order_ok[0].all() and ev.direction[0, 0] == 6  # the screw leaves along axis+
    steps = check_sequence(inp, seq)
    assert steps[0].free == ["axis+"]
    # with the own-axis rows dropped the screw has no way out (the world-axes analysis)
    six = dataclasses.replace(inp, if_=inp.if_[:6])
    assert not evaluate(six, seq[None]).order_ok[0, 0]
    # taken after the plate, the screw's reasons name its axis with the vector
    assert "axis+ (+0.71, +0.00, +0.71)" not in " ".join(steps[0].reasons(inp))


def test_the_vote_picks_and_groups_faces_as_a_full_sort_does():
    """The frame vote's largest faces (`_largest`) are the first of a stable argsort, ties in
    index order, and its groups of equal normals (`_unique_rows`) are np.unique's, -0.0 equal
    to 0.0 as there; on many ties, so the order is the sorts' own, not the values'."""
    from dspstudio.core.frame import _largest, _unique_rows

    rng = np.random.default_rng(7)
    for n, count in ((50_000, 20_000), (1000, 999), (1000, 1000), (10, 3)):
        w = np.round(rng.random(n), 2)  # about 100 distinct areas: ties everywhere
        assert np.array_equal(_largest(w, count), np.argsort(-w, kind="stable")[:count])
    x = np.round(rng.normal(size=(20_000, 3)), 1)
    x[::7] *= -0.0  # signed zeros among the rows
    _, first, group = np.unique(x, axis=0, return_index=True, return_inverse=True)
    mine_first, mine_group = _unique_rows(x)
    assert np.array_equal(first, mine_first) and np.array_equal(group.reshape(-1), mine_group)
