"""Batched inverse kinematics with pytorch-kinematics: many targets x seeds in one solve."""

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
        returns q (B, J) float and ok (B,) bool
        """
        import pytorch_kinematics as pk
        import torch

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
        seeds = np.asarray(seeds, float)
        S, J = seeds.shape[-2], self.arm.dof
        q_all = np.broadcast_to(seeds, (B, S, J)).copy()
        good_all = np.zeros((B, S), bool)
        targets_t = torch.tensor(np.asarray(targets, float))
        active = np.arange(B)
        done = 0
        # rounds of a few iterations; a target leaves as soon as one of its seeds converged, the
        # others go on from where they are (pytorch-kinematics iterates every problem it holds)
        while active.size and done < self.s.ik_iterations:
            it = min(self.s.ik_round, self.s.ik_iterations - done)
            ik = pk.PseudoInverseIK(
                self.chain,
                max_iterations=it,
                num_retries=S,
                retry_configs=torch.tensor(q_all[0]),
                joint_limits=self.limits,
                pos_tolerance=self.s.ik_pos_tol,
                rot_tolerance=self.s.ik_rot_tol,
                early_stopping_any_converged=True,
                lm_damping=self.s.ik_damping,
                enforce_joint_limits=False,
                clamp_to_limits=True,
            )
            ik.initial_config = torch.tensor(q_all[active])
            with torch.no_grad():
                sol = ik.solve(pk.Transform3d(matrix=targets_t[active]))
            q = sol.solutions.numpy()
            inside = ((q >= self.arm.lower - 1e-9) & (q <= self.arm.upper + 1e-9)).all(axis=2)
            good = sol.converged.numpy() & inside
            q_all[active] = q
            good_all[active] = good
            active = active[~good.any(axis=1)]
            done += it
        ref = np.zeros(J) if prefer is None else prefer
        cost = np.where(good_all, np.linalg.norm(q_all - ref, axis=2), np.inf)
        best = np.argmin(cost, axis=1)
        return q_all[np.arange(B), best], good_all.any(axis=1)
