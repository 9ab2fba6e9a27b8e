"""Joint-space planning: OMPL RRT-Connect with an fcl validity checker, time parameterisation."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from dspstudio.core.robot.settings import DEFAULT_SETTINGS, RobotSettings

_SEEDED: list[int] = []


def _ompl():
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    return ob, og, ou


def seed_ompl(seed: int) -> None:
    """Seed OMPL's process-wide generator (possible once per process, before any planning)."""
    _, _, ou = _ompl()
    if not _SEEDED:
        ou.setLogLevel(ou.LogLevel.LOG_WARN)
        ou.RNG.setSeed(int(seed) + 1)  # OMPL reads seed 0 as "pick one at random"
        _SEEDED.append(seed)


def rrt_connect(valid: Callable[[np.ndarray], bool], start: np.ndarray, goal: np.ndarray,
                lower: np.ndarray, upper: np.ndarray,
                settings: RobotSettings = DEFAULT_SETTINGS) -> np.ndarray | None:  # fmt: skip
    """A simplified collision-free joint path start -> goal, or None when none was found in time.

    valid : the state-validity checker, q (J,) -> bool
    start, goal, lower, upper : (J,) float
    returns (K, J) float waypoints, start and goal included
    """
    ob, og, _ = _ompl()
    seed_ompl(settings.seed)
    J = len(start)
    if np.linalg.norm(goal - start) < 1e-9:
        return np.stack([start, goal])
    if not (valid(start) and valid(goal)):
        return None
    if straight_valid(valid, start, goal, settings.check_resolution):
        return np.stack([start, goal])
    space = ob.RealVectorStateSpace(J)
    b = ob.RealVectorBounds(J)
    for i in range(J):
        b.setLow(i, float(lower[i]))
        b.setHigh(i, float(upper[i]))
    space.setBounds(b)
    ss = og.SimpleSetup(space)
    buf = np.empty(J)

    def checker(s) -> bool:
        for i in range(J):
            buf[i] = s[i]
        return bool(valid(buf))

    ss.setStateValidityChecker(checker)
    si = ss.getSpaceInformation()
    extent = float(np.linalg.norm(upper - lower))
    si.setStateValidityCheckingResolution(settings.check_resolution / extent)
    a, g = space.allocState(), space.allocState()
    for i in range(J):
        a[i], g[i] = float(start[i]), float(goal[i])
    ss.setStartAndGoalStates(a, g)
    planner = og.RRTConnect(si)
    planner.setRange(settings.plan_range)
    ss.setPlanner(planner)
    if not ss.solve(settings.plan_time) or not ss.haveExactSolutionPath():
        return None
    ss.simplifySolution(settings.plan_time / 4)
    path = ss.getSolutionPath()
    return np.array([[path.getState(k)[i] for i in range(J)] for k in range(path.getStateCount())])


def densify(path: np.ndarray, step: float) -> np.ndarray:
    """States along a piecewise-linear joint path at most `step` (rad, max norm) apart.

    path : (K, J) float -> (P, J) float, the waypoints included
    """
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, int(np.ceil(np.abs(b - a).max() / step)))
        t = np.linspace(0, 1, n + 1)[1:, None]
        out.append(a + t * (b - a))
    return np.concatenate(out)


def straight_valid(valid: Callable[[np.ndarray], bool], a: np.ndarray, b: np.ndarray,
                   step: float) -> bool:  # fmt: skip
    """Whether every state of the straight joint segment a -> b (checked every `step`) is valid."""
    return all(valid(q) for q in densify(np.stack([a, b]), step)[1:])


def time_parameterise(path: np.ndarray, vmax: np.ndarray, amax: float,
                      dt: float) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Trapezoidal velocity profile along each segment, all joints synchronised, rest at waypoints.

    path : (K, J) float waypoints; vmax : (J,) rad/s; amax : rad/s^2; dt : sampling step, s
    returns times (P,) float, strictly increasing from 0, and points (P, J) float
    """
    times, points = [np.zeros(1)], [path[:1]]
    t0 = 0.0
    for a, b in zip(path[:-1], path[1:], strict=True):
        d = np.abs(b - a)
        if d.max() < 1e-12:
            continue
        # one trapezoid on the segment's progress s in [0, 1]: its speed and acceleration limits
        # are the tightest over the joints, so every joint keeps within its own
        moving = d > 1e-12
        sv = float(np.min(vmax[moving] / d[moving]))
        sa = float(np.min(amax / d[moving]))
        if sv * sv / sa >= 1.0:  # no cruise: a triangle profile
            ta = np.sqrt(1.0 / sa)
            sv = sa * ta
            T = 2 * ta
        else:
            ta = sv / sa
            T = 1.0 / sv + ta
        n = max(1, int(np.ceil(T / dt)))
        t = np.linspace(0, T, n + 1)[1:]
        acc = 0.5 * sa * np.minimum(t, ta) ** 2
        cruise = sv * np.clip(t - ta, 0, max(T - 2 * ta, 0))
        dec_t = np.clip(t - (T - ta), 0, ta)
        dec = sv * dec_t - 0.5 * sa * dec_t**2
        prog = np.clip(acc + cruise + dec, 0, 1)
        prog[-1] = 1.0
        times.append(t0 + t)
        points.append(a + prog[:, None] * (b - a))
        t0 += T
    return np.concatenate(times), np.concatenate(points)
