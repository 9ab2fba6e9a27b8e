"""A screw turns out through its thread; captive pairs are found from IF alone."""

from __future__ import annotations

import numpy as np
import trimesh

from dspstudio.core.captive import captive_pairs
from dspstudio.core.relations import RelationSettings, blocked_translation, part_geometry
from dspstudio.core.threads import thread_core, thread_free

MM = 1e-3


def _screw() -> trimesh.Trimesh:
    """An M2.2 thread-forming screw along z, head up: a modelled thread (teeth from r 0.85 to
    1.1 mm, 0.5 mm pitch) from z -10 to 0 mm, a head of r 1.9 mm from 0 to 2 mm."""
    profile = [(0.0, -10.0), (0.85, -10.0)]
    for z in np.arange(-10.0, 0.0, 0.5):
        profile += [(1.1, z + 0.25), (0.85, z + 0.5)]
    profile += [(1.9, 0.0), (1.9, 2.0), (0.0, 2.0)]
    return trimesh.creation.revolve(np.array(profile) * MM, sections=48)


def _plate_with_hole(radius: float, z0: float, z1: float) -> trimesh.Trimesh:
    """A 10 mm square plate from z0 to z1 with a round hole of `radius` on the z axis."""
    ring = trimesh.creation.annulus(r_min=radius, r_max=7 * MM, height=z1 - z0, sections=48)
    ring.apply_translation([0, 0, (z0 + z1) / 2])
    return ring


def _geoms(*meshes):
    s = RelationSettings()
    return [part_geometry(m.vertices, m.faces, s) for m in meshes], s


def test_thread_core_keeps_the_head_and_pulls_the_shank_in():
    m = _screw()
    core = thread_core(m.vertices, np.array([0.0, 0.0, 1.0]))
    r = np.linalg.norm(core[:, :2], axis=1)
    shank = core[:, 2] < -0.5 * MM
    assert np.isclose(r[shank].max(), 1.1 * MM * 0.75, rtol=0.01)  # the thread: a quarter of r
    assert np.isclose(r.max(), 1.9 * MM, rtol=0.01)  # the head is as wide as before


def test_a_screw_through_a_tight_clearance_hole_turns_out_but_a_cover_still_blocks():
    screw = _screw()
    switch = _plate_with_hole(1.0 * MM, -5.8 * MM, 0.0)  # 0.1 mm narrower than the thread
    cover = _plate_with_hole(0.0 + 0.5 * MM, 3 * MM, 5 * MM)  # over the head
    frame = _plate_with_hole(0.9 * MM, -10 * MM, -5.8 * MM)  # the part it taps into
    (g_screw, g_switch, g_cover, g_frame), s = _geoms(screw, switch, cover, frame)
    assert blocked_translation(g_screw, g_switch, 2, +1, s)[0]  # the plain sweep: blocked
    geoms = [g_screw, g_switch, g_cover, g_frame]
    meshes = [screw, switch, cover, frame]
    n = len(geoms)
    if_ = np.ones((6, n, n), dtype=bool)
    for i in range(1, n):
        if_[4, i, 0] = not blocked_translation(g_screw, geoms[i], 2, +1, s)[0]
    freed = thread_free(geoms, [m.vertices for m in meshes], [m.faces for m in meshes],
                        ["screw", "graspable", "plate", "graspable"], if_,
                        np.ones((2, n, n), dtype=bool), np.zeros((n, 3)), s)
    assert {tuple(int(x) for x in e) for e in freed} == {(4, 1, 0)}  # through the switch
    after = if_.copy()
    after[4, 1, 0] = True
    assert after[4, 3, 0]  # out of the frame it is screwed into (the overlap does not grow)
    assert not after[4, 2, 0]  # the cover over the head still blocks it
    # a part that is not a screw or bolt gets nothing from its "thread"
    none = thread_free(geoms, [m.vertices for m in meshes], [m.faces for m in meshes],
                       ["graspable"] * 4, if_, np.ones((2, n, n), dtype=bool),
                       np.zeros((n, 3)), s)
    assert len(none) == 0


def test_captive_pairs_are_the_pairs_blocked_both_ways_in_every_direction():
    n = 4
    if_ = np.ones((6, n, n), dtype=bool)
    if_[:, 1, 0] = False  # 0 cannot leave 1 in any direction ...
    if_[:, 0, 1] = False  # ... and so (by IF[-d, k, i] = IF[+d, i, k]) 1 cannot leave 0
    if_[:5, 3, 2] = False  # 2 leaves 3 along -z only
    if_[[0, 2, 3, 4, 5], 2, 3] = False
    axes = np.zeros((n, 3))
    assert captive_pairs(if_, np.zeros((2, n, n), dtype=bool), axes) == [(0, 1)]
    # an own axis along which 0 leaves 1 breaks the lock
    axes[0] = [0.6, 0.8, 0.0]
    if_axis = np.zeros((2, n, n), dtype=bool)
    if_axis[0, 1, 0] = True
    assert captive_pairs(if_, if_axis, axes) == []
