"""The human-worker guide of the demo product: one section per step, each with a real picture."""

from __future__ import annotations

import base64
import io
import sqlite3
from dataclasses import replace
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from dspstudio.core.demo import build_demo
from dspstudio.core.export.guide import (
    GuideSettings,
    guide_html,
    guide_markdown,
    guide_steps,
    overview_picture,
    step_pictures,
)
from dspstudio.core.export.render import (
    RenderSettings,
    build_scene,
    png_bytes,
    rasterize,
    render_step,
)
from dspstudio.core.plan import Plan
from dspstudio.core.plan_settings import PlanSettings
from dspstudio.pipeline import planning
from dspstudio.pipeline.analysis import analyze
from dspstudio.pipeline.product import import_assembly
from dspstudio.store import Store

QUICK_PLAN = PlanSettings(generations=5, iterations=1, population=30, init="ccgi-feasible")


def plan_demo(folder: Path) -> int:
    """Import the demo into `folder`, run the real analysis and a short search; the run id.

    The store's WAL is folded into the file, so the .dsp file can be copied as a template.
    """
    import_assembly(build_demo(), projects_dir=folder, force=True)
    with Store.open("demo", folder) as store:
        analyze(store, workers=1)
        outcome = planning.plan(store, QUICK_PLAN)
        assert outcome.available, outcome.explanation
    con = sqlite3.connect(folder / "demo.dsp")
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    con.close()
    return outcome.run_id


def orange(image: np.ndarray) -> np.ndarray:
    """(h, w) bool: pixels of the highlight hue at any shading (grey has r = g = b)."""
    r, g, b = (image[..., k].astype(int) for k in range(3))
    return (r > 80) & (r > 1.8 * g) & (g > 1.5 * b)


def blue(image: np.ndarray) -> np.ndarray:
    r, g, b = (image[..., k].astype(int) for k in range(3))
    return (b > 150) & (b > r + 80)


class Sections(HTMLParser):
    """Collects, per <section class="step">, the src of its <img> tags and its text."""

    def __init__(self) -> None:
        super().__init__()
        self.sections: list[dict] = []
        self.css = ""
        self._in_style = False
        self._depth = 0

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "section" and "step" in attrs.get("class", "").split():
            self.sections.append({"id": attrs.get("id"), "images": [], "text": ""})
            self._depth = 1
        elif tag == "section" and self._depth:
            self._depth += 1
        if tag == "img" and self._depth:
            self.sections[-1]["images"].append(attrs["src"])
        self._in_style = tag == "style"

    def handle_endtag(self, tag):
        if tag == "section" and self._depth:
            self._depth -= 1
        if tag == "style":
            self._in_style = False

    def handle_data(self, data):
        if self._in_style:
            self.css += data
        elif self._depth:
            self.sections[-1]["text"] += data


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    folder = tmp_path_factory.mktemp("projects")
    run = plan_demo(folder)
    with Store.open("demo", folder) as store:
        assembly = store.load_assembly()
        plan = planning.show(store, run)
    steps = guide_steps(assembly, plan)
    return assembly, plan, steps, step_pictures(assembly, steps)


def test_html_guide_has_one_section_with_one_picture_per_step(demo):
    assembly, plan, steps, pictures = demo
    overview = overview_picture(assembly, GuideSettings())
    page = guide_html("demo", plan, steps, pictures, overview=overview)
    parser = Sections()
    parser.feed(page)
    assert len(parser.sections) == len(plan.steps) == 25
    # the overview (whole product, nothing highlighted) sits in the header, outside the steps
    assert page.count("<img ") == 26
    assert orange(np.asarray(Image.open(io.BytesIO(overview)).convert("RGB"))).sum() == 0
    for k, (section, step) in enumerate(zip(parser.sections, plan.steps)):
        assert section["id"] == f"step-{k + 1:02d}"
        agent = "human" if k == len(steps) - 1 else step.agent  # the base: unclamped by hand
        assert step.name in section["text"] and agent in section["text"]
        (src,) = section["images"]
        prefix = "data:image/png;base64,"
        assert src.startswith(prefix)
        data = base64.b64decode(src[len(prefix) :])
        assert data[:8] == b"\x89PNG\r\n\x1a\n"
        image = np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))
        assert image.shape == (440, 640, 3)
        assert orange(image).sum() >= 20, f"step {k + 1}: the part to remove is not highlighted"
        if step.direction is not None:
            assert blue(image).sum() >= 50, f"step {k + 1}: no withdrawal arrow"
    css = parser.css.replace(" ", "")
    assert "@page{size:A4" in css and "break-inside:avoid" in css


