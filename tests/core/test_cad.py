"""Importers on the real shared CAD files and on GLB / STL files written from them."""

from collections import Counter

import numpy as np
import pytest
import trimesh

from dspstudio.core.cad import load_cad
from dspstudio.errors import DspError
from tests.conftest import AS1, TOOLPOST


def kind(name: str) -> str:
    return name.split("_")[0]


def test_as1_parts_counts_names_and_labels():
    assembly = load_cad(AS1)
    assert len(assembly.parts) == 18
    counts = Counter(kind(p.name) for p in assembly.parts)
    assert counts == {"plate": 1, "l-bracket": 2, "bolt": 6, "nut": 8, "rod": 1}
    for part in assembly.parts:
        expected = {"bolt": "bolt", "nut": "nut", "plate": "plate"}.get(kind(part.name))
        if expected:
            assert part.labels.task == expected, part.name
            assert part.labels.source["task"] == "inferred"
    names = [p.name for p in assembly.parts]
    assert len(set(names)) == 18


def test_as1_meshes_are_watertight_in_metres():
    assembly = load_cad(AS1)
    for part in assembly.parts:
        mesh = part.mesh
        assert mesh.is_watertight, part.name
        assert mesh.volume > 0
    plate = next(p for p in assembly.parts if p.name == "plate")
    extent = plate.bbox[1] - plate.bbox[0]
    # The AS1 plate is 180 x 150 x 20 mm; read as metres.
    np.testing.assert_allclose(sorted(extent), [0.02, 0.15, 0.18], atol=1e-6)
    assert plate.path == "as1/plate_1"


def test_toolpost_has_its_eight_parts():
    assembly = load_cad(TOOLPOST)
    names = sorted(p.name for p in assembly.parts)
    assert names == sorted(["block", "Ring", "Part1", "body", "Part1_1", "Part2", "wedge",
                            "distance piece"])
    assert all(p.mesh.volume > 0 for p in assembly.parts)


def test_glb_scene_import_matches_step(tmp_path):
    step = load_cad(AS1)
    scene = trimesh.Scene()
    for part in step.parts:
        scene.add_geometry(part.mesh, node_name=part.name, geom_name=part.name)
    glb = tmp_path / "as1.glb"
    glb.write_bytes(scene.export(file_type="glb"))
    imported = load_cad(glb)
    assert sorted(p.name for p in imported.parts) == sorted(p.name for p in step.parts)
    volumes = {p.name: p.mesh.volume for p in step.parts}
    for part in imported.parts:
        assert part.mesh.volume == pytest.approx(volumes[part.name], rel=1e-5)


def test_folder_of_stl_in_millimetres(tmp_path):
    folder = tmp_path / "parts"
    folder.mkdir()
    trimesh.creation.box((10, 20, 30)).export(folder / "P1_cover_base.stl")
    trimesh.creation.cylinder(radius=2, height=12).export(folder / "screw_m4.stl")
    assembly = load_cad(folder)
    by_name = {p.name: p for p in assembly.parts}
    assert set(by_name) == {"P1_cover_base", "screw_m4"}
    np.testing.assert_allclose(by_name["P1_cover_base"].mesh.extents, [0.01, 0.02, 0.03])
    assert by_name["P1_cover_base"].labels.base
    assert by_name["screw_m4"].labels.task == "screw"
    in_metres = load_cad(folder, units="m")
    assert in_metres.parts[0].mesh.extents.max() == pytest.approx(30)


@pytest.mark.parametrize(
    "content, message",
    [
        (b"hello", "not a STEP file"),
        (AS1.read_bytes()[:200_000], "truncated"),
        (b"ISO-10303-21;\nHEADER;\nENDSEC;\nDATA;\nENDSEC;\nEND-ISO-10303-21;\n", "no solids"),
    ],
)
def test_bad_step_files_are_refused_clearly(tmp_path, content, message):
    path = tmp_path / "bad.stp"
    path.write_bytes(content)
    with pytest.raises(DspError, match=message):
        load_cad(path)
