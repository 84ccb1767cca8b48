"""Collision-free joint paths with OMPL RRTConnect, soft waypoints and a dense final re-check.

Each segment first tries the straight joint-space line (checked densely, coarse rows first);
when it collides, the arm's joint space (bounds = the joint limits) is searched with OMPL's
RRTConnect, whose state validity checker is the scene's collision checker (arm, obstacles, the
grasped object held at a fixed angle in the gripper, with a safety margin), and the path is
shortened (vertex reduction, shortcuts). Every returned path is densely interpolated (no joint
moves more than ``resolution`` rad between consecutive rows) and every row has been re-checked
for limits and collisions: a path that fails the re-check is re-planned with finer motion
checks and never returned as a success. The same ``seed`` gives the same path
(``ompl.util.RNG.setSeed`` before each planner is made, seeded IK).

Example::

    scene = load_scene("exp2")
    checker = scene.collision_checker(robot)
    res = plan_path(robot, checker, scene.start.q, scene.goal.pose, object_angle=scene.theta0)
    res.q, res.positions, res.planning_time, res.collision_share

Soft waypoints (paper sec. V-B.2): ``plan_path(..., waypoints=[Pw])`` plans start -> Pw -> goal
in parts and joins them. A waypoint whose IK, collision check or planning fails is *reported* in
``PathResult.waypoints`` rather than raised, so the caller can try another one:

* ``on_waypoint_failure="skip"`` (default): the failing waypoint is dropped and the planner goes
  directly to the next point; the result's status is ``PathStatus.WAYPOINT_SKIPPED``
  (``"waypoint_skipped"``).
* ``on_waypoint_failure="return"``: planning stops at once and the result has status
  ``PathStatus.WAYPOINT_FAILED`` (``"waypoint_failed"``) and an empty path (0 rows).

The results and their status codes (``str`` enums) are in :mod:`jaxpivot.path.records`.

:func:`check_waypoint` answers "can this waypoint be used?" cheaply (IK + one collision check,
no planning). Straight Cartesian segments are in :mod:`jaxpivot.path.cartesian`; the checks shared
by both (limits + collisions with counters, IK of pose targets, dense paths) in
:mod:`jaxpivot.path.check`.

OMPL objects live only inside functions (module-level nanobind objects leak at exit). OMPL's
console output is silenced unless ``verbose=True``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from jaxpivot.errors import (
    GoalInCollisionError,
    InvalidInputError,
    NoPathFoundError,
    PlanningError,
    StartInCollisionError,
    UnreachablePoseError,
)
from jaxpivot.path.check import TimedChecker, densify, resolve_target, verify_path
from jaxpivot.path.records import PathResult, PathStatus, WaypointResult, WaypointStatus

__all__ = ["PathResult", "PathStatus", "WaypointResult", "WaypointStatus", "plan_path",
           "check_waypoint"]


def _result(q, positions, status, waypoints, vias, t0, check) -> PathResult:
    return PathResult(q, positions, status, tuple(waypoints), tuple(vias),
                      time.perf_counter() - t0, check.time, check.count, check.ik_time,
                      check.replans)


def _try_waypoint(robot, check, waypoint, index, q_seed, n_seeds, seed) -> WaypointResult:
    try:
        q = resolve_target(robot, check, waypoint, q_seed=q_seed, n_seeds=n_seeds, seed=seed,
                           what="waypoint")
    except UnreachablePoseError as e:
        return WaypointResult(index, WaypointStatus.UNREACHABLE, None, str(e))
    except GoalInCollisionError as e:
        return WaypointResult(index, WaypointStatus.IN_COLLISION, None, str(e))
    return WaypointResult(index, WaypointStatus.USED, q, "")


def check_waypoint(robot, checker, waypoint, *, q_seed=None, object_angle=None,
                   n_seeds: int = 4, seed: int = 1) -> WaypointResult:
    """Can this waypoint be used? IK (for a pose) plus collision checks; no planning.

    Args:
        waypoint: joint vector (n,) in rad or 4x4 gripper pose in the base frame (m).
        q_seed: IK seed (n,), e.g. the start configuration.
        object_angle: object angle in the gripper, rad (None: without the object).
        n_seeds, seed: IK attempts and their seed.

    Returns:
        :class:`WaypointResult` (index 0) with status ``WaypointStatus.USED`` (``"used"``:
        usable; ``q`` is the joint vector), ``UNREACHABLE`` or ``IN_COLLISION``; about 1-40 ms
        (IK).

    Example::

        if check_waypoint(robot, checker, Pw, q_seed=q0, object_angle=theta0).status == "used":
            res = plan_path(robot, checker, q0, Pf, waypoints=[Pw], object_angle=theta0)
    """
    check = TimedChecker(robot, checker, object_angle)
    return _try_waypoint(robot, check, waypoint, 0, q_seed, n_seeds, seed)


def _ompl_segment(robot, check, q_a, q_b, *, time_limit, simplify, motion_resolution):
    """RRTConnect from q_a to q_b; returns (sparse path (k, n) or None, OMPL status text).

    Simplification: vertex reduction, collapse of close vertices, partial shortcuts, vertex
    reduction again (a few ms; OMPL's ``simplifyMax`` costs 5-10x more for the same length).
    """
    import ompl.base as ob
    import ompl.geometric as og

    n = robot.nq
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(robot.lower[i]))
        bounds.setHigh(i, float(robot.upper[i]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(lambda s: check.free(s[0:n]))
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(motion_resolution / space.getMaximumExtent())
    start, goal = space.allocState(), space.allocState()
    start[0:n] = [float(v) for v in q_a]
    goal[0:n] = [float(v) for v in q_b]
    ss.setStartAndGoalStates(start, goal)
    ss.setPlanner(og.RRTConnect(si))
    status = ss.solve(float(time_limit))
    if not ss.haveExactSolutionPath():
        return None, str(status)
    p = ss.getSolutionPath()
    if simplify:
        ps = og.PathSimplifier(si)
        ps.reduceVertices(p)
        ps.collapseCloseVertices(p)
        ps.partialShortcutPath(p)
        ps.reduceVertices(p)
    return np.array([p.getState(i)[0:n] for i in range(p.getStateCount())]), str(status)


class _Quiet:
    """Silence OMPL's logging inside a ``with`` block (restores the previous level)."""

    def __init__(self, verbose: bool):
        self.verbose = verbose

    def __enter__(self):
        import ompl.util as ou

        self.prev = ou.getLogLevel()
        ou.setLogLevel(ou.LOG_INFO if self.verbose else ou.LOG_NONE)
        return self

    def __exit__(self, *exc):
        import ompl.util as ou

        ou.setLogLevel(self.prev)
        return False


def _plan_dense(robot, check, q_a, q_b, *, time_limit, seed, simplify, resolution,
                motion_resolution, retries, try_direct):
    """One segment q_a -> q_b as a dense, re-checked path (N, n); re-plans on a failed check."""
    import ompl.util as ou

    if np.max(np.abs(q_b - q_a)) == 0.0:
        return q_a[None, :].copy()
    if try_direct:
        dense = densify(np.stack([q_a, q_b]), resolution)
        if verify_path(robot, check, dense, max_step=resolution, stride=16) is None:
            return dense
    for attempt in range(retries + 1):
        level = ou.getLogLevel()
        ou.setLogLevel(ou.LOG_NONE)  # re-seeding after the first plan logs a spurious error
        ou.RNG.setSeed(int(seed) + 7919 * attempt)
        ou.setLogLevel(level)
        sparse, status = _ompl_segment(robot, check, q_a, q_b, time_limit=time_limit,
                                       simplify=simplify, motion_resolution=motion_resolution)
        if sparse is None:
            raise NoPathFoundError(
                f"RRTConnect found no path within time_limit={time_limit} s (status: {status}) "
                f"from {np.round(q_a, 3).tolist()} to {np.round(q_b, 3).tolist()} rad; raise "
                "the time limit, or check that the goal is not enclosed by obstacles")
        sparse[0], sparse[-1] = q_a, q_b
        dense = densify(sparse, resolution)
        if verify_path(robot, check, dense, max_step=resolution, stride=16) is None:
            return dense
        check.replans += 1
        motion_resolution *= 0.5  # the discrete motion checks missed a contact: check finer
    raise PlanningError(
        f"every planned path failed the dense re-check ({retries + 1} attempts, last motion "
        f"resolution {motion_resolution * 2:.3g} rad); try a larger collision margin")


def _check_options(on_waypoint_failure, seed, time_limit, resolution, motion_resolution):
    if on_waypoint_failure not in ("skip", "return"):
        raise InvalidInputError(
            f"on_waypoint_failure must be 'skip' or 'return', got {on_waypoint_failure!r}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 1:
        raise InvalidInputError(f"seed must be an integer >= 1 (OMPL ignores 0), got {seed!r}")
    for name, v in (("time_limit", time_limit), ("resolution", resolution),
                    ("motion_resolution", motion_resolution)):
        if not (np.isfinite(v) and v > 0):
            raise InvalidInputError(f"{name} must be > 0, got {v!r}")


class _Legs(NamedTuple):
    """The path from the start through the usable waypoints, in dense pieces."""

    pieces: list[np.ndarray]  # dense joint paths (k, n), rad; the first row only in the first
    vias: list[int]  # row of the joined path at each used waypoint
    results: list[WaypointResult]  # one per waypoint given
    status: PathStatus  # OK, WAYPOINT_SKIPPED, or WAYPOINT_FAILED (stopped: no path)
    q_end: np.ndarray  # where the last piece ends (the start if none), rad, (n,)


def _via_waypoints(robot, check, q_start, waypoints, *, n_ik_seeds, seed, stop_on_failure,
                   opts) -> _Legs:
    """Plan start -> each waypoint in turn; a failing waypoint is skipped, or stops planning."""
    results: list[WaypointResult] = []
    pieces: list[np.ndarray] = []
    vias: list[int] = []
    q_here, status = q_start, PathStatus.OK
    for i, w in enumerate(waypoints):
        wr = _try_waypoint(robot, check, w, i, q_here, n_ik_seeds, seed)
        if wr.status == WaypointStatus.USED:
            try:
                seg = _plan_dense(robot, check, q_here, wr.q, seed=seed + 1 + i, **opts)
            except (NoPathFoundError, PlanningError) as e:
                wr = WaypointResult(i, WaypointStatus.NO_PATH, wr.q, str(e))
        results.append(wr)
        if wr.status != WaypointStatus.USED:
            status = PathStatus.WAYPOINT_SKIPPED
            if stop_on_failure:
                results += [WaypointResult(j, WaypointStatus.NOT_TRIED, None)
                            for j in range(i + 1, len(waypoints))]
                return _Legs(pieces, vias, results, PathStatus.WAYPOINT_FAILED, q_here)
            continue
        pieces.append(seg if not pieces else seg[1:])
        vias.append(sum(len(p) for p in pieces) - 1)
        q_here = wr.q
    return _Legs(pieces, vias, results, status, q_here)


def plan_path(robot, checker, start, goal, *, waypoints: Sequence = (), object_angle=None,
              time_limit: float = 1.0, seed: int = 1, simplify: bool = True,
              resolution: float = 0.01, motion_resolution: float = 0.1, n_ik_seeds: int = 8,
              on_waypoint_failure: str = "skip", retries: int = 2, try_direct: bool = True,
              verbose: bool = False) -> PathResult:
    """Plan a collision-free joint path from ``start`` to ``goal`` through soft waypoints.

    Args:
        robot: a ``jaxpivot.arm.robot`` model (``nq``, ``lower``, ``upper``, ``neutral``, ``ik``,
            ``gripper_pose``).
        checker: ``robot.collision_checker(...)`` for the scene (``is_free``, ``colliding_pairs``).
        start: start joint vector (n,), rad (a 4x4 gripper pose is also accepted, via IK).
        goal: goal joint vector (n,) or 4x4 gripper pose in the base frame (m).
        waypoints: soft waypoints, each a joint vector or a 4x4 pose, visited in order.
        object_angle: angle of the grasped object in the gripper, rad (None: the object is
            not checked).
        time_limit: RRTConnect time per segment (start -> waypoint, ..., -> goal), s.
        seed: OMPL and IK seed (int >= 1); the same seed gives the same path.
        simplify: shorten the RRTConnect path (OMPL PathSimplifier: vertex reduction,
            partial shortcuts).
        resolution: largest joint step between returned (and re-checked) rows, rad.
        motion_resolution: joint-space step of OMPL's own motion checks while planning, rad.
        n_ik_seeds: IK attempts per pose target.
        on_waypoint_failure: ``"skip"`` or ``"return"`` (see the module docstring).
        retries: re-plans of a segment whose dense re-check fails before giving up.
        try_direct: first check the straight joint-space segment (densely); plan with
            RRTConnect only when it collides.
        verbose: let OMPL print its log.

    Returns:
        :class:`PathResult` (``q`` (N, n) rad; ``positions`` (N, 3) m; statuses; timings).

    Raises:
        StartInCollisionError: the start collides or leaves the joint limits.
        UnreachablePoseError: the goal pose has no IK solution.
        GoalInCollisionError: the goal (or every IK solution of it) collides or leaves limits.
        NoPathFoundError: no path to the goal within ``time_limit``.
        PlanningError: planned paths keep failing the dense re-check.
    """
    t0 = time.perf_counter()
    _check_options(on_waypoint_failure, seed, time_limit, resolution, motion_resolution)
    check = TimedChecker(robot, checker, object_angle)
    try:
        q_start = resolve_target(robot, check, start, n_seeds=n_ik_seeds, seed=seed,
                                 what="start")
    except GoalInCollisionError as e:
        raise StartInCollisionError(str(e)) from None
    q_goal = resolve_target(robot, check, goal, q_seed=q_start, n_seeds=n_ik_seeds, seed=seed)
    opts = dict(time_limit=time_limit, simplify=simplify, resolution=resolution,
                motion_resolution=motion_resolution, retries=retries, try_direct=try_direct)
    with _Quiet(verbose):
        legs = _via_waypoints(robot, check, q_start, waypoints, n_ik_seeds=n_ik_seeds, seed=seed,
                              stop_on_failure=on_waypoint_failure == "return", opts=opts)
        if legs.status == PathStatus.WAYPOINT_FAILED:
            return _result(np.zeros((0, robot.nq)), np.zeros((0, 3)), legs.status,
                           legs.results, (), t0, check)
        seg = _plan_dense(robot, check, legs.q_end, q_goal, seed=seed, **opts)
    q_path = np.vstack(legs.pieces + [seg if not legs.pieces else seg[1:]])
    positions = np.array([robot.gripper_pose(q)[:3, 3] for q in q_path])
    return _result(q_path, positions, legs.status, legs.results, legs.vias, t0, check)
