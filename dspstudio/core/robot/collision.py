"""Collision checks in python-fcl: arm links and tool against workcell boxes and product parts."""

from __future__ import annotations

import fcl
import numpy as np

from dspstudio.core.fcl_mesh import bvh_model
from dspstudio.core.robot.tools import Tool, tool_primitives
from dspstudio.core.robot.workcell import LinkShape, Workcell


def _geometry(kind: str, size: tuple[float, ...]):
    if kind == "sphere":
        return fcl.Sphere(size[0])
    if kind == "cylinder":
        return fcl.Cylinder(size[0], size[1])
    if kind == "capsule":
        return fcl.Capsule(size[0], size[1])
    if kind == "tube":
        import trimesh

        m = trimesh.creation.annulus(size[0], size[1], size[2], sections=24)
        return bvh_model(np.asarray(m.vertices), np.asarray(m.faces))
    return fcl.Box(*size)


# m added to every bounding sphere of the culls in path_hits: fcl reports shapes closer than
# its own tolerance as touching
CULL_MARGIN = 1e-3


def _radius(kind: str, size: tuple[float, ...]) -> float:
    """Radius of a sphere about the shape's own origin that holds the fcl shape `kind`."""
    if kind == "sphere":
        return float(size[0])
    if kind == "capsule":
        return float(size[0] + size[1] / 2)
    if kind == "cylinder":
        return float(np.hypot(size[0], size[1] / 2))
    if kind == "tube":  # annulus (inner, outer radius, height), centred
        return float(np.hypot(max(size[0], size[1]), size[2]))
    return float(np.linalg.norm(size)) / 2  # box


