"""Joint-space planning: OMPL RRT-Connect with an fcl validity checker; jerk-limited timing."""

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


def merge_collinear(path: np.ndarray, tol: float) -> np.ndarray:
    """The waypoints of a joint path without those within `tol` (rad, max norm) of the straight
    segment between the kept ones (Ramer-Douglas-Peucker): fewer stops for a timing that rests
    at each waypoint.

    path : (K, J) float -> (L, J) float, first and last kept
    """
    if len(path) <= 2:
        return path
    a, b = path[0], path[-1]
    d = b - a
    n2 = float(d @ d)
    f = np.clip((path - a) @ d / n2, 0.0, 1.0) if n2 > 0 else np.zeros(len(path))
    err = np.abs(path - (a + f[:, None] * d)).max(axis=1)
    i = int(np.argmax(err))
    if err[i] <= tol:
        return path[[0, -1]]
    left = merge_collinear(path[: i + 1], tol)
    return np.concatenate([left[:-1], merge_collinear(path[i:], tol)])


def time_parameterise(path: np.ndarray, vmax: np.ndarray, amax: np.ndarray, jmax: np.ndarray,
                      dt: float) -> tuple[np.ndarray, ...]:  # fmt: skip
    """Jerk-limited, time-optimal timing (ruckig) of a piecewise-linear joint path, at rest at
    each waypoint. Each segment is timed as its progress s in [0, 1] under the tightest of the
    joints' limits divided by their travel, so every sample lies on the straight segment (the
    path that was checked for collisions) and every joint keeps within its own limits.

    path : (K, J) float waypoints; vmax, amax, jmax : (J,) rad/s, rad/s^2, rad/s^3; dt : s
    returns times (P,) strictly increasing from 0, points, velocities, accelerations (P, J)
    """
    from ruckig import InputParameter, Result, Ruckig, Trajectory

    J = path.shape[1]
    otg, tr, inp = Ruckig(1), Trajectory(1), InputParameter(1)
    inp.current_position, inp.target_position = [0.0], [1.0]
    T, P, V, A = [np.zeros(1)], [path[:1]], [np.zeros((1, J))], [np.zeros((1, J))]
    t0 = 0.0
    for a, b in zip(path[:-1], path[1:], strict=True):
        d = b - a
        m = np.abs(d) > 1e-12
        if not m.any():
            continue
        inp.max_velocity = [float(np.min(vmax[m] / np.abs(d[m])))]
        inp.max_acceleration = [float(np.min(amax[m] / np.abs(d[m])))]
        inp.max_jerk = [float(np.min(jmax[m] / np.abs(d[m])))]
        if otg.calculate(inp, tr) not in (Result.Working, Result.Finished):
            raise ValueError(f"ruckig could not time the segment {a} -> {b}")
        n = max(1, int(np.ceil(tr.duration / dt)))
        ts = np.linspace(0.0, tr.duration, n + 1)[1:]
        sva = np.array([[x[0] for x in tr.at_time(float(t))] for t in ts])  # (n, 3)
        sva[-1] = [1.0, 0.0, 0.0]
        T.append(t0 + ts)
        P.append(a + sva[:, :1] * d)
        V.append(sva[:, 1:2] * d)
        A.append(sva[:, 2:3] * d)
        t0 += tr.duration
    return tuple(np.concatenate(x) for x in (T, P, V, A))


def dense(points: np.ndarray, times: np.ndarray, wc, tool_tcp: np.ndarray,
          s: RobotSettings = DEFAULT_SETTINGS) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """States between the samples (joint-linear) of a trajectory in workcell `wc`, at most
    `verify_joint_step` rad and about `verify_tcp_step` m of TCP travel apart, with their times:
    (Q (D, J), t (D,)). What `verify` checks, and what the motions' MF sweeps check."""
    tcp = (wc.arm.flange(points) @ tool_tcp)[:, :3, 3]
    gap = np.linalg.norm(np.diff(tcp, axis=0), axis=1)
    jgap = np.abs(np.diff(points, axis=0)).max(axis=1)
    # a joint-linear move's TCP path is no chord: the finer of the two steps, with a margin
    n = np.maximum(np.ceil(1.5 * gap / s.verify_tcp_step), np.ceil(jgap / s.verify_joint_step))
    Q, T = [points[:1]], [times[:1]]
    for i, k in enumerate(n.astype(int)):
        k = max(k, 1)
        f = np.arange(1, k + 1)[:, None] / k
        Q.append(points[i] + f * (points[i + 1] - points[i]))
        T.append(times[i] + f[:, 0] * (times[i + 1] - times[i]))
    return np.concatenate(Q), np.concatenate(T)
