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
  first (it turns out);
* washer joint (washer w under the head of b, or under nut n): w leaves after b (or n), along
  the same axis.

Indices are positions in matrix order; `axis` is 0, 1, 2 (x, y, z), `out` the sign of the
direction the fastener's head points (+1, -1; 0 for a headless rod), `side` the sign of the
direction along the axis that the nut or washer leaves by.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

KINDS = ("nut", "hole", "washer")
FASTENER_TASKS = ("screw", "bolt")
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
    axis: int  # 0, 1, 2
    out: int  # +1 / -1: the head points along sign * e_axis; 0: no head (a rod)
    side: int  # +1 / -1: the nut or washer leaves along sign * e_axis
    captive: bool = False
    source: str = "detected"  # or "operator"
    under: int = -1  # for a washer: the part it sits under (the fastener or its nut)

    def as_dict(self) -> dict:
        return asdict(self)


def _coaxial(cf: np.ndarray, ct: np.ndarray, i: int, k: int) -> int:
    """The axis (0..2) about which part k turns in part i with every sideways move blocked, or
    -1. cf : (12, N, N) bool, ct : (N, N) bool."""
    if not ct[i, k]:
        return -1
    for a in range(3):
        side = [2 * b + s for b in range(3) if b != a for s in (0, 1)]
        tilt = [6 + 2 * b + s for b in range(3) if b != a for s in (0, 1)]
        if cf[6 + 2 * a, i, k] and cf[7 + 2 * a, i, k] and not cf[side + tilt, i, k].any():
            return a
    return -1


def head_side(vertices: np.ndarray, axis: int, settings: JointSettings) -> int:
    """+1 / -1: the end along `axis` where the part is wider (its head), 0 when neither is.

    vertices : (n, 3) float.
    """
    v = np.asarray(vertices, dtype=float)
    if len(v) == 0:
        return 0
    t = v[:, axis]
    lo, hi = t.min(), t.max()
    uv = [a for a in range(3) if a != axis]
    centre = (v[:, uv].min(axis=0) + v[:, uv].max(axis=0)) / 2
    r = np.linalg.norm(v[:, uv] - centre, axis=1)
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
) -> list[Joint]:
    """Threaded joints of an assembly from its CF/CT matrices, part shapes and labels.

    names, tasks : N strings; vertices : N arrays (n, 3) float (product frame); com : (N, 3)
    float; cf : (12, N, N) bool; ct : (N, N) bool, both indexed [j, i, k] (k relative to i).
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
            if a < 0 or (tasks[k] not in FASTENER_TASKS and not nut[i]):
                continue
            bores.setdefault(k, []).append((i, a))
    joints: list[Joint] = []
    for k, around in sorted(bores.items()):
        axis = max({a for _, a in around}, key=[a for _, a in around].count)
        around = [i for i, a in around if a == axis]
        out = head_side(vertices[k], axis, s)
        nuts = [i for i in around if nut[i]]
        for i in nuts:
            side = int(np.sign(com[i, axis] - com[k, axis])) or -out or 1
            joints.append(Joint("nut", k, i, axis, out, side))
        hosts = [i for i in around if not nut[i] and not washer[i]]
        if not nuts and hosts and out != 0 and tasks[k] in FASTENER_TASKS:
            # screwed into the part farthest from its head along the shank
            far = min(hosts, key=lambda i: out * (com[i, axis] - com[k, axis]))
            joints.append(Joint("hole", k, far, axis, out, out))
        for w in (i for i in around if washer[i]):
            # under the head (towards the head side) or under the nut the washer touches
            under_nut = [m for m in nuts if ct[w, m]]
            if under_nut:
                m = under_nut[0]
                side = int(np.sign(com[m, axis] - com[k, axis])) or 1
            else:
                m, side = k, out or 1
            joints.append(Joint("washer", k, w, axis, out, side, under=m))
    return joints


def _direction(axis: int, sign: int) -> int:
    """Index into DIRECTIONS (+x, -x, +y, -y, +z, -z) of sign * e_axis."""
    return 2 * axis + (0 if sign > 0 else 1)


def apply_joints(if_: np.ndarray, joints: list[Joint], manual: np.ndarray) -> np.ndarray:
    """(6, N, N) bool: IF with the joints' constraints (see the module text).

    if_ : (6, N, N) bool [j, i, k]; manual : (N,) bool, human steps.
    """
    out = np.asarray(if_, dtype=bool).copy()
    every = np.ones(6, dtype=bool)
    for jt in joints:
        f, o, a = jt.fastener, jt.other, jt.axis
        along = np.zeros(6, dtype=bool)
        along[_direction(a, jt.side)] = True
        head = np.zeros(6, dtype=bool)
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
        else:
            out[every, jt.under, o] = False  # the washer comes after the head or nut on it
            out[~along, f, o] = False
    return out


def held_by(joints: list[Joint], part: int, remaining, manual: np.ndarray) -> list[tuple]:
    """(nut or head part, kind) pairs that still hold `part` with `remaining` parts there.

    A bolt is held by a non-captive nut of its joint (unless its step is manual); a washer by
    the head or nut it sits under.
    """
    rest = {int(i) for i in remaining}
    out = []
    for jt in joints:
        if jt.kind == "nut" and jt.fastener == part and jt.other in rest:
            if not jt.captive and not manual[part]:
                out.append((jt.other, "nut"))
        elif jt.kind == "washer" and jt.other == part and jt.under in rest:
            out.append((jt.under, "washer"))
    return out


def joints_to_json(joints: list[Joint], ids, names: list[str]) -> list[dict]:
    """Joints as plain data with part ids and names (matrix indices replaced)."""
    out = []
    for jt in joints:
        d = jt.as_dict()
        d["direction"] = _name(jt.axis, jt.side)
        d["head"] = _name(jt.axis, jt.out) if jt.out else None
        for key in ("fastener", "other", "under"):
            k = d[key]
            d[key] = int(ids[k]) if k >= 0 else None
            d[f"{key}_name"] = names[k] if k >= 0 else None
        out.append(d)
    return out


def _name(axis: int, sign: int) -> str:
    return ("+" if sign > 0 else "-") + "xyz"[axis]


def joints_from_json(data: list[dict], ids) -> list[Joint]:
    """Inverse of `joints_to_json` for the parts still in `ids` (others dropped)."""
    pos = {int(i): k for k, i in enumerate(ids)}
    out = []
    for d in data:
        if d["fastener"] not in pos or d["other"] not in pos:
            continue
        under = pos.get(d.get("under"), -1) if d.get("under") is not None else -1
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
            )
        )
    return out
