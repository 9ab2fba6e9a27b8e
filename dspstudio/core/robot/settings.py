"""Every tolerance and default of the robot stage, in one settings object stored with results."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields


@dataclass(frozen=True)
class RobotSettings:
    """Defaults of tool assignment, contact sampling, IK, planning and feasibility (SI units)."""

    # tool assignment
    grip_clearance: float = 0.005  # opening margin beyond the part width, m
    long_part_ratio: float = 3.0  # longest extent / finger length beyond which long fingers help
    thread_fit: float = 0.0008  # a wrench fits a thread up to its nominal size plus this, m
    socket_fit: float = 0.0006  # a socket fits a nut whose across-flats is within this, m
    flat_normal_tol: float = 0.02  # 1 - cos(angle) below which two faces are coplanar
    flat_offset_tol: float = 0.0003  # plane offset below which two faces are coplanar, m
    thread_sections: tuple[float, ...] = (
        0.55,
        0.7,
        0.85,
    )  # shank cuts, fraction from the head
    # contacts
    grasp_samples: int = 24  # antipodal pairs sampled per part
    suction_samples: int = 8  # cup centres per flat patch
    wrench_samples: int = 4  # wrench rotations about the screw axis
    wrench_engagement: float = 0.0015  # depth the bit or socket reaches past the head top, m
    grasp_approaches: int = 4  # approach directions about the closing axis per finger pair
    antipodal_cos: float = 0.94  # |n1 . n2| at least this for an antipodal pair
    friction_cone: float = 30.0  # deg, finger force off the surface normal that still holds
    contact_margin: float = 0.0005  # tool-vs-own-part clearance that counts as collision, m
    pre_contact: float = 0.08  # pre-contact stand-off along the approach, m
    # IK
    ik_seeds: int = 8
    ik_iterations: int = 30
    ik_round: int = 5  # iterations per round; converged targets leave after each round
    ik_pos_tol: float = 0.0005  # m: a grasp, not an approach
    ik_rot_tol: float = 0.0087  # rad (0.5 deg)
    ik_damping: float = 0.02  # lambda of the damped least-squares step
    ik_max_step: float = 0.5  # rad, largest joint change of one step
    ik_first_seeds: int = 2  # seeds every target starts from (the first is home)
    ik_warm_seeds: int = 4  # then the solutions of the nearest solved targets of the batch
    # planning
    # RRT-Connect and path simplification stop after a number of steps, never after a time: a
    # clock makes the result depend on the machine's load
    plan_steps: int = 400  # RRT-Connect iterations per query (AS1 needs up to ~270)
    simplify_steps: int = 100  # checks of the path simplifier per query (AS1 converges in <80)
    plan_range: float = 0.3  # rad, RRT step
    check_resolution: float = 0.02  # rad, joint-space segment check step
    withdraw: float = 0.12  # straight withdrawal distance at least, m
    # and farther, until the part has passed every part it touches at rest (a rod out of its
    # holes), then this much more, at most `withdraw_max`
    withdraw_clear: float = 0.01
    withdraw_max: float = 0.3
    withdraw_probe: float = 0.002  # m between the tool's checks along the withdrawal
    line_step: float = 0.01  # m between IK waypoints of the straight approach and withdrawal
    withdraw_steps: int = 8
    # timing (ruckig, jerk-limited): fractions of the workcell's published joint limits
    velocity_scale: float = 0.5
    acceleration_scale: float = 0.3
    jerk_scale: float = 0.1
    time_step: float = 0.05  # s, sampling of the time-parameterised trajectory
    merge_tolerance: float = 0.002  # rad: waypoints this close to the chord of their neighbours go
    # verification (and the sweeps of MF and the carried part): states at most this far apart
    verify_tcp_step: float = 0.001  # m of tool travel
    verify_joint_step: float = 0.01  # rad of joint motion
    limit_tolerance: float = 1e-6  # relative excess over a limit that still passes
    max_motions_per_part: int = 6  # best (contact, slot) motions kept per part
    max_tries_per_part: int = 18  # candidates planned at most per part
    # other tools tried, in turn, for a part its own tool finds no motion for (a plate too
    # narrow for the cup is gripped, a screw no driver reaches is gripped at its head)
    fallback_tools: int = 2
    seed: int = 0

    def as_dict(self) -> dict:
        """The settings as a JSON-ready dict (tuples become lists)."""
        d = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_dict(cls, d: dict) -> RobotSettings:
        """Settings from a dict; unknown keys are ignored, lists become tuples."""
        names = {f.name for f in fields(cls)}
        kw = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items() if k in names}
        return cls(**kw)


DEFAULT_SETTINGS = RobotSettings()
