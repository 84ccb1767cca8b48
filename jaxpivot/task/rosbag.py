"""A plan as a ROS 2 bag (rosbag2) that a ROS stack can play: :func:`write_rosbag`.

Written with the pure-Python ``rosbags`` package (no ROS install needed; extra
``jaxpivot[ros]``), as a rosbag2 folder (``metadata.yaml`` + an SQLite3 file, bag format 8)
that ``ros2 bag play`` and ``rosbags.highlevel.AnyReader`` read. Time is the plan's clock:
bag time 0 ns = the plan's start (``start_ns`` shifts every bag time and stamp). Three topics:

``/jaxpivot/joint_trajectory`` — ``trajectory_msgs/msg/JointTrajectory``
    One message per segment, stamped (bag time and ``header.stamp``) at the segment's start on
    the plan clock, ``header.frame_id`` the robot's base frame; ``joint_names`` those of the
    robot file; every point of the segment's timed trajectory (the same points as
    ``trajectory_<k>.json``): positions (rad), velocities (rad/s), accelerations (rad/s²),
    effort (the feed-forward motor torques, N·m: rnea(q, q̇, q̈) minus the static gravity
    torque of the spring-carried joints, :func:`jaxpivot.timing.torque.feedforward_efforts`),
    ``time_from_start`` from the segment's start as ``sec``/``nanosec``.

``/jaxpivot/gripper`` — ``jaxpivot_msgs/msg/GripperCommand`` (defined below)
    One message per finger command, stamped when it must be sent (plan clock): the finger
    delay is already taken out (the fingers are there at ``stamp + delay``).

``/jaxpivot/pivot`` — ``jaxpivot_msgs/msg/PivotEvent`` (defined below)
    One message per pivot, stamped when the arm comes to rest (``t_stop``).

The two ``jaxpivot_msgs`` types are stored in the bag with their definitions (``MSG_DEFS``),
so a reader decodes them without a package; in a ROS workspace they are a message package of
two ``.msg`` files with exactly these lines.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from jaxpivot.errors import InvalidInputError, OutputPathError

__all__ = ["GRIPPER_TOPIC", "MSG_DEFS", "PIVOT_TOPIC", "TRAJECTORY_TOPIC", "write_rosbag",
           "typestore"]  # fmt: skip

TRAJECTORY_TOPIC = "/jaxpivot/joint_trajectory"
GRIPPER_TOPIC = "/jaxpivot/gripper"
PIVOT_TOPIC = "/jaxpivot/pivot"

MSG_DEFS = {
    "jaxpivot_msgs/msg/GripperCommand": """\
# A finger command of a jaxpivot plan.
builtin_interfaces/Time stamp  # when the command is sent (plan clock)
uint32 segment                 # index of the segment it belongs to
float64 finger_distance        # m, the distance the fingers are commanded to
float64 delay                  # s, until the fingers are there (the robot file's finger delay)
string what                    # "release" (open to the pivot's d) or "grip" (close to d_hold)
""",
    "jaxpivot_msgs/msg/PivotEvent": """\
# One pivot of a jaxpivot plan (SI units, radians; times on the plan clock).
builtin_interfaces/Time stamp  # when the arm comes to rest (t_stop)
uint32 segment                 # index of the segment that ends with this pivot
string stop_model              # "braking", "impulse" or "paper"
float64 theta0                 # rad, object angle in the gripper before the pivot
float64 theta_d                # rad, wanted rest angle
float64 theta_f                # rad, predicted rest angle
float64 d                      # m, finger distance of the swing
float64 d_hold                 # m, carrying finger distance (NaN without a planned release)
float64 t_release              # s, when the fingers are at d (NaN: at the stop)
float64 t_rest                 # s, when the object is at rest (NaN: unknown)
float64 omega0                 # rad/s, initial (or impulse-equivalent) angular velocity
float64 g_p                    # m/s^2, in-plane gravity at the stop pose
float64 alpha                  # rad, angle between gravity and the gripper (eq. 1)
float64[3] v_star              # m/s, pivot-point velocity (world frame)
""",
}
"""The definitions of jaxpivot's two message types (ROS 2 ``.msg`` syntax)."""


def typestore():
    """A ``rosbags`` typestore of ROS 2 Humble with jaxpivot's two message types added."""
    try:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    except ModuleNotFoundError as exc:  # pragma: no cover - the extra is part of the tests
        raise InvalidInputError("writing a rosbag needs the rosbags package: "
                                "pip install 'jaxpivot[ros]'") from exc  # fmt: skip
    store = get_typestore(Stores.ROS2_HUMBLE)
    for name, text in MSG_DEFS.items():
        store.register(get_types_from_msg(text, name))
    return store


def _ns(t: float) -> int:
    """Nanoseconds of ``t`` s, rounded."""
    return int(round(float(t) * 1e9))


def _stamp(store, kind: str, t: float, start_ns: int = 0):
    """A builtin_interfaces Time (``start_ns`` + t) or Duration (t), t in s: sec and nanosec
    with 0 <= nanosec < 1e9."""
    sec, nsec = divmod(int(start_ns) + _ns(t), 1_000_000_000)
    return store.types[f"builtin_interfaces/msg/{kind}"](sec=int(sec), nanosec=int(nsec))


