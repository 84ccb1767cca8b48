"""Valid configurations and dense joint paths: the checks shared by the path planners.

* :class:`TimedChecker` wraps a scene's collision checker (``checker.is_free(q, object_angle)``)
  with the joint limits, a call counter and a stopwatch, and explains invalid configurations.
* :func:`resolve_target` turns a target given as a joint vector (n,) or a 4x4 gripper pose into
  a valid joint vector (IK from several seeds).
* :func:`densify` and :func:`verify_path` make and re-check dense joint paths: no joint moves
  more than ``max_step`` rad between consecutive rows, every row within limits and free.

Joint vectors are in rad, shape (n,); poses are (4, 4) gripper poses in the robot base frame (m).
"""

from __future__ import annotations

import time

import numpy as np

from jaxpivot.errors import GoalInCollisionError, InvalidInputError, UnreachablePoseError

__all__ = ["TimedChecker", "resolve_target", "densify", "verify_path"]


class TimedChecker:
    """Limits + collision check of one configuration, with counters.

    Args:
        robot: the arm (``lower``, ``upper``, ``joint_names``).
        checker: the scene's ``robot.collision_checker(...)``.
        object_angle: angle of the grasped object in the gripper, rad; None checks without it.

    Attributes: ``time`` (s spent in checks), ``count`` (number of checks), ``ik_time`` (s spent
    in IK by :func:`resolve_target`), ``replans`` (re-plans after a failed dense re-check).
    """

    def __init__(self, robot, checker, object_angle=None):
        self.robot, self.checker, self.object_angle = robot, checker, object_angle
        self.lower = np.asarray(robot.lower, dtype=float)
        self.upper = np.asarray(robot.upper, dtype=float)
        self.time = 0.0
        self.count = 0
        self.ik_time = 0.0
        self.replans = 0

    def __call__(self, q) -> bool:
        """True when q (n,) is within the joint limits and collision-free."""
        q = np.asarray(q, dtype=float)
        if not (np.all(q >= self.lower) and np.all(q <= self.upper)):
            return False
        return self.free(q)

    def free(self, q) -> bool:
        """Collision-free only (for states known to be within limits)."""
        t0 = time.perf_counter()
        ok = bool(self.checker.is_free(q, object_angle=self.object_angle))
        self.time += time.perf_counter() - t0
        self.count += 1
        return ok

    def why(self, q) -> str:
        """Human-readable reason why q is invalid ("" when it is valid): the joints outside
        their limits, or the colliding pairs: self-collisions (robot links, or the grasped object
        and a robot link) named apart from the pairs with an obstacle (within the margin)."""
        q = np.asarray(q, dtype=float)
        bad = np.flatnonzero((q < self.lower) | (q > self.upper))
        if bad.size:
            names = getattr(self.robot, "joint_names", None)
            return "outside the joint limits: " + ", ".join(
                f"{names[i] if names else i} = {q[i]:.4f} not in [{self.lower[i]:.4f}, "
                f"{self.upper[i]:.4f}] rad" for i in bad)
        pairs = self.checker.colliding_pairs(q, object_angle=self.object_angle)
        if not pairs:
            return ""
        is_self = getattr(self.checker, "is_self_pair", None)  # duck-typed checkers: unlabelled
        own = [p for p in pairs if is_self is not None and is_self(p)]
        scene = [p for p in pairs if p not in own]
        parts = [f"in self-collision: {', '.join(f'{a}-{b}' for a, b in own[:6])}"] if own else []
        if scene:
            parts.append("with the scene (margin included): "
                         + ", ".join(f"{a}-{b}" for a, b in scene[:6]))
        return "collides " + "; ".join(parts)


