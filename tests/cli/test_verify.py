"""`dspstudio verify` and the verification `export --mcap` runs, on a real simulated and planned
store: a clean export, motions made too fast, and files that are no dspstudio MCAP."""

from __future__ import annotations

import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from dspstudio.core.export.mcap import read_segments
from dspstudio.store import Store
from tests.cli.test_robot import make_capped
from tests.conftest import Cli
from tests.core.test_robot import workcell_file


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Path:
    """The capped product analysed, simulated in its own two-slot workcell and planned (once for
    the module); tests get copies of its store. The workcell file stays where it was."""
    folder = tmp_path_factory.mktemp("capped")
    cli = Cli(folder)
    make_capped(folder, cli).close()
    cell = workcell_file(folder, [(0.45, 0.0, 0.0), (0.45, 0.25, 180.0)])
    cli("simulate", "-p", "capped", "--workers", "1", "--workcell", cell)
    cli("plan", "-p", "capped", "--generations", "10", "--population", "20")
    con = sqlite3.connect(folder / "capped.dsp")
    con.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    con.close()
    return folder


@pytest.fixture
def capped(projects, template) -> Path:
    shutil.copy(template / "capped.dsp", projects / "capped.dsp")
    return projects


@pytest.mark.slow
def test_an_exported_plan_verifies_clear(cli, capped, template, tmp_path) -> None:
    path = tmp_path / "capped.mcap"
    out = cli("export", "-p", "capped", "--mcap", path)
    assert f"wrote {path}" in out.stdout and "warning" not in out.output
    r = cli("verify", "--mcap", path)
    assert r.stdout.splitlines() == ["all 2 trajectories clear"]
    # the product and the workcell given explicitly: the same
    r = cli("verify", "--mcap", path, "-p", "capped", "--workcell", template / "cell.toml")
    assert r.stdout.splitlines() == ["all 2 trajectories clear"]
    # what the file says each trajectory does, as the store has it
    segments, product, head = read_segments(path)
    assert product == "capped" and head["workcell"] == str(template / "cell.toml")
    with Store.open("capped", capped) as store:
        ids = {r["name"]: r["id"] for r in store.part_table()}
        m = store.load_result("motion").arrays
    assert [s.part for s in segments] == [ids["cap"], ids["block"]]  # the cap comes off first
    assert segments[0].removed == set() and segments[1].removed == {ids["cap"]}
    assert [s.tool for s in segments] == ["E1", "E2"]
    for s in segments:
        assert s.kind == "motion" and s.contact is not None and s.opening > 0
        assert 0 < s.phases[0] < s.phases[1] < s.times[-1]
        assert s.velocities.shape == s.accelerations.shape == s.points.shape
    # velocities and accelerations are the stored ones, not differences of the positions
    offs = m["traj_offsets"]
    for s in segments:
        (k,) = [k for k in range(len(offs) - 1) if offs[k + 1] - offs[k] == len(s.times)
                and np.array_equal(m["traj_points"][offs[k]:offs[k + 1]], s.points)]  # fmt: skip
        assert np.array_equal(m["traj_accelerations"][offs[k] : offs[k + 1]], s.accelerations)
        assert np.allclose(m["motion_phases"][k], s.phases)


@pytest.mark.slow
def test_motions_too_fast_are_refused_unless_forced(cli, capped, tmp_path) -> None:
    with Store.open("capped", capped) as store:
        m = store.load_result("motion")
        arrays = dict(m.arrays)
        # every trajectory run in a fifth of its time: the same path, five times as fast
        arrays["traj_times"] = m.arrays["traj_times"] * 0.2
        arrays["traj_velocities"] = m.arrays["traj_velocities"] * 5
        arrays["motion_phases"] = m.arrays["motion_phases"] * 0.2
        store.save_result("motion", arrays, m.meta, m.input_hash)
    path = tmp_path / "fast.mcap"
    r = cli("export", "-p", "capped", "--mcap", path, "--json", tmp_path / "plan.json", ok=False)
    assert r.exit_code == 1
    (line,) = r.output.strip().splitlines()
    assert "not written, it fails verification" in line and "velocity" in line
    assert "beyond the limit" in line and "--force" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["projects"]  # neither file, no temp
    r = cli("export", "-p", "capped", "--mcap", path, "--force")
    assert path.exists() and "fails verification (written with --force)" in r.output
    r = cli("verify", "--mcap", path, ok=False)
    assert r.exit_code == 1
    lines = r.stdout.splitlines()
    assert lines and all("beyond the limit" in x for x in lines)
    assert any(x.startswith("step 1 (cap): ") and " velocity " in x for x in lines)
    assert any(x.startswith("step 2 (block): ") for x in lines)


def test_files_that_are_no_dspstudio_mcap_are_one_line_errors(cli, projects, tmp_path) -> None:
    from mcap_ros2.writer import Writer

    text = tmp_path / "notes.mcap"
    text.write_text("not a recording\n")
    r = cli("verify", "--mcap", text, ok=False)
    assert r.exit_code == 1 and len(r.output.strip().splitlines()) == 1
    assert "is not an MCAP file" in r.output and "export it again" in r.output
    # a real MCAP of another tool (or an older dspstudio): what is missing, and what to do
    other = tmp_path / "other.mcap"
    with open(other, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef("std_msgs/msg/String", "string data\n")
        w.write_message("/dsp/plan", schema, {"data": "{}"}, log_time=1, publish_time=1)
        w.finish()
    r = cli("verify", "--mcap", other, ok=False)
    assert r.exit_code == 1 and len(r.output.strip().splitlines()) == 1
    assert "no dspstudio segment record" in r.output and "export it again" in r.output
    r = cli("verify", "--mcap", tmp_path / "none.mcap", ok=False)
    assert r.exit_code == 1 and "not found" in r.output
