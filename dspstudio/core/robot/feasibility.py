"""Robot motions per part (contact, slot, trajectory) and the motion-feasibility matrices MF."""

from __future__ import annotations

import time
import uuid
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from dspstudio.core.assembly import Labels, Part
from dspstudio.core.relations import DIRECTION_VECTORS
from dspstudio.core.robot.collision import CollisionWorld
from dspstudio.core.robot.contacts import tool_contacts
from dspstudio.core.robot.ik import BatchIK
from dspstudio.core.robot.planner import (
    dense,
    merge_collinear,
    rrt_connect,
    time_parameterise,
)
from dspstudio.core.robot.settings import DEFAULT_SETTINGS, RobotSettings
from dspstudio.core.robot.tools import HUMAN, assign_tool
from dspstudio.core.robot.workcell import Workcell, load_workcell
from dspstudio.core.tasks import FIXING_TASKS
from dspstudio.progress import Progress, null_progress


@dataclass
class Motion:
    """One robot motion of one part.

    contact : (4, 4) float TCP pose in the product frame
    mf      : (N,) uint8, 1 where arm, tool and (from grasp to drop) the carried part along the
              whole trajectory miss part i
    points, velocities, accelerations : (P, J) float; times : (P,) float seconds
    phases  : (2,) float, times of the grasp and of the withdrawal's end
    """

    part: int
    slot: int
    contact: np.ndarray
    direction: int
    mf: np.ndarray
    points: np.ndarray
    times: np.ndarray
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None
    phases: np.ndarray = field(default_factory=lambda: np.zeros(2))
    opening: float = 0.0  # gripper opening, m (0 for other tools)

    @property
    def duration(self) -> float:
        return float(self.times[-1])


@dataclass
class PartResult:
    """The motions of one part, and why it has none when it has none."""

    part: int
    tool: str  # the decided tool (`assign_tool`)
    motions: list[Motion] = field(default_factory=list)
    reason: str = ""
    used: str = ""  # the tool of the motions: the decided one, or the fallback that found some
    contacts: int = 0  # candidate contacts sampled
    kept: int = 0  # contacts left after the own-part collision check
    reachable: int = 0  # (slot, contact, direction) candidates with every IK solved, clear
    plan_times: list[float] = field(default_factory=list)  # seconds per RRT-Connect query
    # why trajectories of reachable candidates failed: {"planner": n, "arm": n, "carried": n}
    failures: Counter = field(default_factory=Counter)


def free_directions(IF: np.ndarray | None, k: int, allowed: np.ndarray,
                    root: int | None = None) -> list[int]:  # fmt: skip
    """Directions to withdraw part k along, best first: the most parts cleared, +z on ties.

    IF : (6, N, N) uint8 with IF[j, i, k] = 1 when k clears i along d_j, or None (then +-z)
    allowed : (6,) bool, directions that do not point into the table in some slot
    root : the root part, which is always there: a direction it blocks ranks last
    """
    if IF is None:
        return [j for j in (4, 5) if allowed[j]]
    N = IF.shape[1]
    others = np.arange(N) != k
    score = IF[:, others, k].sum(axis=1).astype(float) if N > 1 else np.zeros(6)
    if root is not None and root != k:
        score = score + N * IF[:, root, k]
    score = np.where(allowed, score, -1.0) + 0.1 * (np.arange(6) == 4)
    best = score.max()
    return [int(j) for j in np.argsort(-score) if score[j] >= best - 0.5 and allowed[j]][:2]


