"""Batch planning: ``plan_task`` over many perturbed scenes, in parallel with Dask, into one table.

Each perturbed scene (:mod:`jaxpivot.study.perturb`) is one Dask task that plans it and
returns one :class:`StudyRow`: the scene's perturbed values, the outcome and, for a plan that
failed, the reason (the error's class and message) instead of a lost task. ``workers=1`` runs
them one after the other in this process (Dask's synchronous scheduler); ``workers=N`` on a
local pool of N processes (Dask's ``processes`` scheduler: no cluster, nothing to start); with
``scheduler=ADDRESS`` on a running ``dask.distributed`` cluster (``pip install distributed``).
The rows come back in the scenes' order whatever ran them, so a study's table does not depend
on how it was run, except for the wall-clock column ``plan_s``.
"""

from __future__ import annotations

import csv
import dataclasses
import enum
import functools
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from jaxpivot.errors import InvalidInputError, JaxPivotError
from jaxpivot.pivot.params import PARAM_FIELDS
from jaxpivot.progress import progress
from jaxpivot.study.perturb import Perturbation, apply_perturbation
from jaxpivot.task.scene_records import Scene

__all__ = ["Status", "StudyResult", "StudyRow", "plan_one", "run_study"]

MAX_WORKERS = 256
TIMING_COLUMNS = ("plan_s",)  # wall-clock: the only columns that differ between two runs


class Status(enum.StrEnum):
    """How planning one scene ended: ``OK`` a plan; ``FAILED`` the library refused it (a
    :class:`jaxpivot.errors.JaxPivotError`: infeasible, unreachable, in collision, bad
    input); ``ERROR`` any other exception (a defect: report it)."""

    OK = "ok"
    FAILED = "failed"
    ERROR = "error"


@dataclasses.dataclass(frozen=True)
class StudyRow:
    """One scene of a study (one row of its table). SI units; angles in degrees (``_deg``).

    Attributes:
        index, name: the scene's place in the study and its perturbation's name.
        status: :class:`Status` value; reason: ``"ErrorClass: message"`` unless ok.
        goal_x, goal_y, goal_z: the goal position, m, base frame (NaN for a joint-space goal);
        goal_dx, goal_dy, goal_dz: its offset from the scene's, m.
        theta0_deg, theta_d_deg: the object's initial and desired angles.
        params: the object's fields (PARAM_FIELDS order), SI.
        strategy: ``direct``, ``waypoint`` or ``split`` ("" if none); n_pivots.
        theta_f_deg: the last pivot's predicted rest angle; success: within the scene's delta.
        d, omega0: the last pivot's finger distance (m) and initial angular velocity (rad/s).
        duration_s: the plan's motion time, s; plan_s: wall-clock planning time, s.
    """

    index: int
    name: str
    status: str
    reason: str
    goal_x: float
    goal_y: float
    goal_z: float
    goal_dx: float
    goal_dy: float
    goal_dz: float
    theta0_deg: float
    theta_d_deg: float
    params: tuple[float, ...]
    strategy: str = ""
    n_pivots: int = 0
    theta_f_deg: float = math.nan
    success: bool = False
    d: float = math.nan
    omega0: float = math.nan
    duration_s: float = math.nan
    plan_s: float = math.nan

    def as_dict(self) -> dict[str, Any]:
        """The row as column -> value, the object's fields spread into their own columns."""
        out = dataclasses.asdict(self)
        out.update(zip(PARAM_FIELDS, out.pop("params"), strict=True))
        return {k: out[k] for k in columns()}


def columns() -> tuple[str, ...]:
    """The table's columns, in order."""
    names = [f.name for f in dataclasses.fields(StudyRow)]
    i = names.index("params")
    return tuple(names[:i] + list(PARAM_FIELDS) + names[i + 1:])


