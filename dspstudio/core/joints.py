"""Threaded joints (METHOD section 3): which fastener is held by which nut, screwed into which
part, or sits on which washer, and what that does to the removal directions.

A joint is found from geometry: a shank in a bore is a contact whose small moves (CF) leave the
part turning about one axis and sliding along it only, every sideways move and tilt blocked.
Labels say which side is which: the shank is a `screw` or `bolt` (or anything a `nut` sits
on, such as a threaded rod), the bore a `nut`, a part the screw is screwed into, or a part
named washer. Semantics, applied to IF before search and check (`apply_joints`):

* nut joint (bolt b, nut n): n leaves b only along the common axis towards b's tip; b cannot
  leave while n is there, unless n is captive (held in a pocket) or b's step is manual;
* hole joint (screw s into part p, when s has no nut): s leaves p only along its axis, head
  first (it turns out); p cannot leave while s is screwed into it (lifting a lid off its
  screws is the same relative motion, and the thread holds it);
* washer joint (washer w under the head of b, or under nut n): w leaves after b (or n), along
  the same axis.

Indices are positions in matrix order; `axis` is 0, 1, 2 (x, y, z of the product frame) or
3 (`OWN`: the fastener's own oblique axis, a unit vector per part in `axes`), `out` the sign of
the direction the fastener's head points (+1, -1; 0 for a headless rod), `side` the sign of the
direction along the axis that the nut or washer leaves by. IF may carry two more rows, 6 and 7:
each part moving along its own axis, + and - (`relations.axis_free`); a joint on an own axis
uses them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from dspstudio.core.tasks import THREADED_TASKS

KINDS = ("nut", "hole", "washer")
OWN = 3  # a joint's axis: the fastener's own (oblique) axis, IF rows 6 (+) and 7 (-)
WASHER_WORDS = ("washer", "shim")


@dataclass(frozen=True)
class JointSettings:
    """Tolerances of joint detection (stored with the relations).

    head_share : share of the fastener's length at each end compared for the head (the end of
                 larger radius)
    head_ratio : the head's radius must exceed the other end's by this factor, else no head
    """

    head_share: float = 0.15
    head_ratio: float = 1.2

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Joint:
    """One threaded joint between part `fastener` and part `other` (indices, matrix order)."""

    kind: str  # "nut", "hole" or "washer"
    fastener: int  # the shank: bolt, screw or rod (for a washer: the bolt it sits on)
    other: int  # the nut, the part screwed into, or the washer
    axis: int  # 0, 1, 2, or OWN (3): the fastener's own axis
    out: int  # +1 / -1: the head points along sign * e_axis; 0: no head (a rod)
    side: int  # +1 / -1: the nut or washer leaves along sign * e_axis
    captive: bool = False
    source: str = "detected"  # or "operator"
    under: int = -1  # for a washer: the part it sits under (the fastener or its nut)
    pocket: int = -1  # for a trapped nut: the part whose pocket holds it (`trap_nuts`)

    def as_dict(self) -> dict:
        return asdict(self)


def _coaxial(cf: np.ndarray, ct: np.ndarray, i: int, k: int) -> int:
    """The axis (0..2) about which part k turns in part i with every sideways move blocked, or
    -1. cf : (12, N, N) bool, ct : (N, N) bool."""
    if not ct[i, k]:
        return -1
    return coaxial_moves(cf[:, i, k])


def coaxial_moves(free: np.ndarray) -> int:
    """The axis (0..2) about which free moves (12,) bool (`MOVES`) let a part turn with every
    sideways move and tilt blocked, or -1."""
    for a in range(3):
        side = [2 * b + s for b in range(3) if b != a for s in (0, 1)]
        tilt = [6 + 2 * b + s for b in range(3) if b != a for s in (0, 1)]
        if free[6 + 2 * a] and free[7 + 2 * a] and not free[side + tilt].any():
            return a
    return -1


def _unit(axis: int, u: np.ndarray | None) -> np.ndarray:
    """The unit vector of a joint axis: e_axis, or u for the own axis."""
    return np.asarray(u, dtype=float) if axis == OWN else np.eye(3)[axis]


def head_side(vertices: np.ndarray, axis: int, settings: JointSettings,
              u: np.ndarray | None = None) -> int:
    """+1 / -1: the end along `axis` (or the unit vector u for `OWN`) where the part is wider
    (its head), 0 when neither is.

    vertices : (n, 3) float.
    """
    v = np.asarray(vertices, dtype=float)
    if len(v) == 0:
        return 0
    e = _unit(axis, u)
    t = v @ e
    lo, hi = t.min(), t.max()
    radial = v - np.outer(t, e)
    centre = (radial.min(axis=0) + radial.max(axis=0)) / 2
    r = np.linalg.norm(radial - centre, axis=1)
    cut = settings.head_share * (hi - lo)
    r_lo, r_hi = r[t <= lo + cut].max(), r[t >= hi - cut].max()
    if r_hi > settings.head_ratio * r_lo:
        return 1
    if r_lo > settings.head_ratio * r_hi:
        return -1
    return 0


def detect_joints(
    names: list[str],
    tasks: list[str],
    vertices: list[np.ndarray],
    com: np.ndarray,
    cf: np.ndarray,
    ct: np.ndarray,
    settings: JointSettings | None = None,
    axes: np.ndarray | None = None,
    own_moves: dict[int, dict[int, np.ndarray]] | None = None,
) -> list[Joint]:
    """Threaded joints of an assembly from its CF/CT matrices, part shapes and labels.

    names, tasks : N strings; vertices : N arrays (n, 3) float (product frame); com : (N, 3)
    float; cf : (12, N, N) bool; ct : (N, N) bool, both indexed [j, i, k] (k relative to i).
    axes : (N, 3) float, the own (oblique) axis of each part, 0 where none; own_moves : part k
    with an own axis -> {touching part i: its free moves (12,) bool in a frame whose z is that
    axis} (`relations.axis_moves`): a shank turning about z there forms an `OWN` joint.
    """
    s = settings or JointSettings()
    n = len(names)
    com = np.asarray(com, dtype=float).reshape(n, 3)
    cf = np.asarray(cf, dtype=bool)
    ct = np.asarray(ct, dtype=bool)
    nut = [t == "nut" for t in tasks]
    washer = [any(w in nm.lower() for w in WASHER_WORDS) for nm in names]
    # shank k in bore i: coaxial, and k is the fastener side of the pair
    bores: dict[int, list[tuple[int, int]]] = {}
    for k in range(n):
        if nut[k] or washer[k]:
            continue
        for i in range(n):
            if i == k:
                continue
            a = _coaxial(cf, ct, i, k)
            if a < 0 or (tasks[k] not in THREADED_TASKS and not nut[i]):
                continue
            bores.setdefault(k, []).append((i, a))
    for k, moves in sorted((own_moves or {}).items()):
        if nut[k] or washer[k] or k in bores:
            continue
        for i, free in sorted(moves.items()):
            if i != k and coaxial_moves(np.asarray(free, dtype=bool)) == 2:
                bores.setdefault(k, []).append((i, OWN))
    joints: list[Joint] = []
    for k, around in sorted(bores.items()):
        axis = max({a for _, a in around}, key=[a for _, a in around].count)
        around = [i for i, a in around if a == axis]
        u = _unit(axis, None if axes is None else axes[k])
        out = head_side(vertices[k], axis, s, u)
        t = com @ u  # positions along the joint's axis
        nuts = [i for i in around if nut[i]]
        for i in nuts:
            side = int(np.sign(t[i] - t[k])) or -out or 1
            joints.append(Joint("nut", k, i, axis, out, side))
        hosts = [i for i in around if not nut[i] and not washer[i]]
        if not nuts and hosts and out != 0 and tasks[k] in THREADED_TASKS:
            # screwed into the part farthest from its head along the shank
            far = min(hosts, key=lambda i: out * (t[i] - t[k]))
            joints.append(Joint("hole", k, far, axis, out, out))
        for w in (i for i in around if washer[i]):
            # under the head (towards the head side) or under the nut the washer touches
            under_nut = [m for m in nuts if ct[w, m]]
            if under_nut:
                m = under_nut[0]
                side = int(np.sign(t[m] - t[k])) or 1
            else:
                m, side = k, out or 1
            joints.append(Joint("washer", k, w, axis, out, side, under=m))
    return joints


def trap_nuts(joints: list[Joint], if_: np.ndarray, ct: np.ndarray) -> list[Joint]:
    """Nuts held in a pocket (a nut trap of a printed or cut part) made captive.

    A nut whose way off its fastener (along the axis, towards the tip) is blocked by a part it
    touches other than the fastener sits in that part's pocket: it cannot be turned, so the
    screw is turned out of it head first and leaves first, and the nut then leaves the pocket
    along whatever is free once the screw is out (an open side, the way it went in), or stays
    in its host when nothing is. Such a joint is returned captive, with its `pocket`; an
    operator's captive edit (`joints --not-captive`) wins over it (`apply_edits`).

    if_ : (J, N, N) bool [j, i, k], the swept IF without the joints; ct : (N, N) bool.
    """
    out = []
    for jt in joints:
        if jt.kind != "nut" or jt.captive or 2 * jt.axis + 1 >= len(if_):
            out.append(jt)
            continue
        leave = _direction(jt.axis, jt.side)
        pocket = [i for i in np.flatnonzero(ct[:, jt.other]).tolist()
                  if i not in (jt.fastener, jt.other) and not if_[leave, i, jt.other]]
        out.append(replace(jt, captive=True, pocket=pocket[0]) if pocket else jt)
    return out


def _direction(axis: int, sign: int) -> int:
    """Index into the IF rows (+x, -x, +y, -y, +z, -z, own axis +, own axis -) of sign * the
    axis."""
    return 2 * axis + (0 if sign > 0 else 1)


def apply_joints(if_: np.ndarray, joints: list[Joint], manual: np.ndarray) -> np.ndarray:
    """(J, N, N) bool: IF (6 rows, or 8 with the own axes) with the joints' constraints (see
    the module text).

    if_ : (J, N, N) bool [j, i, k]; manual : (N,) bool, human steps.
    """
    out = np.asarray(if_, dtype=bool).copy()
    rows = len(out)
    every = np.ones(rows, dtype=bool)
    for jt in joints:
        f, o, a = jt.fastener, jt.other, jt.axis
        if 2 * a + 1 >= rows:
            continue  # an own-axis joint without the own-axis rows: nothing to say
        along = np.zeros(rows, dtype=bool)
        along[_direction(a, jt.side)] = True
        head = np.zeros(rows, dtype=bool)
        if jt.out:
            head[_direction(a, jt.out)] = True
        else:
            head[[2 * a, 2 * a + 1]] = True
        if jt.kind == "nut":
            out[~along, f, o] = False  # the nut turns off along the axis, towards the tip
            if not jt.captive and not manual[f]:
                out[every, o, f] = False  # the bolt waits for its nut
            out[~head, o, f] = False
        elif jt.kind == "hole":
            out[~head, o, f] = False  # the screw turns out of its hole, head first
            out[every, f, o] = False  # the part screwed into waits for its screw
        else:
            out[every, jt.under, o] = False  # the washer comes after the head or nut on it
            out[~along, f, o] = False
    return out


def held_by(joints: list[Joint], part: int, remaining, manual: np.ndarray) -> list[tuple]:
    """(nut or head part, kind) pairs that still hold `part` with `remaining` parts there.

    A bolt is held by a non-captive nut of its joint (unless its step is manual); a washer by
    the head or nut it sits under; a part by a screw screwed into it.
    """
    rest = {int(i) for i in remaining}
    out = []
    for jt in joints:
        if jt.kind == "nut" and jt.fastener == part and jt.other in rest:
            if not jt.captive and not manual[part]:
                out.append((jt.other, "nut"))
        elif jt.kind == "washer" and jt.other == part and jt.under in rest:
            out.append((jt.under, "washer"))
        elif jt.kind == "hole" and jt.other == part and jt.fastener in rest:
            out.append((jt.fastener, "screw"))
    return out


def joints_to_json(joints: list[Joint], ids, names: list[str], axes=None) -> list[dict]:
    """Joints as plain data with part ids and names (matrix indices replaced); an own-axis
    joint also gives its axis as `vector` (product frame, from `axes` (N, 3))."""
    out = []
    for jt in joints:
        d = jt.as_dict()
        d["direction"] = _name(jt.axis, jt.side)
        d["head"] = _name(jt.axis, jt.out) if jt.out else None
        if jt.axis == OWN and axes is not None:
            d["vector"] = [float(x) for x in axes[jt.fastener]]
        for key in ("fastener", "other", "under", "pocket"):
            k = d[key]
            d[key] = int(ids[k]) if k >= 0 else None
            d[f"{key}_name"] = names[k] if k >= 0 else None
        out.append(d)
    return out


def _name(axis: int, sign: int) -> str:
    if axis == OWN:
        return "axis" + ("+" if sign > 0 else "-")
    return ("+" if sign > 0 else "-") + "xyz"[axis]


def joints_from_json(data: list[dict], ids) -> list[Joint]:
    """Inverse of `joints_to_json` for the parts still in `ids` (others dropped)."""
    pos = {int(i): k for k, i in enumerate(ids)}
    out = []
    for d in data:
        if d["fastener"] not in pos or d["other"] not in pos:
            continue
        under = pos.get(d.get("under"), -1) if d.get("under") is not None else -1
        pocket = pos.get(d.get("pocket"), -1) if d.get("pocket") is not None else -1
        out.append(
            Joint(
                d["kind"],
                pos[d["fastener"]],
                pos[d["other"]],
                int(d["axis"]),
                int(d["out"]),
                int(d["side"]),
                bool(d.get("captive", False)),
                d.get("source", "detected"),
                under,
                pocket,
            )
        )
    return out
