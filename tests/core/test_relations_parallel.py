"""The same relation matrices inline, in local processes and on a Dask cluster."""

from __future__ import annotations

import numpy as np
import pytest

from dspstudio.core.cad import load_cad
from dspstudio.core.parallel import run_chunks, split
from dspstudio.core.relations import part_geometry, relations
from dspstudio.errors import DspError
from dspstudio.progress import Cancelled
from tests.conftest import AS1


def _square(shared, chunk):
    return [shared * x * x for x in chunk]


@pytest.fixture(scope="module")
def as1_geoms():
    return [part_geometry(p.vertices, p.faces) for p in load_cad(AS1).parts]


def _same(a, b):
    for name in ("IF", "CF", "CS", "CT"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.narrow_pairs == b.narrow_pairs and a.triangle_pairs == b.triangle_pairs


def test_run_chunks_local_and_inline_agree():
    chunks = split(list(range(23)), 5)
    assert [len(c) for c in chunks] == [5, 4, 5, 4, 5]
    seen = []
    inline = run_chunks(
        _square, chunks, shared=2, workers=1, progress=lambda d, t, m: seen.append(d)
    )
    pooled = run_chunks(_square, chunks, shared=2, workers=2)
    spawned = run_chunks(_square, chunks, shared=2, workers=2, start_method="forkserver")
    assert inline == pooled == spawned == [[2 * x * x for x in c] for c in chunks]
    assert seen == [0, 1, 2, 3, 4, 5]
    with pytest.raises(DspError, match="at least 1"):
        run_chunks(_square, chunks, shared=2, workers=0)


def test_cancel_propagates():
    def stop(done, total, message):
        if done:
            raise Cancelled()

    with pytest.raises(Cancelled):
        run_chunks(_square, split(list(range(8)), 4), shared=1, workers=2, progress=stop)


def _slow(shared, chunk):
    import time

    time.sleep(shared)
    return chunk


def test_cancel_lands_while_a_chunk_still_runs():
    """A cancel is seen within a poll, not when the running chunks finish (seconds each in the
    robot stage): the workers are stopped then and there."""
    import time

    start = time.monotonic()

    def stop(done, total, message):
        if time.monotonic() - start > 0.3:
            raise Cancelled()

    with pytest.raises(Cancelled):
        run_chunks(_slow, [[0], [1], [2]], shared=30.0, workers=2, progress=stop)
    assert time.monotonic() - start < 10  # the chunks alone take 30 s


def test_processes_equal_inline(as1_geoms):
    _same(relations(as1_geoms, workers=1), relations(as1_geoms, workers=2))


def test_dask_local_cluster_equals_local_run(as1_geoms):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, protocol="tcp", dashboard_address=None
    ) as cluster:
        on_dask = relations(as1_geoms, scheduler=cluster.scheduler_address)
    _same(relations(as1_geoms, workers=1), on_dask)


def test_unreachable_scheduler_is_a_user_error():
    with pytest.raises(DspError, match="Dask scheduler"):
        run_chunks(_square, [[1]], shared=1, scheduler="tcp://127.0.0.1:9", connect_timeout=1)