@dataclasses.dataclass(frozen=True)
class StudyResult:
    """A study's rows (in the scenes' order) and how it was run (``workers``, wall time s)."""

    rows: tuple[StudyRow, ...]
    workers: int
    wall_s: float

    def count(self, status: str) -> int:
        return sum(1 for r in self.rows if r.status == status)

    def to_csv(self, path) -> Path:
        """Write the table as CSV (floats at full precision, ``repr``); returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=columns())
            w.writeheader()
            for r in self.rows:
                w.writerow({k: repr(v) if isinstance(v, float) else v
                            for k, v in r.as_dict().items()})  # fmt: skip
        return path


def _base_row(index: int, p: Perturbation, scene: Scene) -> dict[str, Any]:
    goal = scene.goal.pose[:3, 3] if scene.goal.pose is not None else np.full(3, np.nan)
    params = scene.object.params
    return dict(index=index, name=p.name, goal_x=float(goal[0]), goal_y=float(goal[1]),
                goal_z=float(goal[2]), goal_dx=p.goal_offset[0], goal_dy=p.goal_offset[1],
                goal_dz=p.goal_offset[2], theta0_deg=math.degrees(scene.theta0),
                theta_d_deg=math.degrees(scene.theta_d),
                params=tuple(float(np.asarray(getattr(params, k)).reshape(-1)[0])
                             if getattr(params, k) is not None else math.nan
                             for k in PARAM_FIELDS))  # fmt: skip


def _plan_fields(plan, scene: Scene) -> dict[str, Any]:
    last = plan.pivots[-1] if plan.pivots else None
    out = dict(strategy=str(plan.strategy), n_pivots=len(plan.pivots),
               duration_s=float(plan.duration))  # fmt: skip
    if last is not None:
        out.update(theta_f_deg=math.degrees(last.theta_f), d=float(last.d),
                   omega0=float(last.omega0),
                   success=bool(abs(last.theta_f - scene.theta_d) <= scene.integration.delta))
    else:  # a carry (theta0 = theta_d): the object arrives at its start angle, nothing turns
        out.update(theta_f_deg=math.degrees(scene.theta0),
                   success=bool(abs(scene.theta0 - scene.theta_d) <= scene.integration.delta))
    return out


def _one_line(exc: BaseException) -> str:
    return f"{type(exc).__name__}: " + " ".join(str(exc).split())


def plan_one(scene: Scene, p: Perturbation, index: int, options: dict[str, Any]) -> StudyRow:
    """Plan the scene perturbed by ``p`` (``plan_task`` keywords in ``options``): its row.
    Never raises for a scene: a failure is a row with its status and reason."""
    from jaxpivot.task.algorithm1 import plan_task

    t0 = time.perf_counter()
    try:
        sc = apply_perturbation(scene, p, index)
    except JaxPivotError as exc:
        return StudyRow(**_base_row(index, p, scene), status=Status.FAILED.value,
                        reason=_one_line(exc))  # fmt: skip
    base = _base_row(index, p, sc)
    try:
        plan = plan_task(sc, **options)
    except JaxPivotError as exc:
        status, reason, fields = Status.FAILED, _one_line(exc), {}
    except Exception as exc:  # a defect: kept in the table rather than losing the study
        status, reason, fields = Status.ERROR, _one_line(exc), {}
    else:
        status, reason, fields = Status.OK, "", _plan_fields(plan, sc)
    return StudyRow(**base, status=status.value, reason=reason, **fields,
                    plan_s=time.perf_counter() - t0)  # fmt: skip


def _plan_chunk(scene: Scene, items, options) -> list[StudyRow]:
    """Plan some scenes without the planner's own progress bars (the study draws one)."""
    import os

    old = os.environ.get("JAXPIVOT_PROGRESS")
    os.environ["JAXPIVOT_PROGRESS"] = "0"
    try:
        return [plan_one(scene, p, i, options) for i, p in items]
    finally:
        if old is None:
            os.environ.pop("JAXPIVOT_PROGRESS", None)
        else:
            os.environ["JAXPIVOT_PROGRESS"] = old


def _compile_cache() -> tuple[str, float] | None:
    """The caller's persistent JAX compilation cache (folder, min compile time s), if any."""
    import sys

    if "jax" not in sys.modules:
        return None
    import jax

    where = jax.config.jax_compilation_cache_dir
    return (where, jax.config.jax_persistent_cache_min_compile_time_secs) if where else None


def _init_worker(cache: tuple[str, float] | None) -> None:
    """A pool process shares the caller's compilation cache: it compiles the planner's JAX
    functions once for all the workers and runs, not once per process and run."""
    if cache is not None:
        import jax

        jax.config.update("jax_compilation_cache_dir", cache[0])
        jax.config.update("jax_persistent_cache_min_compile_time_secs", cache[1])


def _bar_callback(bar):
    """A Dask callback counting the rows of each finished task on ``bar``."""
    from dask.callbacks import Callback

    class _Rows(Callback):
        def _posttask(self, key, result, dsk, state, worker_id):
            if isinstance(result, list):
                bar.update(len(result))

    return _Rows()


def run_study(scene: Scene, perturbations, *, workers: int = 1, scheduler: str | None = None,
              plan_options: dict[str, Any] | None = None) -> StudyResult:  # fmt: skip
    """Plan every perturbed scene; the rows in order, failures included.

    Args:
        scene: the loaded base scene.
        perturbations: :class:`Perturbation` s (``load_perturbations``).
        workers: 1 serial in this process; N a local pool of N processes (Dask).
        scheduler: a ``dask.distributed`` scheduler address (``tcp://HOST:8786``) to run on a
            cluster instead (needs the ``distributed`` package).
        plan_options: keywords of :func:`jaxpivot.task.algorithm1.plan_task`.

    Raises:
        InvalidInputError: workers outside 1..MAX_WORKERS, an unusable scheduler.
    """
    import dask
    from dask import delayed

    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= MAX_WORKERS:
        raise InvalidInputError(f"workers must be an integer in 1..{MAX_WORKERS}, got {workers!r}")
    items = list(enumerate(perturbations))
    opts = dict(plan_options or {})
    t0 = time.perf_counter()
    n_tasks = len(items) if scheduler else min(len(items), 4 * workers)
    tasks = [delayed(_plan_chunk)(scene, items[k::n_tasks], opts) for k in range(n_tasks)]
    if scheduler is not None:
        parts = _on_cluster(scheduler, tasks)
    else:
        local = ({"scheduler": "synchronous"} if workers == 1 else
                 {"scheduler": "processes", "num_workers": workers, "chunksize": 1,
                  "initializer": functools.partial(_init_worker, _compile_cache())})
        with progress(len(items), f"study {scene.name}") as bar, _bar_callback(bar):
            parts = dask.compute(*tasks, **local)
    rows = sorted((r for part in parts for r in part), key=lambda r: r.index)
    return StudyResult(tuple(rows), workers, time.perf_counter() - t0)


def _on_cluster(address: str, tasks):
    try:
        from dask.distributed import Client
    except ImportError as exc:
        raise InvalidInputError(f"scheduler={address!r} needs the dask.distributed package "
                                "(pip install distributed)") from exc  # fmt: skip
    try:
        client = Client(address, timeout="30s")
    except (OSError, TimeoutError) as exc:
        raise InvalidInputError(f"no dask scheduler answers at {address!r}: {exc}") from exc
    with client:
        return client.gather(client.compute(tasks))