def as_target(robot, target, what: str) -> tuple[str, np.ndarray]:
    """("q", (n,)) or ("pose", (4, 4)) for a target; InvalidInputError otherwise."""
    a = np.asarray(target, dtype=float)
    if a.shape == (robot.nq,):
        kind = "q"
    elif a.shape == (4, 4):
        kind = "pose"
    else:
        raise InvalidInputError(f"{what} must be a joint vector of shape ({robot.nq},) or a 4x4 "
                                f"gripper pose, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InvalidInputError(f"{what} contains NaN or inf: {a.tolist()}")
    return kind, a


def _ik_candidates(robot, pose, q_seed, n_seeds: int, seed: int):
    """IK solutions (n,) from up to ``n_seeds`` calls of ``robot.ik``.

    The first call starts at ``q_seed`` (or ``robot.neutral``) with a few random restarts; the
    next ones at ``robot.neutral`` and at random configurations (``np.random`` seeded by
    ``seed``): reproducible, and distinct solutions can appear.
    """
    rng = np.random.default_rng(seed)
    for k in range(n_seeds):
        if k == 0:
            start, restarts = (robot.neutral if q_seed is None else q_seed), 8
        elif k == 1 and q_seed is not None:
            start, restarts = robot.neutral, 2
        else:
            start, restarts = rng.uniform(robot.lower, robot.upper), 2
        try:
            yield robot.ik(pose, q_seed=np.asarray(start, dtype=float), seed=seed + k,
                           restarts=restarts)
        except UnreachablePoseError:
            continue


def resolve_target(robot, check: TimedChecker, target, *, q_seed=None, n_seeds: int = 8,
                   seed: int = 1, what: str = "goal") -> np.ndarray:
    """A valid joint vector (n,) for a target given as joints (n,) or a 4x4 gripper pose.

    For a pose, IK is tried from ``q_seed``, then ``robot.neutral``, then random seeds; the
    first solution within limits and collision-free is returned (so the solution, and a path
    to it, can depend on ``seed`` when IK from ``q_seed`` does not converge).

    Raises:
        UnreachablePoseError: no IK solution (pose targets only).
        GoalInCollisionError: the joint vector, or every IK solution, collides or leaves limits.
    """
    kind, a = as_target(robot, target, what)
    if kind == "q":
        if not check(a):
            raise GoalInCollisionError(f"{what} configuration {np.round(a, 4).tolist()} is "
                                       f"invalid: {check.why(a)}")
        return a.copy()
    t0 = time.perf_counter()
    found = None
    try:
        for q in _ik_candidates(robot, a, q_seed, n_seeds, seed):
            if check(q):
                return np.asarray(q, dtype=float)
            found = q
    finally:
        check.ik_time += time.perf_counter() - t0
    if found is None:
        raise UnreachablePoseError(
            f"{what} pose is unreachable: IK failed from {n_seeds} seeds; gripper position "
            f"{a[:3, 3].round(4).tolist()} m in the base frame")
    raise GoalInCollisionError(
        f"{what} pose is reachable but every IK solution from {n_seeds} seeds is invalid; "
        f"last one {check.why(found)}")


def densify(path, max_step: float) -> np.ndarray:
    """Linear interpolation of a joint path (k, n) so that no joint moves more than
    ``max_step`` rad between consecutive rows; the given rows are kept. Returns (N, n)."""
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return path.copy()
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:], strict=True):
        m = max(1, int(np.ceil(np.max(np.abs(b - a)) / max_step - 1e-9)))
        t = (np.arange(1, m + 1) / m)[:, None]
        seg = a + t * (b - a)
        seg[-1] = b  # the given rows exactly
        out.append(seg)
    return np.vstack(out)


def verify_path(robot, checker, q_path, *, object_angle=None, max_step: float = 0.01,
                stride: int = 1):
    """Index of an invalid row of a dense joint path (N, n), or None when every row is valid.

    A row is invalid when it leaves the joint limits, collides (with the checker's margin) or
    is more than ``max_step`` rad (any joint) from the previous row. ``checker`` is a scene
    checker or a :class:`TimedChecker` (then ``object_angle`` is the one it holds).
    ``stride`` > 1 checks every stride-th row first, then the others: the same verdict, found
    sooner on a colliding path (the index is then not necessarily the first invalid row).
    """
    check = checker if isinstance(checker, TimedChecker) else TimedChecker(
        robot, checker, object_angle)
    q_path = np.asarray(q_path, dtype=float)
    bad = ~np.all((q_path >= check.lower) & (q_path <= check.upper), axis=1)
    if len(q_path) > 1:
        bad[1:] |= np.max(np.abs(np.diff(q_path, axis=0)), axis=1) > max_step * (1 + 1e-9)
    if bad.any():
        return int(np.argmax(bad))
    stride = max(1, int(stride))
    order = np.arange(len(q_path))
    if stride > 1:
        order = np.concatenate([order[::stride], np.delete(order, np.s_[::stride])])
    for i in order:
        if not check.free(q_path[i]):
            return int(i)
    return None
