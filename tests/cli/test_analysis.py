"""`dspstudio analyze` and `dspstudio matrices` on real stores, as a user runs them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dspstudio.errors import DspError
from dspstudio.pipeline.analysis import analyze, parse_length
from dspstudio.pipeline.readers import load_relations
from dspstudio.progress import Cancelled
from dspstudio.store import Store
from tests.conftest import AS1, file_digest


@pytest.fixture
def as1(cli, projects):
    cli("import", AS1, "--name", "as1")
    return projects / "as1.dsp"


def test_analyze_then_matrices_json(cli, as1):
    out = cli("analyze", "-p", "as1", "--workers", "1").stdout
    assert "18 parts, 32 pairs in contact" in out
    assert "largest chord errors" in out
    res = cli("matrices", "-p", "as1", "--json")
    data = json.loads(res.stdout)
    assert set(data) >= {
        "parts",
        "names",
        "directions",
        "moves",
        "if",
        "cf",
        "cs",
        "ct",
        "settings",
        "tolerances",
    }
    n = len(data["parts"])
    # the tolerances the analysis took from the meshes: chord error per part, pair sums
    chord = np.array(data["tolerances"]["chord_error"])
    pair = np.array(data["tolerances"]["pair_tolerance"])
    assert chord.shape == (n,) and pair.shape == (n, n) and (chord > 0).all()
    assert pair[0, 1] == pytest.approx(chord[0] + chord[1]) and pair[0, 0] == 0
    assert data["settings"]["mesh_tolerance"] is True
    assert n == 18 and len(data["names"]) == 18
    assert data["directions"] == ["+x", "-x", "+y", "-y", "+z", "-z"]
    assert len(data["moves"]) == 12
    IF, CF, CS, CT = (np.array(data[k]) for k in ("if", "cf", "cs", "ct"))
    assert IF.shape == (6, n, n) and CF.shape == (12, n, n) and CS.shape == CT.shape == (n, n)
    assert set(np.unique(IF)) <= {0, 1} and set(np.unique(CT)) <= {0, 1}
    assert np.triu(CT, 1).sum() == 32
    assert data["settings"]["clearance"] == pytest.approx(1e-4)
    assert data["settings"]["stale"] is False
    # [j][i][k] = k moving relative to i: the rod leaves along +x past every part
    rod = data["names"].index("rod")
    assert IF[0, :, rod].all() and not IF[2, :, rod].all()
    table = cli("matrices", "-p", "as1").stdout
    assert "32 pairs in contact" in table


def test_clearance_option_and_parse():
    assert parse_length("0.1mm") == pytest.approx(1e-4)
    assert parse_length("100um") == pytest.approx(1e-4)
    assert parse_length("0.0001") == pytest.approx(1e-4)
    with pytest.raises(DspError, match="0.1mm"):
        parse_length("a bit")


def test_clearance_is_stored(cli, as1):
    cli("analyze", "-p", "as1", "--clearance", "0.2mm", "--workers", "1")
    data = json.loads(cli("matrices", "-p", "as1", "--json").stdout)
    assert data["settings"]["clearance"] == pytest.approx(2e-4)
    bad = cli("analyze", "-p", "as1", "--clearance", "5cm", ok=False)
    assert bad.exit_code == 1 and "out of range" in bad.output


def test_matrices_before_analyze_says_what_to_do(cli, as1):
    res = cli("matrices", "-p", "as1", "--json", ok=False)
    assert res.exit_code == 1
    assert "dspstudio analyze -p as1" in res.output
    assert "Traceback" not in res.output


def test_label_change_makes_matrices_stale(cli, as1):
    cli("analyze", "-p", "as1", "--workers", "1")
    with Store.open(as1) as store:
        load_relations(store)  # fresh
    cli("label", "-p", "as1", "nut_1", "--ignore")
    res = cli("matrices", "-p", "as1", "--json")
    assert json.loads(res.stdout)["settings"]["stale"] is True
    assert "stale" in res.stderr
    with Store.open(as1) as store, pytest.raises(DspError, match="stale"):
        load_relations(store)
    cli("analyze", "-p", "as1", "--workers", "1")
    data = json.loads(cli("matrices", "-p", "as1", "--json").stdout)
    assert len(data["parts"]) == 17 and "nut_1" not in data["names"]
    assert data["settings"]["stale"] is False


def test_cancel_leaves_store_unchanged(cli, as1):
    cli("analyze", "-p", "as1", "--workers", "1")
    before = file_digest(as1)

    def stop(done, total, message=""):
        if message == "relations" and done >= 1:
            raise Cancelled()

    with Store.open(as1) as store:
        with pytest.raises(Cancelled):
            analyze(store, workers=1, progress=stop)
    assert file_digest(as1) == before


def test_unknown_product(cli, projects):
    res = cli("analyze", "-p", "nothing", ok=False)
    assert res.exit_code == 1 and "Traceback" not in res.output


def test_analyze_on_a_dask_cluster_stores_the_same_matrices(cli, as1):
    distributed = pytest.importorskip("distributed")
    cli("analyze", "-p", "as1", "--workers", "2")
    local = json.loads(cli("matrices", "-p", "as1", "--json").stdout)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, protocol="tcp", dashboard_address=None
    ) as cluster:
        out = cli("analyze", "-p", "as1", "--scheduler", cluster.scheduler_address).stdout
    assert "Dask at tcp://" in out
    remote = json.loads(cli("matrices", "-p", "as1", "--json").stdout)
    for key in ("parts", "if", "cf", "cs", "ct"):
        assert remote[key] == local[key], key


def test_part_geometry_on_two_processes_is_the_same(monkeypatch):
    """The bodies' geometry computed on worker processes (large meshes) is bit for bit the
    geometry computed here."""
    from dspstudio.core.demo import build_demo
    from dspstudio.core.relations import RelationSettings, part_geometry
    from dspstudio.pipeline import analysis

    monkeypatch.setattr(analysis, "GEOMETRY_INLINE_FACES", 0)  # the demo's meshes are small
    parts = build_demo().parts
    v, f, s = [p.vertices for p in parts], [p.faces for p in parts], RelationSettings()
    for g, v_, f_ in zip(analysis._geometries(v, f, s, 2), v, f, strict=True):
        here = part_geometry(v_, f_, s)
        for name in ("tri", "normal", "lo", "hi", "com", "rmax", "corner_normal", "chord"):
            assert np.array_equal(getattr(g, name), getattr(here, name)), name


def test_an_analysis_that_sends_nothing_does_not_claim_the_cluster(cli, projects):
    # every pair reused: nothing goes to the scheduler, and the summary says so instead of
    # "on Dask at ..." (nothing listens at port 1)
    from tests.conftest import TOOLPOST

    cli("import", TOOLPOST, "--name", "tp")
    cli("analyze", "-p", "tp", "--workers", "1")
    out = " ".join(cli("analyze", "-p", "tp", "--scheduler", "tcp://127.0.0.1:1").stdout.split())
    assert "nothing was sent to Dask at tcp://127.0.0.1:1" in out
    assert "on Dask at" not in out