def quat_wxyz(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (4,) w x y z of a rotation matrix (3, 3)."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return np.array([w, x, y, z])


def simulate_part(
    k: int,
    parts: list[Part],
    IF: np.ndarray | None,
    wc: Workcell,
    worlds: list[CollisionWorld],
    ik: BatchIK,
    rng: np.random.Generator,
    s: RobotSettings = DEFAULT_SETTINGS,
    root: int | None = None,
    out: int | None = None,
) -> PartResult:
    """Contacts, IK over contacts x slots x seeds, RRT-Connect trajectories and MF rows of part k.

    out : the direction (index into the six) a threaded fastener turns out along, from its
          joint (`analyze`): a driver or socket sits on its axis there and withdraws along it.

    Four phases, each its own function: the tool's contacts free of the part itself
    (`free_contacts`), the joint solutions of every (slot, contact) at the contact, before it,
    after each free withdrawal and at the drop (`solve_poses`), the candidates ranked by what
    they touch and how far the arm travels (`rank_candidates`), and the trajectories planned,
    checked and timed for the best of them (`plan_motions`).

    parts  : the non-ignored parts in matrix order; vertices in the product frame
    worlds : one CollisionWorld per slot of `wc` with the whole product placed in it
    """
    part = parts[k]
    choice = assign_tool(part, wc.tools, s)
    res = PartResult(k, choice.tool)
    if choice.tool == HUMAN:
        return res
    tried = []
    for name in [choice.tool, *fallback_tools(part, choice.tool, wc, s)]:
        one = PartResult(k, choice.tool)
        _simulate_with(one, wc.tools[name], k, parts, IF, wc, worlds, ik, rng, s, root, out)
        res.plan_times += one.plan_times
        if name == choice.tool:  # the decided tool's counts are what `tools -p` shows
            res.contacts, res.kept, res.reachable, res.failures = (
                one.contacts, one.kept, one.reachable, one.failures)
        if one.motions:
            res.motions, res.used = one.motions, name
            res.reason = "" if not tried else (
                "; ".join(tried) + f"; {name} ({wc.tools[name].description}) takes it instead")
            return res
        tried.append(f"{name}: {one.reason}")
    res.reason = "; ".join(tried)
    return res


def fallback_tools(part: Part, tool: str, wc: Workcell, s: RobotSettings) -> list[str]:
    """Other robot tools to try, best first, when `tool` finds no motion for the part: for a
    part on the cup the grippers whose stroke takes its narrowest side, for a gripped part the
    cup and the other grippers; at most `s.fallback_tools`. A threaded fastener has none: it
    must be turned out, which a gripper pulling it does not do (a human does it instead)."""
    from dspstudio.core.robot.tools import oriented_box

    fastener = part.labels.task in FIXING_TASKS
    if s.fallback_tools <= 0 or (fastener and not wc.tools[tool].is_gripper):
        return []
    _, ext, _ = oriented_box(part.vertices)
    grippers = [n for n in ("E2", "E3", "E1") if n in wc.tools and n != tool
                and float(ext[0]) + s.grip_clearance <= wc.tools[n].stroke]  # fmt: skip
    if wc.tools[tool].is_gripper:
        order = (["E7"] if "E7" in wc.tools and not fastener else []) + grippers
    else:
        order = grippers
    return order[: s.fallback_tools]


def _simulate_with(res: PartResult, tool, k: int, parts: list[Part], IF: np.ndarray | None,
                   wc: Workcell, worlds: list[CollisionWorld], ik: BatchIK,
                   rng: np.random.Generator, s: RobotSettings, root: int | None,
                   out: int | None = None) -> None:
    """The four phases of `simulate_part` with one tool, into `res` (motions or a reason)."""
    part = parts[k]
    out = out if not tool.is_gripper else None  # a driver turns it out along its joint's axis
    cands = free_contacts(res, part, k, tool, worlds[0], rng, s, out)
    if len(cands) == 0:
        res.reason = (f"no contact of {tool.name} on it is free of the part itself"
                      if res.contacts else f"no contact of {tool.name} fits it")
        return
    sol = solve_poses(k, cands, IF, wc, worlds, ik, rng, tool, s, root, out)
    if not sol.drop_ok:
        res.reason = "the drop area is out of reach of the arm with this tool"
        return
    ranked = rank_candidates(k, sol, wc, worlds, tool, root, s)
    res.reachable = len(ranked)
    if not ranked:
        solved = np.zeros(len(sol.ok), dtype=bool)
        for _, _, okw, _ in sol.withdrawals:
            solved |= okw
        why = ("the arm's joint limits reach none" if not solved.any() else
               f"inverse kinematics solved {int(solved.sum())}, each with the arm or tool "
               "against the workcell or itself")  # fmt: skip
        res.reason = (
            f"no contact of {tool.name} is reachable collision-free in any slot "
            f"({sol.C} contacts x {len(worlds)} slots tried: {why})"
        )
        return
    res.motions = plan_motions(res, k, parts, sol, ranked, wc, worlds, ik, tool, s, root)
    if not res.motions:
        f = res.failures
        what = [f"{n} found no path (RRT-Connect)" if w == "planner" else
                f"{n} with the arm or tool against the workcell or itself" if w == "arm" else
                f"{n} with the carried part against the workcell or the arm"
                for w, n in f.items() if n]  # fmt: skip
        res.reason = ("no collision-free trajectory was found for any reachable contact ("
                      f"{len(ranked)} reachable; {', '.join(what) or 'none tried'})")


def free_contacts(res: PartResult, part: Part, k: int, tool, world: CollisionWorld,
                  rng: np.random.Generator, s: RobotSettings,
                  out: int | None = None):  # fmt: skip
    """The tool's candidate contacts on part k that do not cut into the part itself (counted in
    `res`); `out` as for `simulate_part`."""
    cands = tool_contacts(part, tool, rng, s, None if out is None else DIRECTION_VECTORS[out])
    res.contacts = len(cands)
    keep = np.zeros(len(cands), bool)
    for c in range(len(cands)):
        world.set_tool(tool, cands.opening[c] if tool.is_gripper else None)
        keep[c] = not world.tool_hits_part(cands.T[c], k, engaging=False)
    cands = cands.subset(keep)
    res.kept = len(cands)
    return cands


@dataclass
class Poses:
    """The joint solutions of part k's contacts in every slot (rows b = slot * C + contact).

    contact_w, pre_w : (S, C, 4, 4) TCP world poses at and before the contact; q_c, q_p with
    ok (both solved) : at them; withdrawals : (direction j, q (S*C, J), ok, TCP poses at the
    withdrawal's end) per free direction; q_drop : the joint vector at the drop
    """

    cands: object
    C: int
    ft_inv: np.ndarray
    contact_w: np.ndarray
    pre_w: np.ndarray
    q_c: np.ndarray
    q_p: np.ndarray
    ok: np.ndarray
    withdrawals: list
    q_drop: np.ndarray
    drop_ok: bool


def solve_poses(k: int, cands, IF: np.ndarray | None, wc: Workcell,
                worlds: list[CollisionWorld], ik: BatchIK, rng: np.random.Generator, tool,
                s: RobotSettings, root: int | None, out: int | None = None) -> Poses:  # fmt: skip
    """IK of every (slot, contact): at the contact, backed off before it, at the end of each free
    withdrawal (never into the table; along `out` alone, a fastener's way out, where given),
    and the drop pose over the bin."""
    C = len(cands)
    ft = wc.flange_to_tcp(tool)
    ft_inv = np.linalg.inv(ft)
    # every (slot, contact) as TCP world poses: contact, pre-contact (backed off along -z)
    poses = np.stack([w.pose for w in worlds])  # (S, 4, 4)
    contact_w = poses[:, None] @ cands.T[None]  # (S, C, 4, 4)
    back = np.eye(4)
    back[2, 3] = -s.pre_contact
    pre_w = contact_w @ back
    seeds = ik.seeds(rng, s.ik_seeds, wc.home)
    q_c, ok_c = ik.solve((contact_w @ ft_inv).reshape(-1, 4, 4), seeds, wc.home)

    def from_contact(world_tcp: np.ndarray, mask: np.ndarray):
        """IK of poses near the contacts, seeded by the contact solution, where mask holds."""
        q = np.zeros_like(q_c)
        ok = np.zeros(len(q_c), bool)
        if mask.any():
            flat = (world_tcp @ ft_inv).reshape(-1, 4, 4)
            q[mask], ok[mask] = ik.solve(flat[mask], q_c[mask][:, None], wc.home)
        return q, ok

    # pre-contact and withdrawal start from the contact solution (one seed per target)
    q_p, ok_p = from_contact(pre_w, ok_c)
    ok = ok_c & ok_p
    # withdrawal directions per slot: never into the table
    world_z = np.einsum("sij,dj->sdi", poses[:, :3, :3], DIRECTION_VECTORS)[..., 2]  # (S, 6)
    allowed = world_z > -0.5
    dirs = ([out] if out is not None and allowed[:, out].any()
            else free_directions(IF, k, allowed.any(axis=0), root))  # fmt: skip
    wd = []
    for j in dirs:
        R = poses[:, :3, :3]  # (S, 3, 3)
        out_w = contact_w.copy()
        length = withdraw_length(worlds[0], k, j, s, IF)
        out_w[..., :3, 3] += (R @ DIRECTION_VECTORS[j] * length)[:, None, :]
        slot_ok = np.repeat(allowed[:, j], C)
        q_w, ok_w = from_contact(out_w, ok & slot_ok)
        wd.append((j, q_w, ok_w & ok & slot_ok, out_w))
    # the drop pose: TCP over the drop bin pointing down, from the home seed
    drop = np.eye(4)
    drop[:3, :3] = np.diag([1.0, -1.0, -1.0])
    drop[:3, 3] = wc.drop_tcp
    q_d, ok_d = ik.solve((drop @ ft_inv)[None], ik.seeds(rng, s.ik_seeds, wc.home), wc.home)
    return Poses(cands, C, ft_inv, contact_w, pre_w, q_c, q_p, ok, wd, q_d[0], bool(ok_d[0]))


def withdraw_length(world: CollisionWorld, k: int, j: int,
                    s: RobotSettings = DEFAULT_SETTINGS,
                    IF: np.ndarray | None = None) -> float:  # fmt: skip
    """The straight withdrawal of part k along direction j, m: `s.withdraw`, or, where the part
    slides farther than that along the parts that hold it (a rod in its holes, a pin in its
    bore), until it has left them and `s.withdraw_clear` more, at most `s.withdraw_max`. Only
    then does the transfer to the drop begin, which may move it sideways.

    With IF (see free_directions), a touching part holds k along d_j when it stays there as k
    moves along d_j (IF[j, i, k]: a part in the way is gone before this motion) and blocks k
    both ways along one of the two axes across d_j: a base k rests on does not (k leaves it
    upwards), a hole's walls do. Without IF, every touching part."""
    held = None
    if IF is not None:
        across = [a for a in range(3) if a != j // 2]
        held = {
            i for i in range(IF.shape[1])
            if i != k and IF[j, i, k] and any(not IF[2 * a, i, k] and not IF[2 * a + 1, i, k]
                                              for a in across)
        }  # fmt: skip
    slide = world.slide_length(k, DIRECTION_VECTORS[j], held)
    return max(s.withdraw, min(slide + s.withdraw_clear, s.withdraw_max)) if slide else s.withdraw


def rank_candidates(k: int, sol: Poses, wc: Workcell, worlds: list[CollisionWorld], tool,
                    root: int | None,
                    s: RobotSettings = DEFAULT_SETTINGS) -> list[tuple]:  # fmt: skip
    """Candidates (slot, contact, direction) with every IK solved and arm and tool clear of the
    workcell at the contact and before it, ranked by the parts they touch there and the tool
    meets along the straight withdrawal (the root first: it stays to the end), then by joint
    travel."""
    ranked = []
    cands, C = sol.cands, sol.C
    lines: dict[tuple[int, int], set[int]] = {}  # (contact, direction): parts the tool meets
    R0 = worlds[0].pose[:3, :3]  # product frame to world, slot 0
    for j, q_w, okw, out_w in sol.withdrawals:
        for b in np.flatnonzero(okw):
            si, c = divmod(int(b), C)
            w = worlds[si]
            w.set_tool(tool, cands.opening[c] if tool.is_gripper else None)
            if not (w.valid(sol.q_c[b], check_parts=False)
                    and w.valid(sol.q_p[b], check_parts=False)):
                continue
            if (c, j) not in lines:  # the same in every slot: in the product frame
                shift = R0.T @ (out_w[0, c, :3, 3] - sol.contact_w[0, c, :3, 3])
                opening = cands.opening[c] if tool.is_gripper else None
                lines[c, j] = withdrawal_tool_hits(worlds[0], cands.T[c], shift, tool, opening,
                                                   s.withdraw_probe)  # fmt: skip
            touched = (w.part_hits(sol.q_p[b]) | w.part_hits(sol.q_c[b]) | lines[c, j]) - {k}
            # a motion that meets the root can never run: the root stays to the end
            hits = (root in touched, len(touched))
            travel = np.abs(sol.q_p[b] - wc.home).sum() + np.abs(sol.q_drop - q_w[b]).sum()
            ranked.append((hits, travel, si, c, j, b, q_w))
    ranked.sort(key=lambda r: (r[0], r[1]))
    return ranked


def withdrawal_tool_hits(world: CollisionWorld, tcp: np.ndarray, shift: np.ndarray, tool,
                         opening: float | None, step: float) -> set[int]:  # fmt: skip
    """The parts that the tool alone (no arm, grippers open to `opening`) meets as its TCP moves
    straight from `tcp` (4, 4) by `shift` (3,), both in the product frame, in steps of `step` m:
    a grasp behind a part that the withdrawn part slides through drives the fingers into it."""
    n = max(1, int(np.ceil(np.linalg.norm(shift) / step)))
    T = np.repeat(tcp[None], n, axis=0)
    T[:, :3, 3] += np.linspace(0, 1, n + 1)[1:, None] * shift
    world.set_tool(tool, opening)
    return world.tool_line_hits(T)


def plan_motions(res: PartResult, k: int, parts: list[Part], sol: Poses, ranked: list[tuple],
                 wc: Workcell, worlds: list[CollisionWorld], ik: BatchIK, tool,
                 s: RobotSettings, root: int | None) -> list[Motion]:  # fmt: skip
    """For the ranked candidates, best first: RRT-Connect from home to before the contact and
    from the withdrawal's end to the drop, the straight approach and withdrawal, collision and
    MF checks along all of it, and jerk-limited timing; at most `max_motions_per_part` motions
    (one per contact and slot), the fullest MF rows first."""
    cands = sol.cands
    outs = {j: out_w for j, _, _, out_w in sol.withdrawals}
    best: dict[tuple[int, int], Motion] = {}
    stuck: list[Motion] = []  # motions that meet the root: kept only when nothing else exists
    tries = 0
    for _hits, _travel, si, c, j, b, q_w in ranked:
        if len(best) >= s.max_motions_per_part or tries >= s.max_tries_per_part:
            break
        tries += 1
        w = worlds[si]
        w.set_tool(tool, cands.opening[c] if tool.is_gripper else None)
        lo, hi = wc.arm.lower, wc.arm.upper

        def v_all(q, w=w):
            return w.valid(q, skip_parts={k})

        def v_cell(q, w=w):
            return w.valid(q, check_parts=False)

        # each query seeded by its identity: the same motion whichever process plans it, after
        # whatever it planned before
        key = (k, si, c, j)
        t0 = time.perf_counter()
        p1 = rrt_connect(v_all, wc.home, sol.q_p[b], lo, hi, s, (*key, 1, 0))
        if p1 is None:
            p1 = rrt_connect(v_cell, wc.home, sol.q_p[b], lo, hi, s, (*key, 1, 1))
        res.plan_times.append(time.perf_counter() - t0)
        if p1 is None:
            res.failures["planner"] += 1
            continue
        tcp_part = cands.T[c]
        w.set_carried(k, tcp_part)
        t0 = time.perf_counter()
        p4 = rrt_connect(v_all, q_w[b], sol.q_drop, lo, hi, s, (*key, 4, 0))
        if p4 is None:
            p4 = rrt_connect(v_cell, q_w[b], sol.q_drop, lo, hi, s, (*key, 4, 1))
        res.plan_times.append(time.perf_counter() - t0)
        w.set_carried(None)
        if p4 is None:
            res.failures["planner"] += 1
            continue
        approach = cartesian_line(ik, sol.pre_w[si, c], sol.contact_w[si, c], sol.q_p[b],
                                  sol.q_c[b], sol.ft_inv, s)
        out = cartesian_line(ik, sol.contact_w[si, c], outs[j][si, c], sol.q_c[b], q_w[b],
                             sol.ft_inv, s)
        # three pieces, each timed on its own so the grasp and the withdrawal's end are waypoints
        pieces = [merge_collinear(np.concatenate([p1, approach[1:]]), s.merge_tolerance),
                  merge_collinear(out, s.merge_tolerance), merge_collinear(p4, s.merge_tolerance)]
        times, points, vel, acc, phases = timed(pieces, wc, s)
        # the states `verify` checks, piece by piece: what is found here is what it finds
        cut = [0, *(int(np.argmin(np.abs(times - p))) for p in phases), len(times) - 1]
        tcp = wc.flange_to_tcp(tool)
        sweeps = [dense(points[a : b + 1], times[a : b + 1], wc, tcp, s)[0]
                  for a, b in zip(cut[:-1], cut[1:], strict=True)]  # fmt: skip
        # arm, tool and (from the grasp) the carried part must miss themselves and the workcell
        # all along (the planner checked more coarsely, the straight lines were not planned);
        # the parts they touch are what the motion needs gone
        hits = w.path_hits(sweeps[0], skip={k}, cell=True)
        if hits is None:
            res.failures["arm"] += 1
            continue
        w.set_carried(k, tcp_part)
        # the parts the carried part rests against at the grasp: its straight withdrawal along
        # a direction the interference analysis found free is what clears them, not a sweep
        w.place(sol.q_c[b])
        touching = w.carried_hits(w.carried)
        out_hits = w.path_hits(sweeps[1], skip={k}, carried_skip=touching - {k}, cell=True)
        away = w.path_hits(sweeps[2], skip={k}, cell=True) if out_hits is not None else None
        w.set_carried(None)
        if away is None:
            res.failures["carried"] += 1
            continue
        hits |= out_hits | away
        mf = np.ones(len(parts), np.uint8)
        for i in hits:
            mf[i] = 0
        m = Motion(k, si, cands.T[c], j, mf, points, times, vel, acc, phases,
                   float(cands.opening[c]) if tool.is_gripper else 0.0)  # fmt: skip
        if root is not None and root != k and not mf[root]:
            stuck.append(m)
            continue
        if (c, si) not in best or m.duration < best[c, si].duration:
            best[c, si] = m
    found = list(best.values()) or stuck[: s.max_motions_per_part]
    return sorted(found, key=lambda m: (-int(m.mf.sum()), m.duration))


def timed(pieces: list[np.ndarray], wc: Workcell, s: RobotSettings = DEFAULT_SETTINGS):
    """Jerk-limited timing of consecutive joint paths (each (K, J), the next starting where the
    last ends) within the settings' fractions of the workcell's limits.

    returns times (P,), points, velocities, accelerations (P, J), and the end time of every
    piece but the last (n - 1,)
    """
    lim = (wc.vmax * s.velocity_scale, wc.amax * s.acceleration_scale, wc.jmax * s.jerk_scale)
    T, P, V, A, ends = [], [], [], [], []
    t0 = 0.0
    for i, p in enumerate(pieces):
        t, q, v, a = time_parameterise(p, *lim, s.time_step)
        first = 0 if i == 0 else 1
        T.append(t[first:] + t0)
        P.append(q[first:])
        V.append(v[first:])
        A.append(a[first:])
        t0 += float(t[-1])
        ends.append(t0)
    return (np.concatenate(T), np.concatenate(P), np.concatenate(V), np.concatenate(A),
            np.array(ends[:-1]))  # fmt: skip


def cartesian_line(
    ik: BatchIK,
    a: np.ndarray,
    b: np.ndarray,
    qa: np.ndarray,
    qb: np.ndarray,
    ft_inv: np.ndarray,
    s: RobotSettings = DEFAULT_SETTINGS,
) -> np.ndarray:
    """Joint waypoints (K, J) that keep the TCP on the straight line from pose a to pose b.

    a, b : (4, 4) TCP world poses (same orientation) with IK solutions qa, qb (J,). Every
    intermediate pose is solved in one batch, each seeded by the joint interpolation; where one
    fails or jumps, the plain joint interpolation stands in.
    """
    n = max(1, int(np.ceil(np.linalg.norm(b[:3, 3] - a[:3, 3]) / s.line_step)))
    f = np.linspace(0, 1, n + 1)[1:-1]
    if len(f) == 0:
        return np.stack([qa, qb])
    T = np.repeat(a[None], len(f), axis=0)
    T[:, :3, 3] = a[:3, 3] + f[:, None] * (b[:3, 3] - a[:3, 3])
    guess = qa + f[:, None] * (qb - qa)
    q, ok = ik.solve(T @ ft_inv, guess[:, None, :], guess[0])
    jump = np.abs(q - guess).max(axis=1) > 0.3
    q = np.where((ok & ~jump)[:, None], q, guess)
    return np.concatenate([qa[None], q, qb[None]])


@dataclass
class SimJob:
    """Everything a worker needs to simulate some parts (plain, picklable data)."""

    parts: list[tuple[str, np.ndarray, np.ndarray, dict]]  # name, vertices, faces, labels
    IF: np.ndarray | None
    workcell: str | None
    settings: dict
    root: int | None = None
    outs: dict[int, int] = field(default_factory=dict)  # fastener -> its way out (direction)
    token: str = field(default_factory=lambda: uuid.uuid4().hex)  # names the job in caches


def _parts_of(job: SimJob) -> list[Part]:
    out = []
    for name, v, f, lab in job.parts:
        lab = {k: v for k, v in lab.items() if k in Labels.__dataclass_fields__}
        out.append(Part(name, name, v, f, labels=Labels(**lab)))
    return out


def build_worlds(wc: Workcell, parts: list[Part]) -> list[CollisionWorld]:
    """One CollisionWorld per slot with the whole product placed on that slot's jig."""
    geo = [(p.vertices, p.faces) for p in parts]
    return [CollisionWorld(wc, geo, T) for T in wc.product_poses([p.vertices for p in parts])]


_CACHE: dict[str, tuple] = {}


def _prepared(job: SimJob) -> tuple:
    """Workcell, parts, collision worlds and IK of a job, built once per worker process."""
    key = job.token
    if key not in _CACHE:
        _CACHE.clear()
        s = RobotSettings.from_dict(job.settings)
        wc = load_workcell(job.workcell)
        parts = _parts_of(job)
        _CACHE[key] = (s, wc, parts, build_worlds(wc, parts), BatchIK(wc.arm, s))
    return _CACHE[key]


def simulate_chunk(job: SimJob, indices: list[int]) -> list[PartResult]:
    """Simulate the parts `indices` of a job (runs in a worker process)."""
    s, wc, parts, worlds, ik = _prepared(job)
    out = []
    for k in indices:
        rng = np.random.default_rng([s.seed, k])  # per part, so chunking does not change results
        out.append(simulate_part(k, parts, job.IF, wc, worlds, ik, rng, s, job.root,
                                 job.outs.get(k)))
    return out


def simulate(
    parts: list[Part],
    IF: np.ndarray | None,
    workcell: str | None = None,
    settings: RobotSettings = DEFAULT_SETTINGS,
    progress: Progress = null_progress,
    runner: Callable | None = None,
    root: int | None = None,
    outs: dict[int, int] | None = None,
) -> list[PartResult]:
    """Robot motions and MF rows of every part (matrix order), one chunk of work per part.

    root : index of the root part, which stays on its jig and is taken out last: no motion.
    outs : {fastener index: direction index it turns out along} (`fastener_outs`)

    runner(fn, chunks, shared, progress) -> [fn(shared, chunk) for chunk in chunks], e.g. the
    project's parallel executor; None runs the chunks here, one after the other.
    """
    job = SimJob(
        [(p.name, p.vertices, p.faces, p.labels.as_dict()) for p in parts],
        IF,
        None if workcell is None else str(workcell),
        settings.as_dict(),
        root,
        dict(outs or {}),
    )
    n = len(parts)
    chunks = [[k] for k in range(n) if k != root]
    if runner is None:
        out: list[list[PartResult]] = []
        for i, ch in enumerate(chunks):
            progress(i, len(chunks), f"robot: {parts[ch[0]].name}")
            out.append(simulate_chunk(job, ch))
        progress(len(chunks), len(chunks), "robot: done")
    else:
        out = runner(simulate_chunk, chunks, job, progress)
    results = [r for rs in out for r in rs]
    if root is not None:
        tool = assign_tool(parts[root], None, settings).tool
        results.insert(root, PartResult(root, tool, reason="the root stays on its jig"))
    return results


def fastener_outs(joints: list, parts: list[Part]) -> dict[int, int]:
    """{part index: direction index} of the threaded fasteners whose joint (`analyze`'s) lies
    along an axis of the frame: a screw or bolt turns out towards its head, a nut off the side
    it leaves by. Oblique ones (the joint's own axis) keep the shape's axis."""
    out: dict[int, int] = {}
    for jt in joints:
        if jt.axis not in (0, 1, 2):
            continue
        if jt.kind in ("nut", "hole") and jt.out and parts[jt.fastener].labels.task in (
                "screw", "bolt"):
            out.setdefault(jt.fastener, 2 * jt.axis + (0 if jt.out > 0 else 1))
        if jt.kind == "nut" and jt.side and parts[jt.other].labels.task == "nut":
            out.setdefault(jt.other, 2 * jt.axis + (0 if jt.side > 0 else 1))
    return out


def motion_arrays(results: list[PartResult], n: int, J: int) -> dict[str, np.ndarray]:
    """The stored arrays of result kind "motion" (see the robot stage's documentation).

    motion_part (M,), mf (M, N) uint8, motion_slot (M,), motion_contact (M, 7) xyz + wxyz,
    motion_direction (M,), motion_length (M,) seconds, motion_phases (M, 2) times of the grasp
    and of the withdrawal's end, motion_opening (M,) m, traj_offsets (M + 1,), traj_points,
    traj_velocities, traj_accelerations (P, J), traj_times (P,)
    """
    ms = [m for r in results for m in r.motions]
    tools = [r.used or r.tool for r in results for _ in r.motions]
    M = len(ms)
    offs = np.zeros(M + 1, np.int64)
    for i, m in enumerate(ms):
        offs[i + 1] = offs[i] + len(m.times)
    contact = np.zeros((M, 7))
    for i, m in enumerate(ms):
        contact[i, :3] = m.contact[:3, 3]
        contact[i, 3:] = quat_wxyz(m.contact[:3, :3])
    return {
        "motion_part": np.array([m.part for m in ms], np.int64),
        "mf": np.stack([m.mf for m in ms]).astype(np.uint8) if M else np.zeros((0, n), np.uint8),
        "motion_slot": np.array([m.slot for m in ms], np.int64),
        "motion_contact": contact,
        "motion_direction": np.array([m.direction for m in ms], np.int64),
        "motion_length": np.array([m.duration for m in ms], float),
        "traj_offsets": offs,
        "traj_points": np.concatenate([m.points for m in ms]) if M else np.zeros((0, J)),
        "traj_times": np.concatenate([m.times for m in ms]) if M else np.zeros(0),
        "traj_velocities": np.concatenate([m.velocities for m in ms]) if M else np.zeros((0, J)),
        "traj_accelerations": (np.concatenate([m.accelerations for m in ms]) if M
                               else np.zeros((0, J))),  # fmt: skip
        "motion_phases": np.stack([m.phases for m in ms]) if M else np.zeros((0, 2)),
        "motion_opening": np.array([m.opening for m in ms], float),
        "motion_tool": np.array(tools, dtype="<U8") if M else np.zeros(0, dtype="<U8"),
    }