def _box_gap(c: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Distance from points c (..., 3) to the axis-aligned box lo..hi (3,) (0 inside)."""
    return np.linalg.norm(np.maximum(np.maximum(lo - c, c - hi), 0.0), axis=-1)


def _tf(T: np.ndarray) -> fcl.Transform:
    return fcl.Transform(T[:3, :3].copy(), T[:3, 3].copy())


def capsules(shapes: list[LinkShape]) -> list[LinkShape]:
    """URDF cylinders capped by two spheres of their radius, merged into fcl capsules."""
    out, used = [], set()
    for i, c in enumerate(shapes):
        if c.kind != "cylinder":
            continue
        r, length = c.size
        ends = [c.T[:3, 3] + s * c.T[:3, 2] * length / 2 for s in (-1.0, 1.0)]
        caps = [
            j
            for j, sp in enumerate(shapes)
            if sp.kind == "sphere" and sp.link == c.link and abs(sp.size[0] - r) < 1e-9
            and any(np.linalg.norm(sp.T[:3, 3] - e) < 1e-6 for e in ends)
        ]  # fmt: skip
        if len(caps) == 2:
            used |= {i, *caps}
            out.append(LinkShape(c.link, "capsule", (r, length), c.T))
    return out + [s for i, s in enumerate(shapes) if i not in used]


class CollisionWorld:
    """Arm + tool of one workcell against its fixed boxes and one placed product.

    parts : list of (vertices (n, 3), faces (m, 3)) in the product frame, in matrix order
    pose  : (4, 4) world pose of the product frame (the slot's placement)
    """

    def __init__(self, workcell: Workcell, parts: list[tuple[np.ndarray, np.ndarray]],
                 pose: np.ndarray) -> None:  # fmt: skip
        self.wc = workcell
        arm = workcell.arm
        self.pose = pose
        ignore = {arm.link_names.index(n) for n in workcell.ignore_links if n in arm.link_names}
        self.arm_shapes = capsules([s for s in arm.shapes if s.link not in ignore])
        self.arm_objs = [fcl.CollisionObject(_geometry(s.kind, s.size)) for s in self.arm_shapes]
        # self-collision: every link's shapes (the table-ignored ones too), the pairs the
        # workcell's SRDF leaves enabled; the tool stands for the hand link
        self.self_shapes = capsules([s for s in arm.shapes if s.link in ignore])
        self.self_objs = [fcl.CollisionObject(_geometry(s.kind, s.size)) for s in self.self_shapes]
        of = {n: [o for s, o in zip(self.self_shapes + self.arm_shapes,
                                    self.self_objs + self.arm_objs, strict=True)
                  if arm.link_names[s.link] == n] for n in arm.link_names}  # fmt: skip
        self.self_arm_pairs = []  # (object, object) arm-arm
        self.self_hand = []  # arm objects checked against the tool
        for a, b in workcell.self_pairs():
            if workcell.hand_link in (a, b):
                self.self_hand += of.get(a if b == workcell.hand_link else b, [])
            else:
                self.self_arm_pairs += [(x, y) for x in of.get(a, []) for y in of.get(b, [])]
        self.carried_against = [o for n in workcell.carried_links() for o in of.get(n, [])]
        # the same as indices into arm_shapes + self_shapes, for the culls of path_hits
        at = {id(o): i for i, o in enumerate(self.arm_objs + self.self_objs)}
        self._pair_idx = np.array([(at[id(x)], at[id(y)]) for x, y in self.self_arm_pairs],
                                  dtype=np.int64).reshape(-1, 2)  # fmt: skip
        self._hand_idx = np.array([at[id(o)] for o in self.self_hand], dtype=np.int64)
        self._against_idx = np.array([at[id(o)] for o in self.carried_against], dtype=np.int64)
        self.fixed = [
            fcl.CollisionObject(fcl.Box(*b.size), _tf(np.block([[np.eye(3), b.center[:, None]],
                                                                [np.zeros((1, 3)), 1.0]])))
            for b in workcell.obstacles()
        ]  # fmt: skip
        boxes = workcell.obstacles()
        self._fixed_lo = np.array([b.center - b.size / 2 for b in boxes]).reshape(-1, 3)
        self._fixed_hi = np.array([b.center + b.size / 2 for b in boxes]).reshape(-1, 3)
        self.fixed_mgr = fcl.DynamicAABBTreeCollisionManager()
        self.fixed_mgr.registerObjects(self.fixed)
        self.fixed_mgr.setup()
        self.part_geoms = [bvh_model(v, f) for v, f in parts]
        self.part_vertices = [np.asarray(v) for v, _ in parts]
        allv = np.concatenate([v for v, _ in parts]) @ pose[:3, :3].T + pose[:3, 3]
        self.product_box = (allv.min(axis=0), allv.max(axis=0))  # world frame
        self.part_objs = [fcl.CollisionObject(g, _tf(pose)) for g in self.part_geoms]
        # fcl hands back its own wrappers of objects, but the geometries themselves
        self.part_index = {id(g): i for i, g in enumerate(self.part_geoms)}
        self._skip_mgrs: dict[frozenset, fcl.DynamicAABBTreeCollisionManager] = {}
        self._req1 = fcl.CollisionRequest(num_max_contacts=1)
        self.parts_mgr = fcl.DynamicAABBTreeCollisionManager()
        self.parts_mgr.registerObjects(self.part_objs)
        self.parts_mgr.setup()
        self.tool: Tool | None = None
        self.tool_objs: list[fcl.CollisionObject] = []
        self.tool_T: list[np.ndarray] = []
        # the arm's shapes as stacks for place(): link index and pose in the link frame of each
        shapes = self.arm_shapes + self.self_shapes
        self._shape_links = np.array([x.link for x in shapes], dtype=np.int64)
        self._shape_T = np.stack([x.T for x in shapes])
        self._shape_r = np.array([_radius(x.kind, x.size) for x in shapes]) + CULL_MARGIN
        self._tool_T = np.zeros((0, 4, 4))
        self._tool_r = np.zeros(0)
        self._carried_ball = (np.zeros(3), 0.0)  # centre in the part frame, radius
        self._ft = np.eye(4)  # flange to TCP of the mounted tool
        self._placed = self.arm_objs + self.self_objs
        self.carried: fcl.CollisionObject | None = None
        self.carried_T = np.eye(4)
        self._mgr: fcl.DynamicAABBTreeCollisionManager | None = None

    def set_tool(self, tool: Tool | None, opening: float | None = None) -> None:
        """Mount `tool` (grippers opened to `opening`, m); None: the bare flange (a tool left
        in the rack)."""
        if tool is None:
            self.tool, self.tool_T, self.tool_objs, self.tool_engages = None, [], [], []
            self._ft, self._tool_T, self._tool_r = np.eye(4), np.zeros((0, 4, 4)), np.zeros(0)
        else:
            prims = tool_primitives(tool, opening)
            ft = self.wc.flange_to_tcp(tool)
            self.tool = tool
            self.tool_T = [ft @ p.T for p in prims]
            self.tool_objs = [fcl.CollisionObject(_geometry(p.kind, p.size)) for p in prims]
            self.tool_engages = [p.engages for p in prims]
            self._ft, self._tool_T = ft, np.stack(self.tool_T)
            self._tool_r = np.array([_radius(p.kind, p.size) for p in prims]) + CULL_MARGIN
        self._placed = self.arm_objs + self.self_objs + self.tool_objs
        self._rebuild()

    def set_carried(self, part: int | None, tcp_in_product: np.ndarray | None = None) -> None:
        """Attach part `part` to the tool (its mesh moves with the TCP), or None to let it go."""
        if part is None:
            self.carried = None
        else:
            self.carried = fcl.CollisionObject(self.part_geoms[part])
            # part frame in the TCP frame: inv(tcp in product)
            self.carried_T = np.linalg.inv(tcp_in_product)
            v = self.part_vertices[part]
            c = (v.min(axis=0) + v.max(axis=0)) / 2
            self._carried_ball = (c, float(np.linalg.norm(v - c, axis=1).max()) + CULL_MARGIN)
        self._rebuild()

    def _rebuild(self) -> None:
        self._mgr = fcl.DynamicAABBTreeCollisionManager()
        objs = self.arm_objs + self.tool_objs + ([self.carried] if self.carried else [])
        self._mgr.registerObjects(objs)
        self._mgr.setup()
        self._moving = objs

    def place(self, q: np.ndarray, frames: np.ndarray | None = None) -> np.ndarray:
        """Move arm, tool and carried part to joint vector q (J,); returns the TCP world pose.

        frames : (J + 1, 4, 4) link frames of q when already computed (batched FK)
        """
        if frames is None:
            frames = self.wc.arm.link_frames(q[None])[0]
        flange = frames[-1] @ self.wc.arm.tail
        # every shape's pose in one product of stacks, then one fcl transform each
        M = np.concatenate([frames[self._shape_links] @ self._shape_T, flange @ self._tool_T])
        R, t = np.ascontiguousarray(M[:, :3, :3]), np.ascontiguousarray(M[:, :3, 3])
        for o, Ri, ti in zip(self._placed, R, t, strict=True):
            o.setTransform(fcl.Transform(Ri, ti))
        tcp = flange @ self._ft
        if self.carried is not None:
            self.carried.setTransform(_tf(tcp @ self.carried_T))
        self._mgr.update()
        return tcp

    def _parts_without(self, skip: set[int] | None):
        """A broad-phase manager of the parts not in `skip` (cached per skip set)."""
        key = frozenset(skip or ())
        if key not in self._skip_mgrs:
            m = fcl.DynamicAABBTreeCollisionManager()
            m.registerObjects([o for i, o in enumerate(self.part_objs) if i not in key])
            m.setup()
            self._skip_mgrs[key] = m
        return self._skip_mgrs[key]

    def _any(self, mgr) -> bool:
        data = fcl.CollisionData(fcl.CollisionRequest(num_max_contacts=1))
        self._mgr.collide(mgr, data, fcl.defaultCollisionCallback)
        return bool(data.result.is_collision)

    def _which(self) -> set[int]:
        """Indices of the parts that the moving set touches (after place()).

        Each broad-phase pair gets one narrow-phase test that stops at its first contact; the
        contact names the geometries (fcl hands back new wrappers of the objects, not ours).
        """
        hits: set[int] = set()
        req = self._req1

        def cb(o1, o2, _data) -> bool:
            res = fcl.CollisionResult()
            if fcl.collide(o1, o2, req, res) > 0:
                c = res.contacts[0]
                for g in (c.o1, c.o2):
                    i = self.part_index.get(id(g))
                    if i is not None:
                        hits.add(i)
            return False

        self._mgr.collide(self.parts_mgr, fcl.CollisionData(), cb)
        return hits

    def self_collides(self) -> str | None:
        """After place(): what of the arm touches itself ("arm", "tool", "carried part"), or None.

        Only the link pairs the workcell's SRDF leaves enabled; the carried part against the
        links not adjacent to the hand.
        """
        # one result for every pair: it stays empty until the first contact, which ends the call
        req, collide, res = self._req1, fcl.collide, fcl.CollisionResult()
        for x, y in self.self_arm_pairs:
            if collide(x, y, req, res) > 0:
                return "arm"
        for x in self.self_hand:
            for y in self.tool_objs:
                if collide(x, y, req, res) > 0:
                    return "tool"
        if self.carried is not None:
            for x in self.carried_against:
                if collide(x, self.carried, req, res) > 0:
                    return "carried part"
        return None

    def valid(self, q: np.ndarray, skip_parts: set[int] | None = None,
              check_parts: bool = True) -> bool:  # fmt: skip
        """True when arm and tool at q (J,) touch neither themselves (self-collision), nor a
        workcell box, nor a part outside skip_parts."""
        self.place(q)
        if self._any(self.fixed_mgr) or self.self_collides() is not None:
            return False
        return not (check_parts and self._any(self._parts_without(skip_parts)))

    def part_hits(self, q: np.ndarray) -> set[int]:
        """Indices of the product parts that arm and tool touch at q (J,)."""
        self.place(q)
        return self._which()

    def path_hits(self, Q: np.ndarray, skip: set[int] | None = None, batch: int = 256,
                  carried_skip: set[int] | None = None,
                  cell: bool = False) -> set[int] | None:  # fmt: skip
        """Indices of the parts outside `skip` that arm, tool (and the carried part, outside
        `carried_skip` too) touch at any state of Q (P, J); with `cell`, None as soon as one of
        them touches the workcell or the arm (self-collision), checked at the same states.

        A cheap any-collision test first; the parts are named only where it finds one. Each
        check runs only at the states where a bounding sphere of the shapes it compares meets
        the other side's (the product's box, a workcell box, the other link of a pair): the
        same answer, without fcl where everything is far apart (most of a transfer).
        """
        hits: set[int] = set()
        others = self._parts_without(skip)
        cskip = set(skip or ()) | set(carried_skip or ())
        carried = self.carried if carried_skip is not None else None
        if carried is not None:  # the carried part on its own, against fewer parts
            self.set_carried(None)
            carried_others = self._parts_without(cskip)
        try:
            for a in range(0, len(Q), batch):
                F = self.wc.arm.link_frames(Q[a : a + batch])
                near = self._near(F, carried is not None or self.carried is not None)
                if self.carried is not None:  # carried in the moving set: checked with it
                    near[:3] |= near[3:]
                for i, (q, frames) in enumerate(zip(Q[a : a + batch], F, strict=True)):
                    parts, fixed, own, c_parts, c_fixed, c_own = near[:, i]
                    if not (parts or c_parts or cell and (fixed or own or c_fixed or c_own)):
                        continue  # nothing within reach of anything it is checked against
                    tcp = self.place(q, frames)
                    if cell and ((fixed and self._any(self.fixed_mgr))
                                 or (own and self.self_collides())):  # fmt: skip
                        return None
                    if parts and self._any(others):
                        hits |= self._which() - (skip or set())
                    if carried is not None and (c_parts or cell and (c_fixed or c_own)):
                        carried.setTransform(_tf(tcp @ self.carried_T))
                        if cell and ((c_fixed and self._fixed_hit(carried))
                                     or (c_own and self.carried_self_hit(carried))):  # fmt: skip
                            return None
                        if c_parts:
                            hits |= self.carried_hits(carried, carried_others) - cskip
        finally:
            if carried is not None:
                self.carried = carried
                self._rebuild()
        return hits

    def _near(self, F: np.ndarray, carried: bool) -> np.ndarray:
        """(6, B) bool per state of the link frames F (B, J + 1, 4, 4): whether the bounding
        spheres of arm and tool reach the product's box, a workcell box, each other (the
        self-collision pairs), and those of the carried part (its pose `carried_T` from the
        TCP) the product's box, a workcell box, the links it is checked against."""
        flange = F[:, -1] @ self.wc.arm.tail
        c = np.concatenate([(F[:, self._shape_links] @ self._shape_T)[..., :3, 3],
                            (flange[:, None] @ self._tool_T)[..., :3, 3]], axis=1)  # fmt: skip
        r = np.concatenate([self._shape_r, self._tool_r])
        n_arm, n_own = len(self.arm_objs), len(self._shape_r)
        moving = np.r_[0:n_arm, n_own : len(r)]  # arm_objs and the tool: the checked set
        lo, hi = self.product_box
        out = np.zeros((6, len(F)), bool)
        out[0] = (_box_gap(c[:, moving], lo, hi) <= r[moving]).any(axis=1)
        gap = _box_gap(c[:, moving, None], self._fixed_lo, self._fixed_hi)  # (B, M, boxes)
        out[1] = (gap <= r[moving, None]).any(axis=(1, 2))
        p, tool = self._pair_idx, np.arange(n_own, len(r))
        hand = np.array(np.meshgrid(self._hand_idx, tool, indexing="ij")).reshape(2, -1).T
        pairs = np.concatenate([p, hand.astype(np.int64)])
        d = np.linalg.norm(c[:, pairs[:, 0]] - c[:, pairs[:, 1]], axis=-1)
        out[2] = (d <= r[pairs[:, 0]] + r[pairs[:, 1]]).any(axis=1)
        if carried:
            centre, rc = self._carried_ball
            T = flange @ self._ft @ self.carried_T
            pc = T[:, :3, :3] @ centre + T[:, :3, 3]
            out[3] = _box_gap(pc, lo, hi) <= rc
            out[4] = (_box_gap(pc[:, None], self._fixed_lo, self._fixed_hi) <= rc).any(axis=1)
            ag = self._against_idx
            d = np.linalg.norm(c[:, ag] - pc[:, None], axis=-1)
            out[5] = (d <= r[ag] + rc).any(axis=1)
        return out

    def carried_hits(self, obj: fcl.CollisionObject, mgr=None) -> set[int]:
        """Indices of the parts (of `mgr`, default all) that the placed object `obj` touches."""
        hits: set[int] = set()
        req = self._req1

        def cb(o1, o2, _data) -> bool:
            res = fcl.CollisionResult()
            if fcl.collide(o1, o2, req, res) > 0:
                for g in (res.contacts[0].o1, res.contacts[0].o2):
                    i = self.part_index.get(id(g))
                    if i is not None:
                        hits.add(i)
            return False

        (mgr or self.parts_mgr).collide(obj, fcl.CollisionData(), cb)
        return hits

    def tool_line_hits(self, tcp_in_product: np.ndarray) -> set[int]:
        """Indices of the parts that the mounted tool alone (no arm) touches at any of the TCP
        poses (P, 4, 4) in the product frame: a straight move checked without IK."""
        hits: set[int] = set()
        ft_inv = np.linalg.inv(self._ft)  # the mounted tool's flange to TCP
        for T in self.pose @ tcp_in_product @ ft_inv:
            for Tp, o in zip(self.tool_T, self.tool_objs, strict=True):
                o.setTransform(_tf(T @ Tp))
                hits |= self.carried_hits(o)
        return hits  # the next place() puts the tool back on the flange

    def slide_length(self, part: int, d: np.ndarray, among: set[int] | None = None) -> float:
        """How far part `part`, moved alone along d (3,) (unit, product frame), runs before it has
        passed every part it touches where it is (those in `among` only, if given): its
        trailing end beyond their farthest point along d (0 when it touches none). By extents,
        not by contacts along the way: coincident faces that slide on each other are no reliable
        contact."""
        obj = fcl.CollisionObject(self.part_geoms[part], _tf(self.pose))
        touching = self.carried_hits(obj) - {part}
        if among is not None:
            touching &= among
        if not touching:
            return 0.0
        ahead = max(float((self.part_vertices[i] @ d).max()) for i in touching)
        return max(0.0, ahead - float((self.part_vertices[part] @ d).min()))

    def _fixed_hit(self, obj: fcl.CollisionObject) -> bool:
        """Whether the placed object `obj` touches a workcell box."""
        data = fcl.CollisionData(fcl.CollisionRequest(num_max_contacts=1))
        self.fixed_mgr.collide(obj, data, fcl.defaultCollisionCallback)
        return bool(data.result.is_collision)

    def carried_self_hit(self, obj: fcl.CollisionObject) -> bool:
        """Whether the placed object `obj` (a carried part) touches the arm links it is checked
        against."""
        req = self._req1
        return any(fcl.collide(x, obj, req, fcl.CollisionResult()) > 0
                   for x in self.carried_against)  # fmt: skip

    def tool_hits_part(self, tcp_in_product: np.ndarray, part: int, engaging: bool) -> bool:
        """Whether the mounted tool with its TCP at `tcp_in_product` (4, 4) penetrates `part`.

        engaging=False leaves out the primitives meant to touch their own part (bit, socket, cup).
        """
        flags = self.tool_engages
        ft = self.wc.flange_to_tcp(self.tool)
        world_tcp = self.pose @ tcp_in_product
        req = fcl.CollisionRequest()
        target = self.part_objs[part]
        for T, o, eng in zip(self.tool_T, self.tool_objs, flags, strict=True):
            if eng and not engaging:
                continue
            # tool_T is flange-relative: flange = tcp @ inv(ft)
            o.setTransform(_tf(world_tcp @ np.linalg.inv(ft) @ T))
            if fcl.collide(o, target, req, fcl.CollisionResult()) > 0:
                hit = True
                break
        else:
            hit = False
        return hit  # the next place() puts the tool back on the flange
