"""Threaded joints of a stored product: detected with the relations, edited by the operator.

Detected joints live in the relations result (meta "joints", array "joints"). The operator's
edits (add, remove, captive) are kept by part name in their own result kind, "joint_edits",
so they survive `analyze` and re-imports that keep the names; every analysis and every edit
re-applies them to the detected joints.
"""

from __future__ import annotations

import numpy as np

from dspstudio.advice import Action, say
from dspstudio.core.joints import (
    KINDS,
    OWN,
    Joint,
    JointSettings,
    head_side,
    joints_from_json,
    joints_to_json,
)
from dspstudio.errors import DspError
from dspstudio.pipeline.readers import load_relations
from dspstudio.store import Store

EDITS_KIND = "joint_edits"
OPS = ("add", "remove", "captive", "not-captive")


def joint_edits(store: Store) -> list[dict]:
    """The operator's joint edits, oldest first: {"op", "fastener", "other"} by part name."""
    res = store.load_result(EDITS_KIND)
    return list(res.meta.get("edits", [])) if res is not None else []


def apply_edits(
    joints: list[Joint],
    edits: list[dict],
    names: list[str],
    vertices: list[np.ndarray],
    com: np.ndarray,
    settings: JointSettings,
    axes: np.ndarray | None = None,
) -> list[Joint]:
    """Detected joints with the operator's edits applied in order (edits naming parts that are
    gone are skipped). An added joint runs along the fastener's own axis where `axes` (N, 3)
    gives it one (and the nut too, so IF has its rows along it), else along its longest
    extent."""
    index = {n: k for k, n in enumerate(names)}
    out = list(joints)
    for e in edits:
        f, o = index.get(e.get("fastener")), index.get(e.get("other"))
        if e["op"] == "add" and f is not None and o is not None:
            out = [j for j in out if not (j.fastener == f and j.other == o)]
            ext = vertices[f].max(axis=0) - vertices[f].min(axis=0)
            axis = int(np.argmax(ext))
            u = np.eye(3)[axis]
            if axes is not None and np.any(axes[f]) and np.any(axes[o]):
                axis, u = OWN, np.asarray(axes[f], dtype=float)
            head = head_side(vertices[f], axis, settings, u)
            side = int(np.sign((com[o] - com[f]) @ u)) or -head or 1
            out.append(Joint("nut", f, o, axis, head, side, source="operator"))
        elif e["op"] == "remove" and f is not None and o is not None:
            out = [j for j in out if not (j.fastener == f and j.other == o)]
        elif e["op"] in ("captive", "not-captive") and o is not None:
            flag = e["op"] == "captive"
            out = [
                Joint(**{**j.as_dict(), "captive": flag, "source": "operator"})
                if j.kind == "nut" and j.other == o
                else j
                for j in out
            ]
    return out


def joints_arrays(joints: list[Joint], ids: np.ndarray) -> np.ndarray:
    """(J, 7) int64: kind index, fastener id, other id, axis, out, side, captive."""
    rows = [
        [KINDS.index(j.kind), ids[j.fastener], ids[j.other], j.axis, j.out, j.side, j.captive]
        for j in joints
    ]
    return np.array(rows, dtype=np.int64).reshape(-1, 7)


def list_joints(store: Store) -> list[dict]:
    """The product's joints as plain data (ids and names), from the stored relations."""
    return load_relations(store, allow_stale=True).joints


def edit_joint(store: Store, op: str, fastener: str | None, other: str) -> list[dict]:
    """Record an operator edit and re-apply the edits to the stored relations' joints.

    op : "add" / "remove" (fastener and other: part ids or names), "captive" / "not-captive"
    (other: the nut). Returns the joints after the edit.
    """
    if op not in OPS:
        raise DspError(f"unknown joint edit {op!r}; use one of {', '.join(OPS)}")
    res = load_relations(store, allow_stale=True)
    names, ids = res.names, res.parts
    f = _part_name(store, fastener, names, ids) if fastener is not None else None
    o = _part_name(store, other, names, ids)
    if op in ("add", "remove") and f == o:
        raise DspError("a joint needs two different parts")
    if op in ("captive", "not-captive") and not any(
        j["kind"] == "nut" and j["other_name"] == o for j in res.joints
    ):
        raise DspError(
            say(f"{o} is the nut of no joint; list joints ",
                Action("joints", store.name, verb="with"))
        )
    if op == "remove" and not any(
        j["fastener_name"] == f and j["other_name"] == o for j in res.joints
    ):
        raise DspError(say(f"no joint between {f} and {o}; list them ",
                           Action("joints", store.name, verb="with")))
    edits = [*joint_edits(store), {"op": op, "fastener": f, "other": o}]
    store.save_result(EDITS_KIND, {}, {"edits": edits}, "")
    # re-apply every edit to the detected joints of the stored analysis
    assembly = store.load_assembly()
    by_id = {p.id: p for p in assembly.parts}
    parts = [by_id[int(i)] for i in ids]
    frame = res.frame  # the analysis' frame
    verts = [p.vertices @ frame.T for p in parts]
    table = {r["id"]: r for r in store.part_table()}
    com = np.array([table[p.id]["com"] for p in parts], dtype=float).reshape(-1, 3) @ frame.T
    axes = res.axes
    base = joints_from_json(res.detected_joints, ids)
    joints = apply_edits(base, edits, names, verts, com, JointSettings(), axes)
    saved = res.save_with(store, arrays={"joints": joints_arrays(joints, ids)},
                          meta={"joints": joints_to_json(joints, ids, names, axes)})
    return saved.joints


def _part_name(store: Store, ref: str, names: list[str], ids: np.ndarray) -> str:
    """The name of the analysed part that `ref` (an id or a name) names."""
    if ref in names:
        return ref
    if ref.isdigit() and int(ref) in ids.tolist():
        return names[ids.tolist().index(int(ref))]
    raise DspError(say(f"no analysed part {ref!r}; list parts ",
                       Action("parts", store.name, verb="with")))