def test_notes_follow_agent_and_labels(demo):
    assembly, plan, steps, _ = demo
    by_name = {s.name: s for s in steps}
    belt = by_name["P06_belt_manual_flexible"]
    assert belt.agent == "human" and belt.tool_text == "by hand"
    assert any(n.startswith("Manual step") for n in belt.notes)
    assert any(n.startswith("Flexible part") for n in belt.notes)
    motor = by_name["P04_motor_manual_value"]
    assert any(n.startswith("Value part") for n in motor.notes)
    screw = by_name["P13_screw_M3"]
    assert screw.agent == "robot" and screw.tool_text.startswith("E4: M3 hex wrench")
    assert any(n.startswith("Robot step") for n in screw.notes)
    assert not any("Value part" in n or "Flexible" in n for n in screw.notes)
    # the spacer under the motor pulley stays in the pictures while the motor is there
    spacer = next(p.id for p in assembly.parts if p.name == "P26_spacer_ignore")
    assert spacer in by_name["P05_motorpulley"].context  # the motor comes out after its pulley
    assert spacer not in steps[-1].context  # it does not touch the base plate


def test_markdown_links_every_picture(demo):
    _, plan, steps, _ = demo
    images = [f"guide_images/step-{s.number:02d}.png" for s in steps]
    text = guide_markdown("demo", plan, steps, images)
    assert text.count("\n## Step ") == len(steps)
    for image in images:
        assert f"]({image})" in text
    belt = next(s for s in steps if s.name.startswith("P06"))
    assert f"| {belt.number} | P06\\_belt\\_manual\\_flexible | human | by hand |" in text


def test_highlight_and_arrow_come_from_the_step_alone(demo):
    assembly, plan, _, _ = demo
    settings = RenderSettings(width=320, height=220, probe=0)  # one fixed view for all three
    scene = build_scene(assembly.parts, settings)
    everything = [p.id for p in assembly.parts]
    plain = render_step(scene, everything, None, None, settings)
    assert orange(plain).sum() == 0 and blue(plain).sum() == 0
    pulley = next(p.id for p in assembly.parts if p.name == "P09_outputpulley")
    lit = render_step(scene, everything, pulley, None, settings)
    assert orange(lit).sum() > 100 and blue(lit).sum() == 0
    # only the highlighted part changed colour: elsewhere the pictures agree
    assert np.all(plain[~orange(lit)] == lit[~orange(lit)], axis=-1).mean() > 0.97
    arrow = render_step(scene, everything, pulley, "+z", settings)
    assert blue(arrow).sum() > 50
    # fewer parts, fewer covered pixels
    background = np.all(plain == 255, axis=-1).sum()
    base_only = render_step(scene, [everything[0]], None, None, settings)
    assert np.all(base_only == 255, axis=-1).sum() > background