def _trajectory_msg(store, seg, robot, joint_names, frame: str, start_ns: int):
    from jaxpivot.timing.torque import feedforward_efforts

    traj = seg.trajectory
    T = store.types
    q, qd, qdd = (np.asarray(x, np.float64) for x in (traj.q, traj.qd, traj.qdd))
    effort = np.ascontiguousarray(feedforward_efforts(robot, traj), np.float64)
    points = [
        T["trajectory_msgs/msg/JointTrajectoryPoint"](
            positions=q[k], velocities=qd[k], accelerations=qdd[k],
            effort=effort[k], time_from_start=_stamp(store, "Duration", traj.t[k]))
        for k in range(len(traj.t))
    ]  # fmt: skip
    header = T["std_msgs/msg/Header"](stamp=_stamp(store, "Time", seg.t_start, start_ns),
                                      frame_id=frame)  # fmt: skip
    return T["trajectory_msgs/msg/JointTrajectory"](header=header, joint_names=list(joint_names),
                                                    points=points)  # fmt: skip


def _gripper_msgs(store, plan, start_ns: int):
    """(plan time, message) of every finger command, in time order."""
    G = store.types["jaxpivot_msgs/msg/GripperCommand"]
    out = []
    for k, seg in enumerate(plan.segments):
        for ev in seg.gripper_events:
            t = seg.t_start + ev.time
            out.append((t, G(stamp=_stamp(store, "Time", t, start_ns), segment=k,
                             finger_distance=float(ev.finger_distance), delay=float(ev.delay),
                             what=str(ev.what))))  # fmt: skip
    return sorted(out, key=lambda x: x[0])


def _pivot_msg(store, plan, p, start_ns: int):
    seg_start = plan.segments[p.segment].t_start
    stop = p.stop
    nan = math.nan
    return store.types["jaxpivot_msgs/msg/PivotEvent"](
        stamp=_stamp(store, "Time", p.t_stop, start_ns), segment=int(p.segment),
        stop_model=str(p.stop_model), theta0=float(p.theta0), theta_d=float(p.theta_d),
        theta_f=float(p.theta_f), d=float(p.d),
        d_hold=nan if stop is None else float(stop.d_hold),
        t_release=nan if stop is None else float(seg_start + stop.t_release),
        t_rest=nan if p.t_rest is None else float(p.t_rest), omega0=float(p.omega0),
        g_p=float(p.g_p), alpha=float(p.alpha), v_star=np.asarray(p.v_star, np.float64),
    )  # fmt: skip


def _robot(plan, robot):
    """The robot the efforts are computed with: ``robot``, else the plan's scene's."""
    if robot is not None:
        return robot
    if plan.scene_data is None:
        raise InvalidInputError("the plan carries no scene (Plan.scene_data): pass robot= "
                                "to compute the bag's feed-forward efforts")
    from jaxpivot.arm.robot import shared_robot

    return shared_robot(plan.scene_data.robot, plan.scene_data.arm)


def write_rosbag(plan, path, *, robot=None, frame_id: str = "base", start_ns: int = 0) -> Path:
    """Write ``plan`` (a :class:`~jaxpivot.task.records.Plan`) as a rosbag2 folder ``path``.

    Args:
        plan: the plan (its segments' trajectories, gripper events and pivots).
        path: the bag's folder; it must not exist yet (rosbag2 writes a new folder).
        robot: the robot whose inverse dynamics give the points' efforts (default: the robot
            and arm of the plan's scene, ``plan.scene_data``).
        frame_id: ``header.frame_id`` of the trajectories (the robot's base frame).
        start_ns: bag time of the plan's start, ns (default 0; e.g. ``time.time_ns()``).

    Returns the folder. Raises :class:`~jaxpivot.errors.OutputPathError` if ``path`` exists,
    InvalidInputError for a plan without joint names, a negative ``start_ns``, or neither
    ``robot`` nor a scene in the plan.
    """
    from rosbags.rosbag2 import Writer

    path = Path(path)
    if path.exists():
        raise OutputPathError(f"rosbag folder {str(path)!r} exists; give a new folder")
    if not plan.joint_names:
        raise InvalidInputError("the plan has no joint names: a JointTrajectory needs them")
    if int(start_ns) < 0:
        raise InvalidInputError(f"start_ns must be >= 0 ns, got {start_ns!r}")
    robot = _robot(plan, robot)
    store = typestore()
    with Writer(path, version=8) as writer:
        conns = {
            topic: writer.add_connection(topic, msgtype, typestore=store,
                                         msgdef=MSG_DEFS.get(msgtype))  # fmt: skip
            for topic, msgtype in ((TRAJECTORY_TOPIC, "trajectory_msgs/msg/JointTrajectory"),
                                   (GRIPPER_TOPIC, "jaxpivot_msgs/msg/GripperCommand"),
                                   (PIVOT_TOPIC, "jaxpivot_msgs/msg/PivotEvent"))
        }  # fmt: skip
        start = int(start_ns)
        msgs = [(seg.t_start, TRAJECTORY_TOPIC,
                 _trajectory_msg(store, seg, robot, plan.joint_names, frame_id, start))
                for seg in plan.segments]  # fmt: skip
        msgs += [(t, GRIPPER_TOPIC, m) for t, m in _gripper_msgs(store, plan, start)]
        msgs += [(p.t_stop, PIVOT_TOPIC, _pivot_msg(store, plan, p, start)) for p in plan.pivots]
        for t, topic, msg in sorted(msgs, key=lambda x: x[0]):
            data = store.serialize_cdr(msg, msg.__msgtype__)
            writer.write(conns[topic], start + max(_ns(t), 0), data)
    return path
