"""Batched inverse kinematics: damped least squares over many targets x seeds in one torch solve
(the chain of pytorch-kinematics is built for the stock solver the benchmark compares against)."""

from __future__ import annotations

import io
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from dspstudio.core.robot.settings import DEFAULT_SETTINGS, RobotSettings
from dspstudio.core.robot.workcell import Arm


def build_chain(arm: Arm):
    """The pytorch-kinematics serial chain base -> flange of `arm` (float64, CPU).

    The URDF's <dynamics> tags are dropped first: the parser only warns about their extra
    attributes, which would clutter the output.
    """
    import pytorch_kinematics as pk
    import torch

    root = ET.parse(Path(arm.urdf)).getroot()
    for j in root.findall("joint"):
        for d in j.findall("dynamics"):
            j.remove(d)
    buf = io.BytesIO()
    ET.ElementTree(root).write(buf)
    ch = pk.build_serial_chain_from_urdf(buf.getvalue(), arm.flange_link, arm.base_link)
    return ch.to(dtype=torch.float64, device="cpu")


class BatchIK:
    """IK of flange poses for one arm; each call solves all targets with all seeds at once."""

    def __init__(self, arm: Arm, settings: RobotSettings = DEFAULT_SETTINGS) -> None:
        import torch

        torch.set_num_threads(1)  # worker processes share the machine's cores
        self.arm = arm
        self.s = settings
        self.chain = build_chain(arm)
        self.limits = torch.tensor(np.stack([arm.lower, arm.upper], axis=1))
        # the constants of the chain as Python floats: a float times a tensor is the fast path
        def t(a):
            a = np.asarray(a, float)
            a = np.where(np.abs(a) < 1e-12, 0.0, a)  # cos(pi/2) of a URDF rpy is 6e-17
            return np.where(np.abs(np.abs(a) - 1.0) < 1e-12, np.sign(a), a).tolist()

        axes = arm.axes / np.linalg.norm(arm.axes, axis=1, keepdims=True)
        self._o_R = [t(o[:3, :3]) for o in arm.origins]
        self._o_p = [t(o[:3, 3]) for o in arm.origins]
        self._axes = t(axes)
        self._K, self._KK = t(arm._K), t(arm._KK)
        self._tail_R, self._tail_p = t(arm.tail[:3, :3]), t(arm.tail[:3, 3])

    def seeds(
        self, rng: np.random.Generator, n: int, first: np.ndarray | None = None
    ) -> np.ndarray:
        """(n, J) start configurations: `first` (e.g. home) then uniform within the limits."""
        q = rng.uniform(self.arm.lower, self.arm.upper, (n, self.arm.dof))
        if first is not None:
            q[0] = first
        return q

    def solve(self, targets: np.ndarray, seeds: np.ndarray,
              prefer: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """Joint vectors reaching flange poses, within the joint limits.

        targets : (B, 4, 4) float flange poses in the robot base frame
        seeds   : (S, J) float start configurations tried for every target, or (B, S, J) per target
        prefer  : (J,) float; of several converged seeds the closest to it is kept
        returns q (B, J) float and ok (B,) bool; ok means the flange is within ik_pos_tol and
        ik_rot_tol of the target (a grasp, not an approach)
        """
        B = len(targets)
        q_out = np.zeros((B, self.arm.dof))
        ok_out = np.zeros(B, bool)
        # targets beyond the arm's reach fail without iterating
        near = np.linalg.norm(targets[:, :3, 3] - self.arm.shoulder, axis=1) <= self.arm.reach
        if not near.all():
            if near.any():
                sub = seeds[near] if np.ndim(seeds) == 3 else seeds
                q_out[near], ok_out[near] = self.solve(targets[near], sub, prefer)
            return q_out, ok_out
        if B == 0:
            return q_out, ok_out
        seeds = np.broadcast_to(np.asarray(seeds, float), (B, *np.shape(seeds)[-2:]))
        S, J = seeds.shape[-2], self.arm.dof
        # stages: the first `ik_first_seeds` seeds of every target, then for the targets left
        # the converged joint vectors of the nearest solved targets (warm starts), then the
        # remaining seeds; a target leaves at its first stage with a converged seed
        q_all = np.zeros((B, S + self.s.ik_warm_seeds, J))
        good_all = np.zeros((B, S + self.s.ik_warm_seeds), bool)
        first = min(self.s.ik_first_seeds, S)
        q_all[:, :first], good_all[:, :first] = self.dls(targets, seeds[:, :first])
        left = np.flatnonzero(~good_all.any(axis=1))
        solved = np.flatnonzero(good_all.any(axis=1))
        if len(left) and len(solved) and self.s.ik_warm_seeds:
            k = min(self.s.ik_warm_seeds, len(solved))
            near = _nearest_poses(targets[left], targets[solved], k)  # (L, k) into solved
            q_solved = q_all[solved, np.argmax(good_all[solved], axis=1)]
            cols = slice(S, S + k)
            q_all[left, cols], good_all[left, cols] = self.dls(targets[left], q_solved[near])
            left = left[~good_all[left].any(axis=1)]
        if len(left) and S > first:
            q_all[left, first:S], good_all[left, first:S] = self.dls(targets[left],
                                                                     seeds[left, first:])
        ref = np.zeros(J) if prefer is None else prefer
        cost = np.where(good_all, np.linalg.norm(q_all - ref, axis=2), np.inf)
        best = np.argmin(cost, axis=1)
        return q_all[np.arange(B), best], good_all.any(axis=1)

    def dls(self, targets: np.ndarray, seeds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Damped least squares from every seed of every target, batched in torch.

        targets : (B, 4, 4) float, seeds : (B, S, J) float -> q (B, S, J), converged (B, S) bool

        Each step solves (J J^T + lambda^2 I) y = e, dq = J^T y, on the 6-vector error (position
        and rotation vector, in the base frame), with the geometric Jacobian of the revolute chain
        computed with the forward kinematics in one pass. Rows are the last axis of every tensor
        and the small matrix algebra (6 x 6 Cholesky included) is written out entry by entry:
        batched 4 x 4 products and LAPACK calls cost 10 times more per row on a CPU. A row stops
        as soon as it is within tolerance; a target stops at the end of a round of `ik_round`
        steps once one of its seeds converged; a step longer than `ik_max_step` (rad) is scaled
        down, and q is clamped to the joint limits after each step.
        """
        import torch

        s, arm = self.s, self.arm
        B, S, J = seeds.shape
        f64 = torch.float64
        tg = torch.as_tensor(targets, dtype=f64)
        tR = tg[:, :3, :3].permute(1, 2, 0).contiguous()  # (3, 3, B)
        tp = tg[:, :3, 3].T.contiguous()  # (3, B)
        q = torch.tensor(np.array(seeds, dtype=float)).reshape(B * S, J).T.clone()
        target_of = torch.arange(B).repeat_interleave(S)
        conv = torch.zeros(B * S, dtype=torch.bool)
        lo = torch.as_tensor(arm.lower, dtype=f64)[:, None]
        hi = torch.as_tensor(arm.upper, dtype=f64)[:, None]
        rows = torch.arange(B * S)  # rows still iterating
        lam2 = s.ik_damping**2
        for it in range(s.ik_iterations + 1):
            if not len(rows):
                break
            qa = q[:, rows]
            ti = target_of[rows]
            last = it == s.ik_iterations  # only checks the pose the last step reached
            R, p, Jac = self._fk_jacobian(qa, jacobian=not last)
            e_pos = tp[:, ti] - p
            e_rot, angle = _rotation_error(tR[:, :, ti], R)
            done = (e_pos.norm(dim=0) <= s.ik_pos_tol) & (angle <= s.ik_rot_tol)
            conv[rows[done]] = True
            if last:
                break
            step = ~done
            e = torch.cat([e_pos, e_rot])[:, step]
            Jac = Jac[:, :, step]
            dq = _dls_step(Jac, e, lam2)
            big = dq.abs().amax(dim=0)
            dq = dq * torch.clamp(s.ik_max_step / big.clamp_min(1e-300), max=1.0)
            q[:, rows[step]] = torch.minimum(torch.maximum(qa[:, step] + dq, lo), hi)
            rows = rows[step]
            if (it + 1) % s.ik_round == 0 and len(rows):
                solved = torch.zeros(B, dtype=torch.bool)
                solved[target_of[conv]] = True
                rows = rows[~solved[target_of[rows]]]
        return q.T.reshape(B, S, J).numpy(), conv.reshape(B, S).numpy()

    def _fk_jacobian(self, q, jacobian: bool = True):
        """Flange rotation (3, 3, n), position (3, n) and geometric Jacobian (6, J, n) in the
        base frame for q (J, n)."""
        import torch

        J, n = q.shape
        c, sn = torch.cos(q), torch.sin(q)
        R0, p0 = self._o_R[0], self._o_p[0]
        R = torch.tensor(R0, dtype=q.dtype)[:, :, None].expand(3, 3, n)
        p = torch.tensor(p0, dtype=q.dtype)[:, None].expand(3, n)
        axes, points = [], []
        for j in range(J):
            if j:
                p = p + _rvec(R, self._o_p[j])
                R = _rmul(R, self._o_R[j])
            if jacobian:
                axes.append(_rvec(R, self._axes[j]))
                points.append(p)
            R = R + sn[j] * _rmul(R, self._K[j]) + (1 - c[j]) * _rmul(R, self._KK[j])
        p = p + _rvec(R, self._tail_p)
        R = _rmul(R, self._tail_R)
        if not jacobian:
            return R, p, None
        z = torch.stack(axes, dim=1)  # (3, J, n)
        d = p[:, None, :] - torch.stack(points, dim=1)
        Jv = torch.stack([z[1] * d[2] - z[2] * d[1], z[2] * d[0] - z[0] * d[2],
                          z[0] * d[1] - z[1] * d[0]])  # fmt: skip
        return R, p, torch.cat([Jv, z])


def _rmul(R, C):
    """R (3, 3, n) times a constant C (3, 3) of Python floats; zero entries cost nothing (a
    chain's fixed rotations and joint axes are mostly 0 and +-1)."""
    import torch

    return torch.stack([_combine(R[:, 0], R[:, 1], R[:, 2], C[0][k], C[1][k], C[2][k])
                        for k in range(3)], dim=1)  # fmt: skip


def _rvec(R, v):
    """R (3, 3, n) times a constant vector v (3,) -> (3, n)."""
    return _combine(R[:, 0], R[:, 1], R[:, 2], v[0], v[1], v[2])


def _combine(a, b, c, x: float, y: float, z: float):
    """a x + b y + c z, skipping zero coefficients."""
    out = None
    for t, w in ((a, x), (b, y), (c, z)):
        if w == 0.0:
            continue
        term = t if w == 1.0 else (-t if w == -1.0 else t * w)
        out = term if out is None else out + term
    return out if out is not None else a * 0.0


def _dls_step(Jac, e, lam2: float):
    """dq (J, n) = J^T (J J^T + lam2 I)^-1 e for Jac (6, J, n) and e (6, n), by a 6 x 6
    Cholesky factorisation written out over the rows."""
    import torch

    m = Jac.shape[0]
    A = [[None] * m for _ in range(m)]
    for i in range(m):
        for k in range(i + 1):
            A[i][k] = (Jac[i] * Jac[k]).sum(0) + (lam2 if i == k else 0.0)
    L = [[None] * m for _ in range(m)]
    for i in range(m):
        for k in range(i + 1):
            acc = A[i][k]
            for t in range(k):
                acc = acc - L[i][t] * L[k][t]
            L[i][k] = torch.sqrt(acc) if i == k else acc / L[k][k]
    y = [None] * m
    for i in range(m):  # L y = e
        acc = e[i]
        for t in range(i):
            acc = acc - L[i][t] * y[t]
        y[i] = acc / L[i][i]
    x = [None] * m
    for i in reversed(range(m)):  # L^T x = y
        acc = y[i]
        for t in range(i + 1, m):
            acc = acc - L[t][i] * x[t]
        x[i] = acc / L[i][i]
    return (Jac * torch.stack(x)[:, None, :]).sum(0)


def _rotation_error(R_target, R):
    """Rotation vector taking R to R_target, in the base frame, and its angle (rad).

    R_target, R : (3, 3, n) -> (3, n), (n,)
    """
    import torch

    # M = R_target R^T, entry by entry
    M = [[(R_target[i] * R[k]).sum(0) for k in range(3)] for i in range(3)]
    v = torch.stack([M[2][1] - M[1][2], M[0][2] - M[2][0], M[1][0] - M[0][1]]) / 2
    cos = ((M[0][0] + M[1][1] + M[2][2] - 1) / 2).clamp(-1.0, 1.0)
    sin = v.norm(dim=0)
    angle = torch.atan2(sin, cos)
    # angle / sin(angle), 1 for small angles; near pi the direction of v is kept at full angle
    scale = torch.where(sin > 1e-9, angle / sin.clamp_min(1e-9), torch.ones_like(sin))
    return v * scale, angle


def _nearest_poses(targets: np.ndarray, library: np.ndarray, k: int) -> np.ndarray:
    """(L, k) indices of the k poses of `library` (M, 4, 4) nearest to each of `targets`
    (L, 4, 4): position distance plus 0.1 m per unit of rotation difference (Frobenius)."""
    d = np.linalg.norm(targets[:, None, :3, 3] - library[None, :, :3, 3], axis=2)
    d += 0.1 * np.linalg.norm(
        (targets[:, None, :3, :3] - library[None, :, :3, :3]).reshape(len(targets), -1, 9), axis=2
    )
    return np.argsort(d, axis=1, kind="stable")[:, :k]