def test_rasterize_covers_pixel_centres_and_keeps_the_nearest():
    # a 20 x 20 pixel square (two triangles) at depth 5 and a big triangle over half of it
    square = np.array([[[10, 10], [30, 10], [30, 30]], [[10, 10], [30, 30], [10, 30]]], float)
    big = np.array([[[0, 0], [40, 0], [0, 40]]], float)  # centres with i + j <= 39: 820 pixels
    xy = np.concatenate([square, big])
    ids = rasterize(xy, np.array([[5.0] * 3, [5.0] * 3, [1.0] * 3]), 40, 40)
    overlap = 210  # square pixels (i, j in 10..29) with i + j <= 39
    assert (ids >= 0).sum() == 400 + 820 - overlap
    assert (ids == 2).sum() == 820 and np.isin(ids, [0, 1]).sum() == 400 - overlap
    assert ids[12, 12] == 2 and ids[25, 25] in (0, 1) and ids[39, 39] == -1
    # farther big triangle: the square wins all of its 400 pixels
    ids = rasterize(xy, np.array([[1.0] * 3, [1.0] * 3, [5.0] * 3]), 40, 40)
    assert np.isin(ids, [0, 1]).sum() == 400 and (ids == 2).sum() == 820 - overlap
    # a depth slope across the square: the plane is interpolated, not one depth per triangle
    tilted = np.array([[0.0, 9.0, 9.0], [0.0, 9.0, 0.0], [3.0] * 3])  # square: 0 -> 9 along x
    ids = rasterize(xy, tilted, 40, 40)
    row = ids[12]  # square nearer up to x = 16.7, the triangle up to its edge i + j = 39
    assert np.isin(row[10:17], [0, 1]).all() and (row[17:28] == 2).all()
    assert np.isin(row[28:30], [0, 1]).all()


def test_png_round_trip():
    image = np.zeros((6, 8, 3), dtype=np.uint8)
    image[2:4, 3:5] = (240, 96, 16)
    back = np.asarray(Image.open(io.BytesIO(png_bytes(image))).convert("RGB"))
    assert np.array_equal(back, image)


def test_guide_settings_shape_the_pictures(demo):
    assembly, plan, steps, _ = demo
    small = GuideSettings(render=RenderSettings(width=200, height=120, supersample=1))
    (png,) = step_pictures(assembly, steps[:1], small)
    assert Image.open(io.BytesIO(png)).size == (200, 120)


def test_big_meshes_are_decimated_to_their_largest_triangles(demo):
    assembly, _, _, _ = demo
    full = build_scene(assembly.parts)
    cut = build_scene(assembly.parts, RenderSettings(max_faces=2000))
    assert len(cut.triangles) == 2000 < len(full.triangles)
    area = np.linalg.norm(
        np.cross(
            full.triangles[:, 1] - full.triangles[:, 0], full.triangles[:, 2] - full.triangles[:, 0]
        ),
        axis=1,
    )
    kept = np.linalg.norm(
        np.cross(
            cut.triangles[:, 1] - cut.triangles[:, 0], cut.triangles[:, 2] - cut.triangles[:, 0]
        ),
        axis=1,
    )
    assert kept.min() >= np.sort(area)[-2000] * (1 - 1e-9)
    # the picture of the decimated product still shows the big parts where they were
    settings = RenderSettings(width=160, height=110, probe=0, max_faces=2000)
    everything = [p.id for p in assembly.parts]
    a = render_step(full, everything, None, None, settings) < 250
    b = render_step(cut, everything, None, None, settings) < 250
    assert (a & b).sum() > 0.9 * a.sum()


def test_a_failing_step_carries_its_reasons(demo):
    assembly, plan, _, _ = demo
    broken = replace(plan, available=False, steps=list(plan.steps))
    broken.steps[3] = replace(plan.steps[3], ok=False,
                              reasons=["P12_nut is blocked in every direction"])
    steps = guide_steps(assembly, broken)
    assert any("not feasible as planned: P12_nut is blocked" in n for n in steps[3].notes)
    assert not any("not feasible" in n for s in steps[:3] for n in s.notes)
    page = guide_html("demo", broken, steps[:4], [png_bytes(np.zeros((4, 4, 3), np.uint8))] * 4)
    assert "This plan is not available" in page


