"""Joint-space planning: OMPL RRT-Connect with an fcl validity checker, time parameterisation."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from dspstudio.core.robot.settings import DEFAULT_SETTINGS, RobotSettings


def _ompl():
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    return ob, og, ou


def query_seed(seed: int, key: tuple[int, ...]) -> int:
    """OMPL's seed for one planning query: derived from the run seed and the query's identity.

    Never 0, which OMPL reads as "pick one at random".
    """
    return int(np.random.SeedSequence([int(seed), *map(int, key)]).generate_state(1)[0]) or 1


def seed_ompl(seed: int) -> None:
    """Restart OMPL's process-wide seed generator, so the planner, sampler and simplifier made
    next draw the same numbers whatever ran before in this process (another part, another chunk).
    """
    _, _, ou = _ompl()
    ou.setLogLevel(ou.LogLevel.LOG_NONE)  # a re-seed is reported as an error; it is intended
    ou.RNG.setSeed(seed)
    ou.setLogLevel(ou.LogLevel.LOG_WARN)


def _steps(n: int):
    """A termination condition that stops after n checks: a step budget, not a clock, so the
    same query finds the same path however loaded the machine is."""
    ob, _, _ = _ompl()
    left = [int(n)]

    def stop() -> bool:
        left[0] -= 1
        return left[0] < 0

    return ob.PlannerTerminationCondition(stop)


def rrt_connect(valid: Callable[[np.ndarray], bool], start: np.ndarray, goal: np.ndarray,
                lower: np.ndarray, upper: np.ndarray,
                settings: RobotSettings = DEFAULT_SETTINGS,
                key: tuple[int, ...] = ()) -> np.ndarray | None:  # fmt: skip
    """A simplified collision-free joint path start -> goal, or None when none was found within
    `settings.plan_steps` RRT-Connect iterations.

    Repeatable: OMPL is seeded from `settings.seed` and `key`, the query's identity (e.g. part,
    slot, contact, leg), so the same query gives the same path in any process, in any order.

    valid : the state-validity checker, q (J,) -> bool
    start, goal, lower, upper : (J,) float
    returns (K, J) float waypoints, start and goal included
    """
    ob, og, _ = _ompl()
    J = len(start)
    if np.linalg.norm(goal - start) < 1e-9:
        return np.stack([start, goal])
    if not (valid(start) and valid(goal)):
        return None
    if straight_valid(valid, start, goal, settings.check_resolution):
        return np.stack([start, goal])
    seed_ompl(query_seed(settings.seed, key))  # before any OMPL object of this query exists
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
    if not ss.solve(_steps(settings.plan_steps)) or not ss.haveExactSolutionPath():
        return None
    ss.simplifySolution(_steps(settings.simplify_steps))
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
