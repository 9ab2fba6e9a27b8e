"""Re-check exported trajectories densely: self, carried part, remaining parts, workcell, limits."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dspstudio.core.assembly import Part
from dspstudio.core.robot.collision import CollisionWorld
from dspstudio.core.robot.feasibility import build_worlds
from dspstudio.core.robot.planner import dense
from dspstudio.core.robot.settings import DEFAULT_SETTINGS, RobotSettings
from dspstudio.core.robot.workcell import Workcell


@dataclass
class Segment:
    """One exported trajectory and what it does.

    points, velocities, accelerations : (P, J) float (velocities / accelerations may be (0, J):
    derived from the positions then); times : (P,) float s
    kind  : "motion" (a part from home to the drop) or "tool change" (home to the rack and
            back, `from_tool` exchanged for `tool`)
    part  : the part's index in the scene (matrix order), None for a tool change; removed :
            indices of the parts taken out before it; phases : times of the grasp and of the
            withdrawal's end (a tool change: when the old tool is left and the new one taken)
    """

    name: str
    kind: str
    points: np.ndarray
    times: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    tool: str
    slot: int = 0
    part: int | None = None
    removed: set[int] = field(default_factory=set)
    phases: tuple[float, float] = (0.0, 0.0)
    contact: np.ndarray | None = None  # (4, 4) TCP in the product frame at the grasp
    opening: float = 0.0
    from_tool: str = ""  # a tool change: the tool left in the rack


TOOL_CHANGE = "tool change"


def limit_violations(seg: Segment, wc: Workcell,
                     s: RobotSettings = DEFAULT_SETTINGS) -> list[str]:  # fmt: skip
    """Position, velocity, acceleration and jerk limits of every sample and every interval:
    interval means (differences over time) are bounded by the limits of what they average."""
    out = []
    q, t = seg.points, seg.times
    tol = 1 + s.limit_tolerance
    if len(t) < 2:
        return out
    dt = np.diff(t)
    if np.any(dt <= 0):
        out.append(f"{seg.name}: time does not increase at sample {int(np.argmin(dt)) + 1}")
        return out
    v = seg.velocities if len(seg.velocities) == len(t) else np.gradient(q, t, axis=0)
    a = seg.accelerations if len(seg.accelerations) == len(t) else np.gradient(v, t, axis=0)
    arm = wc.arm
    checks = [
        ("position", q, arm.lower, arm.upper),
        ("velocity", v, -wc.vmax * tol, wc.vmax * tol),
        ("velocity", np.diff(q, axis=0) / dt[:, None], -wc.vmax * tol, wc.vmax * tol),
        ("acceleration", a, -wc.amax * tol, wc.amax * tol),
        ("acceleration", np.diff(v, axis=0) / dt[:, None], -wc.amax * tol, wc.amax * tol),
        ("jerk", np.diff(a, axis=0) / dt[:, None], -wc.jmax * tol, wc.jmax * tol),
    ]
    for what, x, lo, hi in checks:
        if what == "position":
            lo, hi = lo - 1e-9, hi + 1e-9
        bad = (x < lo) | (x > hi)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            lim = hi[j] if x[i, j] > hi[j] else lo[j]
            out.append(f"{seg.name}: {arm.joint_names[j]} {what} {x[i, j]:.4g} beyond the limit "
                       f"{lim:.4g} at {t[min(i, len(t) - 1)]:.3f} s")  # fmt: skip
    return out


def verify(segments: list[Segment], wc: Workcell, parts: list[Part],
           s: RobotSettings = DEFAULT_SETTINGS) -> list[str]:  # fmt: skip
    """One line per violation (first per segment and kind), empty when every segment is clear.

    parts : the product's parts in matrix order (product frame), placed per slot as `simulate`
            places them
    """
    worlds = build_worlds(wc, parts) if parts else []
    names = [p.name for p in parts]
    out = []
    for seg in segments:
        out += limit_violations(seg, wc, s)
        used = [seg.tool] + ([seg.from_tool] if seg.kind == TOOL_CHANGE else [])
        unknown = [t for t in used if t and t not in wc.tools]
        for t in unknown:
            out.append(f"{seg.name}: tool {t!r} is not in the workcell's library")
        if unknown or not seg.tool or not worlds:
            continue
        out += verify_states(seg, wc, worlds[min(seg.slot, len(worlds) - 1)], s, names)
    return out


def verify_states(seg: Segment, wc: Workcell, w: CollisionWorld,
                  s: RobotSettings = DEFAULT_SETTINGS,
                  names: list[str] | None = None) -> list[str]:  # fmt: skip
    """Collisions of one segment in one collision world (its slot), densely: self, carried part,
    remaining parts, workcell. One line per violation, first per kind.

    A tool change carries its `from_tool` until phases[0], no tool until phases[1], then its
    `tool`; a motion carries its tool (opened to `opening`) and, from the grasp, its part.
    names : the parts' names in matrix order, for the lines (default: their indices)
    """
    from dspstudio.core.robot.collision import _tf

    def name(i: int) -> str:
        return names[i] if names is not None else str(i)

    out = []
    change = seg.kind == TOOL_CHANGE
    tool = wc.tools[seg.tool]
    if change:
        mounted = [(-np.inf, wc.tools[seg.from_tool]), (seg.phases[0], None),
                   (seg.phases[1], tool)]  # fmt: skip
        longest = max((wc.tools[seg.from_tool], tool), key=lambda x: x.tcp_length)
        Q, T = dense(seg.points, seg.times, wc, wc.flange_to_tcp(longest), s)
    else:
        mounted = [(-np.inf, tool)]
        Q, T = dense(seg.points, seg.times, wc, wc.flange_to_tcp(tool), s)
    now = 0
    opening = seg.opening if tool.is_gripper and seg.opening > 0 and not change else None
    w.set_tool(mounted[0][1], opening)
    skip = set(seg.removed) | ({seg.part} if seg.part is not None else set())
    stay = w._parts_without(skip)
    grasp, withdrawn = seg.phases
    carrying = not change and seg.part is not None and seg.contact is not None
    touching: set[int] = set()
    seen: set[str] = set()
    attached = False
    F = wc.arm.link_frames(Q)
    for q, t, frames in zip(Q, T, F, strict=True):
        while now + 1 < len(mounted) and t >= mounted[now + 1][0] - 1e-9:
            now += 1
            w.set_tool(mounted[now][1])
        if carrying and not attached and t >= grasp - 1e-9:
            w.set_carried(seg.part, seg.contact)
            w.place(q, frames)
            touching = w.carried_hits(w.carried) - skip
            attached = True
            # the arm and tool alone against the parts, the carried part on its own below
            carried = w.carried
            w.set_carried(None)
        tcp = w.place(q, frames)
        found = []
        if w._any(w.fixed_mgr):
            found.append("touches the workcell")
        what = w.self_collides()
        if what:
            found.append(f"{what} touches the arm (self-collision)")
        if w._any(stay):
            hit = sorted(w._which() - skip)
            found.append("arm or tool touches remaining part(s) "
                         + ", ".join(name(i) for i in hit))  # fmt: skip
        if attached:
            carried.setTransform(_tf(tcp @ w.carried_T))
            hits = w.carried_hits(carried) - skip
            if t <= withdrawn + 1e-9:
                hits -= touching  # the straight withdrawal along a free direction
            if hits:
                found.append("carried part touches remaining part(s) "
                             + ", ".join(name(i) for i in sorted(hits)))  # fmt: skip
            if w._fixed_hit(carried):
                found.append("carried part touches the workcell")
            if w.carried_self_hit(carried):
                found.append("carried part touches the arm")
        for f in found:
            key = f.split(" touches")[0] + f.split("touches")[1][:12]
            if key not in seen:
                seen.add(key)
                out.append(f"{seg.name} at {t:.3f} s: {f}")
    if attached:
        w.set_carried(None)
    return out