def test_a_small_part_gets_a_ring_and_a_magnified_inset(demo):
    assembly, _, _, _ = demo
    settings = RenderSettings(width=320, height=220, probe=0)
    plain = RenderSettings(width=320, height=220, probe=0, inset=0.0, marker_below=0.0)
    scene = build_scene(assembly.parts, settings)
    everything = [p.id for p in assembly.parts]
    screw = next(p.id for p in assembly.parts if p.name == "P25_screw_M3")
    pulley = next(p.id for p in assembly.parts if p.name == "P09_outputpulley")
    bare = orange(render_step(scene, everything, screw, "+z", plain))
    marked = orange(render_step(scene, everything, screw, "+z", settings))
    # the inset's frame alone is longer than the whole picture is wide
    assert marked.sum() > bare.sum() + 2 * 320 * settings.inset
    # ... and sits in a corner of the picture
    new = marked & ~bare
    iw, ih = int(320 * settings.inset) + 8, int(220 * settings.inset) + 8
    corners = [new[:ih, :iw], new[:ih, -iw:], new[-ih:, :iw], new[-ih:, -iw:]]
    assert max(c.sum() for c in corners) > 2 * (iw + ih) - 40
    big_plain = render_step(scene, everything, pulley, "+z", plain)
    big = render_step(scene, everything, pulley, "+z", settings)
    assert np.array_equal(big, big_plain)  # a big part needs neither


def test_a_part_deep_in_a_well_is_seen_from_along_its_withdrawal():
    import trimesh

    from dspstudio.core.assembly import Part

    # a 2 mm cube at the bottom of a 20 mm deep well of 5 mm radius: the oblique views look at
    # the well's wall; only a view close to +z (its free withdrawal) sees into it
    well = trimesh.creation.annulus(r_min=0.005, r_max=0.008, height=0.02)
    well.apply_translation([0, 0, 0.01])
    cube = trimesh.creation.box([0.002] * 3)
    cube.apply_translation([0, 0, 0.001])
    parts = [Part(name, name, np.asarray(m.vertices), np.asarray(m.faces), id=k + 1)
             for k, (name, m) in enumerate((("well", well), ("cube", cube)))]  # fmt: skip
    scene = build_scene(parts)
    seen = render_step(scene, [1, 2], 2, "+z", RenderSettings(width=160, height=110))
    assert orange(seen).sum() > 20
    oblique_only = RenderSettings(width=160, height=110, fallback_bias=0.55)
    hidden = render_step(scene, [1, 2], 2, "+z", oblique_only)
    assert orange(hidden).sum() < orange(seen).sum() / 4


def test_the_base_step_is_unclamped_by_hand(demo):
    assembly, plan, steps, pictures = demo
    base = steps[-1]
    assert plan.steps[-1].part == base.part
    assert base.agent == "human" and base.tool_text == "by hand" and base.robot == {}
    assert any(n.startswith("Base part:") and "unclamp it by hand" in n for n in base.notes)
    assert not any("Robot step" in n for n in base.notes)
    parser = Sections()
    parser.feed(guide_html("demo", plan, steps, pictures))
    last = parser.sections[-1]["text"]
    assert "unclamp" in last and "robot" not in last.lower() and "E7" not in last


def test_the_ring_is_mentioned_only_where_a_part_is_ringed(demo):
    assembly, plan, steps, pictures = demo
    assert any(s.ringed for s in steps) and not all(s.ringed for s in steps)
    parser = Sections()
    parser.feed(guide_html("demo", plan, steps, pictures))
    for step, section in zip(steps, parser.sections):
        assert ("ringed" in section["text"]) == step.ringed, step.name
    text = guide_markdown("demo", plan, steps, ["x.png"] * len(steps))
    assert text.count("ringed") == sum(s.ringed for s in steps)


def test_the_guide_says_when_the_camera_looks_from_below(demo):
    import dataclasses

    from dspstudio.core.export.guide import caption
    from dspstudio.core.export.render import render_view

    assembly, _, steps, _ = demo
    scene = build_scene(assembly.parts)
    everything = [p.id for p in assembly.parts]
    small = RenderSettings(width=160, height=110, probe=0)
    screw = next(p.id for p in assembly.parts if p.name == "P25_screw_M3")
    assert render_view(scene, everything, screw, "-z", small)[1].from_below
    assert not render_view(scene, everything, screw, "+z", small)[1].from_below
    above = dataclasses.replace(steps[0], from_below=False)
    below = dataclasses.replace(steps[1], from_below=True)
    assert "The view switches: Seen from below" in caption(below, above)
    assert "The view switches" not in caption(below, below)
    assert "Seen from below" in caption(below, below)
    assert "from above again" in caption(above, below)
    assert "below" not in caption(above, above) and "below" not in caption(above, None)
    page = guide_html("demo", Plan([], []), [above, below], [b"", b""])
    assert page.count("view from below</span>") == 1


