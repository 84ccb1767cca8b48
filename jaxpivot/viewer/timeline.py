"""The replay's frames: where the arm, the pivot point and the object are at each key time.

:func:`sample_timeline` turns a :class:`jaxpivot.viewer.source.PlanSource` into a
:class:`Timeline` on the plan clock, from 0 to a little after everything is at rest. Key times
are every ``1 / fps`` s plus every ``SWING_DT`` s while an object swings (a braking release
lasts about 0.1 s); the browser interpolates between them.

At a time t the arm follows the latest segment that has started (at rest at its end pose
until the next one starts). The object is fixed in the grip at the segment's angle while it
is carried, follows the predicted θ(t) from the release on, and stays at its last predicted
angle once at rest, until the next segment carries it at that segment's angle. A MuJoCo
replay's object follows its replayed θ(t) from the start of its pivot's segment until the
next segment starts (NaN elsewhere: not drawn).

Frames: poses (4, 4) in the robot base frame, m; θ in rad about the plane frame's z axis.
"""

from __future__ import annotations

import dataclasses
import enum

import numpy as np

SWING_DT = 0.004
"""Key spacing while an object swings, s."""
HOLD = 0.5
"""Time shown after everything is at rest, s."""


class Phase(enum.IntEnum):
    """What the object does at a key time: carried in the grip, swinging, or at rest after a
    pivot (before the next segment grips it)."""

    CARRIED = 0
    SWINGING = 1
    AT_REST = 2


@dataclasses.dataclass(frozen=True, eq=False)
class Timeline:
    """Key frames of the replay (M key times).

    Attributes:
        t: key times on the plan clock, (M,) s, increasing, from 0.
        q: the arm's joint vector, (M, n) rad.
        theta: the object's predicted angle in the plane frame, (M,) rad.
        phase: :class:`Phase` per key time, (M,) int.
        plane: the plane frame (origin = pivot point) in the base frame, (M, 4, 4) m.
        replay_theta: the MuJoCo replay's object angle, (M,) rad, NaN where none is drawn.
    """

    t: np.ndarray
    q: np.ndarray
    theta: np.ndarray
    phase: np.ndarray
    plane: np.ndarray
    replay_theta: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    @property
    def pivot_path(self) -> np.ndarray:
        """The pivot point's positions, (M, 3) m, base frame."""
        return self.plane[:, :3, 3]


def key_times(src, fps: float) -> np.ndarray:
    """Every ``1 / fps`` s from 0 to ``src.t_end + HOLD``, each segment's start and end, and
    every ``SWING_DT`` s during each swing; sorted, unique (to 1 µs)."""
    t_end = src.t_end + HOLD
    parts = [np.arange(0.0, t_end, 1.0 / fps), [t_end]]
    for s in src.segments:
        parts.append([s.t_start, s.t_end])
    for p in src.pivots:
        a, b = p.t_release, float(p.swing_t[-1])
        parts.append(np.arange(a, b, SWING_DT))
        parts.append([a, b])
    t = np.concatenate([np.asarray(x, float) for x in parts])
    t = np.unique(np.round(t[(t >= 0.0) & (t <= t_end)], 6))
    return t


def _segment_index(src, t: np.ndarray) -> np.ndarray:
    """Per time, the latest segment that has started (segment 0 before the first)."""
    starts = np.array([s.t_start for s in src.segments])
    return np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(starts) - 1)


def sample_timeline(src, robot, *, fps: float = 50.0) -> Timeline:
    """The :class:`Timeline` of a :class:`jaxpivot.viewer.source.PlanSource` for ``robot``
    (a :class:`jaxpivot.arm.robot.Robot`), keys every ``1 / fps`` s and denser in swings."""
    t = key_times(src, float(fps))
    seg_of = _segment_index(src, t)
    n = len(src.segments[0].trajectory.q[0])
    q = np.empty((len(t), n))
    theta = np.empty(len(t))
    phase = np.full(len(t), int(Phase.CARRIED))
    pivot_of = {p.segment: p for p in src.pivots}
    for k, seg in enumerate(src.segments):
        idx = np.flatnonzero(seg_of == k)
        if len(idx) == 0:
            continue
        local = np.clip(t[idx] - seg.t_start, 0.0, float(seg.trajectory.duration))
        q[idx] = seg.trajectory.sample(local)[0]
        theta[idx] = seg.object_angle
        piv = pivot_of.get(k)
        if piv is not None:
            after = t[idx] >= piv.t_release
            theta[idx[after]] = np.interp(t[idx[after]], piv.swing_t, piv.swing_theta)
            phase[idx[after]] = np.where(t[idx[after]] <= piv.swing_t[-1], int(Phase.SWINGING),
                                         int(Phase.AT_REST))  # fmt: skip
    plane = np.array([robot.plane_frame(qi) for qi in q])
    return Timeline(t, q, theta, phase, plane, _replay_angles(src, t, seg_of))


def _replay_angles(src, t: np.ndarray, seg_of: np.ndarray) -> np.ndarray:
    out = np.full(len(t), np.nan)
    for tr in src.replay:
        idx = np.flatnonzero(seg_of == tr.segment)
        out[idx] = np.interp(t[idx], tr.t, tr.theta)
    return out


def object_poses(plane: np.ndarray, theta: np.ndarray, shape) -> np.ndarray:
    """The object box's centre poses (M, 4, 4) in the base frame, for plane frames (M, 4, 4)
    and angles θ (M,) rad; ``shape`` a :class:`jaxpivot.arm.collision.ObjectShape`."""
    local = np.array([shape.placement_in_plane(float(th)) for th in np.nan_to_num(theta)])
    return plane @ local