def test_two_to_four_steps_fit_an_a4_page():
    import re

    settings = GuideSettings()
    page = guide_html("demo", Plan([], []), [], [], settings)
    css = page.replace(" ", "")
    assert f"grid-template-columns:{settings.image_width_mm}mm1fr" in css  # text beside picture
    printed = float(re.search(r"figureimg\{width:(\d+)mm", css).group(1))
    picture_mm = printed * settings.render.height / settings.render.width
    usable_mm = 297 - 2 * settings.page_margin_mm
    per_page = usable_mm // (picture_mm + settings.step_text_mm)
    assert 2 <= per_page <= 4


def test_the_page_template_is_filled_and_escaped():
    from dspstudio.core.assembly import Labels
    from dspstudio.core.export.guide import GUIDE_TEMPLATE, GuideStep
    from dspstudio.core.plan import PlanStep

    assert GUIDE_TEMPLATE.is_file() and GUIDE_TEMPLATE.suffix == ".html"  # shipped as package data
    step = GuideStep(1, 3, "P<1>", "robot", "E4", "E4: wrench", "+z", Labels(value=True),
                     [], [], ["mind <this>"], {"slot": 2})
    plan = Plan([3], [PlanStep(3, "P<1>")], objectives={"difficulty": 0.5}, run=7,
                available=False)
    page = guide_html("a&b", plan, [step], [b"png"], stale=True, overview=b"ov")
    assert "$" not in page and page.startswith("<!DOCTYPE html>") and page.endswith("</html>\n")
    assert "<title>Disassembly guide: a&amp;b</title>" in page
    # the one step is the base's: no removal by either, the worker unclamps it
    assert ("Plan run 7 &middot; 1 steps\n(0 by a human, 0 by the robot, then the base "
            "unclamped)") in page
    assert "Difficulty 0.500" in page and "This plan is not available" in page
    assert "This plan is stale" in page and 'alt="a&amp;b as it arrives"' in page
    assert "P&lt;1&gt;" in page and "<li>mind &lt;this&gt;</li><li>Jig 3</li>" in page
    assert '<span class="badge value">value part</span>' in page


def test_a_tool_change_is_a_line_before_its_step_and_counts_in_the_robot_time():
    from dspstudio.core.assembly import Assembly

    robot = {"agent": "robot", "ok": True, "reasons": [], "direction": "+z"}
    plan = Plan.from_json({
        "run": 2, "sequence": [3, 4, 1], "objectives": {"difficulty": 0.5},
        "robot_seconds": 20.04, "tool_change_seconds": 9.14,
        "steps": [{"part": 3, "name": "screw", "tool": "E4", **robot},
                  {"part": 4, "name": "cover", "tool": "E2", **robot,
                   "tool_change": {"from": "E4", "to": "E2", "seconds": 9.14}},
                  {"part": 1, "name": "base", "tool": "E2", **robot}],
    })  # fmt: skip
    steps = guide_steps(Assembly(name="x", parts=[]), plan)
    assert [s.tool_change is not None for s in steps] == [False, True, False]
    line = ("Tool change E4 -> E2 at the rack, 9.1 s, before step 2 (the robot leaves E4 in its "
            "dock and takes E2).")
    page = guide_html("x", plan, steps, [b"png"] * 3)
    assert page.count('<p class="change">') == 1
    at = page.index(line.replace(">", "&gt;"))  # escaped, shown as "->"
    assert page.index('id="step-01"') < at < page.index('id="step-02"')
    assert "Robot time 20.0 s (tool changes 9.1 s)" in page
    text = guide_markdown("x", plan, steps, ["a.png", "b.png", "c.png"])
    assert text.index(f"*{line}*") < text.index("## Step 2: cover")
    assert text.index("## Step 1: screw") < text.index(f"*{line}*")
    assert "by the robot, then the base unclamped). Robot time 20.0 s (tool changes 9.1 s)." in text
