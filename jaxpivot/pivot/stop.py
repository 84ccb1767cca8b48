"""The stop: the object's swing in the moving gripper's frame, from the release to rest.

The object is held at theta0 (rad, relative to the gripper) until ``t_release``; from then on it
obeys the plane-frame equation of ``jaxpivot.pivot.forcing`` (eqs. 1-4 with the effective field
g - a_P, the gripper's angular acceleration and the centrifugal terms), driven by a
:class:`~jaxpivot.pivot.forcing.Forcing` table interpolated linearly in time. Once the arm is
at rest (t_end, or the first sample from which the table is motionless) the rest of the swing
is exactly the constant-coefficient one (``dynamics.swing_core``: adaptive DP5, static test,
creep closed form) in the table's last gravity sample; so a motionless table gives
``rest_angle`` itself.

Numerics (``jaxpivot.pivot._stop_integrator``): classical RK4 on the table's grid (``substeps``
steps per sample interval; a lane's first step starts at its release), stops located inside a
step on the quintic Hermite interpolant then reached by a step of that length, Karnopp's static
test at each stop, breakaway from stick where |T| reaches the static threshold; at most
(K - 1) substeps + ``slack`` iterations. Jittable, vmappable, forward-mode differentiable
(``jax.jvp``/``jacfwd``); reverse mode is not supported (while loops).

Interpolation: the table is linear in time between samples, except that the in-plane vectors
(g, a_P, Omega_xy) are carried round by the angle gravity turns over the interval (a cubic in
time through the neighbouring turns); this is exact for world-fixed vectors in a plane turning
at a rate linear in time (``Forcing.line_brake``) and removes the O((omega dt)^2) error that
plain linear interpolation of a turning plane makes (measured: 1.7e-5 rad at K = 64 for a 0.45 s
brake turning at 2.3 rad/s, 1e-7 with the carried vectors).

Compiled (``jaxpivot.pivot._stop_model``, ``_stop_kernels``): the forcing table is made on the
host in numpy, and every batch runs in calls of three kernels of 256 lanes (the start, the
forced loop, the final swing), its lanes sorted by their start after the first: one
compilation each per table size and options, whatever the batch sizes.

Accuracy at the defaults (substeps=1, K = 64, tests/test_stop_physics.py against an event-based
scipy integration of the continuous motion in the world frame): <= 1e-5 rad on every case,
typically 1e-7 (the final swing's tolerance); the RK4 error is ~4e-8 rad at K = 64.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxpivot._x64 import x64
from jaxpivot.errors import InvalidInputError
from jaxpivot.kernels import pending as _pending
from jaxpivot.kernels import store as _kernel_store
from jaxpivot.kernels import threads as _threads
from jaxpivot.pivot import _stop_integrator as _si
from jaxpivot.pivot import _stop_kernels as _kernels
from jaxpivot.pivot import _stop_model as _model
from jaxpivot.pivot.dynamics import Regime, swing
from jaxpivot.pivot.forcing import Forcing, plane_torque
from jaxpivot.pivot.integrator_options import integrator_options
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.pivot.statics import check_held

StopResult = _model.StopResult
_OPTIONS = _model.OPTIONS
_stop_jit = _model._stop_jit  # the stop kernel: the forced phase's loop


def stop_core(params, theta0, d, forcing: Forcing, t_release, speed_scale=1.0, turn=0.0,
              t_stop=np.inf, *, substeps=1, slack=16, rtol=1e-6, atol=1e-8,
              max_steps=4000) -> StopResult:  # fmt: skip
    """Pure stop (no validation, traceable); arguments as :func:`stop_swing`.

    ``t_stop`` (s, the forcing's clock, per lane): end the forced phase there if the arm is
    still moving then; theta_rest, omega_rest are the state at that instant (the last grid
    node before it) and theta_f, t_rest mean nothing for such a lane (``stop_trace`` samples
    the motion this way).
    """
    return _model.stop_on(params, theta0, d, _model.prepare(forcing, substeps), t_release,
                          speed_scale, turn, t_stop, substeps=substeps, slack=slack, rtol=rtol,
                          atol=atol, max_steps=max_steps)  # fmt: skip


def _f64(name, value):
    if isinstance(value, jax.core.Tracer):
        return value
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name} must be a real number or array, got {value!r}") from exc


def _validate(params, forcing, arrays: dict) -> None:
    """InvalidInputError / NotHeldError for concrete bad inputs (tracers pass unchecked)."""
    if not isinstance(params, ObjectParams):
        raise InvalidInputError(f"params must be an ObjectParams, got {type(params).__name__}")
    if not isinstance(forcing, Forcing):
        raise InvalidInputError(f"forcing must be a Forcing, got {type(forcing).__name__}")
    conc = {k: v for k, v in arrays.items() if not isinstance(v, jax.core.Tracer)}
    for name, arr in conc.items():
        if not np.all(np.isfinite(arr)):
            raise InvalidInputError(f"{name} must be finite (got NaN or inf in {arr!r})")
    if "d" in conc:
        check_held(params, conc["d"])
    if "speed_scale" in conc and np.any(conc["speed_scale"] <= 0):
        raise InvalidInputError(f"speed_scale must be > 0, got {conc['speed_scale']!r}")
    t0 = forcing.t0
    if "t_release" in conc and not isinstance(t0, jax.core.Tracer):
        if np.any(conc["t_release"] < float(t0)):
            raise InvalidInputError(
                f"t_release={conc['t_release']!r} s is before the forcing table's start "
                f"t0={float(t0)!r} s; allowed t_release >= t0 (extend the table back)"
            )


def _options(options: dict) -> dict:
    unknown = set(options) - set(_OPTIONS)
    if unknown:
        raise InvalidInputError(f"unknown option(s) {sorted(unknown)}; allowed {list(_OPTIONS)}")
    out = dict(substeps=1, slack=16, rtol=1e-6, atol=1e-8, max_steps=4000)
    out.update(options)
    if int(out["substeps"]) < 1 or int(out["slack"]) < 0:
        raise InvalidInputError(f"need substeps >= 1 and slack >= 0, got {out!r}")
    swing = integrator_options(out["rtol"], out["atol"], out["max_steps"])
    return dict(substeps=int(out["substeps"]), slack=int(out["slack"]), rtol=swing["rtol"],
                atol=swing["atol"], max_steps=swing["max_steps"])  # fmt: skip


@x64
def stop_swing(params: ObjectParams, theta0, d, forcing: Forcing, t_release, *,
               speed_scale=1.0, turn=0.0, host=False, **options) -> StopResult:  # fmt: skip
    """Release at ``t_release`` in the moving gripper, swing to rest (module docstring).

    Lanes broadcast over theta0 (rad, the held angle), d (m, finger distance after the release),
    t_release (s, the forcing's clock; >= forcing.t0), speed_scale (the arm runs k times faster:
    table times t0 + j dt / k, a_P and Omega' times k^2, Omega times k; the release time is not
    scaled) and turn (rad: a_P rotated in the plane by this angle), and array fields of params.
    ``params.transmission`` is not used (the stop's velocity transfer is modelled).

    Options: ``substeps`` (RK4 steps per table interval, default 1), ``slack`` (extra iterations
    for stops and breakaways, default 16: lanes that need more get Regime.MAX_STEPS), and the
    final swing's ``rtol``, ``atol``, ``max_steps`` (as for ``swing``).

    ``host=True``: the fields as numpy arrays (computed on the host anyway; no copies to the
    device for a caller that reads them there). Concrete inputs only.

    Raises InvalidInputError (NotHeldError for d >= d0) on concrete bad inputs.
    """
    arrays = dict(theta0=theta0, d=d, t_release=t_release, speed_scale=speed_scale, turn=turn)
    arrays = {k: _f64(k, v) for k, v in arrays.items()}
    _validate(params, forcing, arrays)
    opts = _options(options)
    if any(isinstance(v, jax.core.Tracer) for v in [*arrays.values(), *jax.tree_util.tree_leaves(
            params)]):  # fmt: skip
        if host:
            raise InvalidInputError("stop_swing(host=True) needs concrete inputs, not traced "
                                    "ones (inside jit, vmap or jvp leave host off)")  # fmt: skip
        a = arrays  # inside a caller's transformation: its shapes, no padding
        return _model._traced_jit(params, a["theta0"], a["d"],
                                  _model.prepare(forcing, opts["substeps"]), a["t_release"],
                                  a["speed_scale"], a["turn"], np.inf, **opts)  # fmt: skip
    return _in_chunks(params, {**arrays, "t_stop": np.asarray(np.inf)}, forcing, opts,
                      host=host)  # fmt: skip


def _chunks(idx: np.ndarray):
    """The calls' lane indices: ``idx`` in pieces of ``KERNEL_LANES``, the last one filled up
    with its first lane; and each piece's count of real lanes."""
    width = _kernels.KERNEL_LANES
    for i in range(0, idx.size, width):
        part = idx[i:i + width]
        yield np.concatenate([part, np.full(width - part.size, part[0])]), part.size


def _numpy(outs: list, m: int):
    """The calls' outputs (pytrees of arrays) concatenated on the host, the first m lanes."""
    return jax.tree_util.tree_map(lambda *xs: np.concatenate([np.asarray(x) for x in xs])[:m],
                                  *outs)  # fmt: skip


def _invalid_from(x: np.ndarray, n: int, value) -> np.ndarray:
    x = x.copy()
    x[n:] = value
    return x


def _run_lanes(tree, flat: list, forcing: Forcing, opts: dict) -> list:
    """The stop of m lanes (``flat`` as in :func:`padded_call`): the start kernel in calls
    of ``KERNEL_LANES`` lanes (a call's padding has theta0 = NaN: invalid, done before the
    loop), then the lanes sorted on the host by where their forced phase starts (held lanes,
    done at the arm's rest, at the end: a call of late releases needs few iterations, one of
    held lanes none) and the forced phase and the final swing in calls of as many (the
    padding done and not run). The calls of each phase run on the host's threads
    (``kernels.threads``). Returns numpy outputs of the m lanes in their own order."""
    ft = jax.device_put(_model.prepare(forcing, opts["substeps"]))  # once, for every call
    m = flat[0].size
    lanes = (tree.unflatten(flat[6:]), *flat[:6])
    start_exe = _threads.once(lambda args: _kernel_store.executable(
        _model._start_jit, "stop-start", args, {"substeps": opts["substeps"]},
        probe=_kernel_store.nan_theta0))  # fmt: skip

    def begin(piece):
        full, n = piece
        p, th, *rest = jax.tree_util.tree_map(lambda x: x[full], lanes)
        args = (p, _invalid_from(th, n, np.nan), rest[0], ft, *rest[1:])
        return start_exe(args)(*args)

    s0 = _numpy(_threads.map_calls(begin, list(_chunks(np.arange(m)))), m)
    order = np.argsort(s0.st.tau, kind="stable")
    loop = {"substeps": opts["substeps"], "slack": opts["slack"]}
    swing_opts = {k: opts[k] for k in ("rtol", "atol", "max_steps")}
    loop_exe = _threads.once(lambda args: _kernel_store.executable(
        _stop_jit, "stop", args, loop, probe=_model.done_probe))
    final_exe = _threads.once(lambda args: _kernel_store.executable(
        _model._final_jit, "stop-final", args, swing_opts, probe=_model.done_probe))

    def finish(piece):
        full, n = piece
        part = jax.tree_util.tree_map(lambda x: x[full], s0)
        st = part.st._replace(mode=_invalid_from(part.st.mode, n, _si.DONE))
        part = part._replace(st=st, run=_invalid_from(part.run, n, False),
                             ok=_invalid_from(part.ok, n, False))  # fmt: skip
        end = loop_exe((ft, part))(ft, part)
        args = (tree.unflatten([v[full] for v in flat[6:]]),
                _invalid_from(flat[0][full], n, np.nan), flat[1][full], ft,
                part._replace(st=end))  # fmt: skip
        return final_exe(args)(*args)

    res = []
    for x in _numpy(_threads.map_calls(finish, list(_chunks(order))), m):
        y = np.empty_like(x)
        y[order] = x
        res.append(y)
    return res


def padded_call(tree, flat: list, forcing: Forcing, opts: dict, size: int) -> list:
    """The stop of ``m <= size`` lanes (:func:`_run_lanes`), its outputs padded to ``size``
    lanes with those of invalid lanes: ``flat`` holds 1-D numpy arrays of m values, theta0,
    d, t_release, speed_scale, turn, t_stop and then params' leaves (``tree`` their
    structure)."""
    res = _run_lanes(tree, flat, forcing, opts)
    m = flat[0].size
    pad = {"theta_f": np.nan, "regime": int(Regime.INVALID), "t_rest": np.nan}
    return [np.concatenate([x, np.full(size - m, pad.get(f, 0), x.dtype)])
            for f, x in zip(StopResult._fields, res, strict=True)]  # fmt: skip


def _in_chunks(params, arrays: dict, forcing: Forcing, opts: dict, *,
               host: bool = False) -> StopResult:  # fmt: skip
    """:func:`_run_lanes` on the broadcast lanes of ``arrays`` and params' fields, after any
    compilation of the kernel ahead (``jaxpivot.sweeps.ahead``) is done; results of their
    broadcast shape (numpy arrays with ``host``, else JAX arrays)."""
    leaves, tree = jax.tree_util.tree_flatten(params)
    values = [*arrays.values(), *(np.asarray(x, np.float64) for x in leaves)]
    shape = np.broadcast_shapes(*(np.shape(v) for v in values))
    n = math.prod(shape)
    if n == 0:  # nothing to run (and no kernel to compile for it)
        xp = np if host else jnp
        kinds = {"regime": xp.int32, "n_events": xp.int32}
        return StopResult(*(xp.zeros(shape, kinds.get(f, xp.float64))
                            for f in StopResult._fields))  # fmt: skip
    _pending.wait(_kernels.stop_key(_kernels.KERNEL_LANES, forcing.size, opts))
    flat = [np.array(np.broadcast_to(v, shape).reshape(-1)) for v in values]
    res = _run_lanes(tree, flat, forcing, opts)
    _kernels.compiled(_kernels.KERNEL_LANES, forcing.size, opts)
    if host:
        return StopResult(*(x.reshape(shape) for x in res))
    # device_put, not jnp.asarray: the latter compiles a small copy program per shape and dtype
    return StopResult(*(jax.device_put(x.reshape(shape)) for x in res))


@x64
def stop_trace(params: ObjectParams, theta0, d, forcing: Forcing, t_release, *,
               speed_scale=1.0, turn=0.0, **options):  # fmt: skip
    """One stop's theta(t): numpy arrays (t in s on the forcing's clock, theta rad, omega rad/s)
    from t_release to rest: the forced phase at the grid nodes (``substeps`` per sample, at
    most ``TRACE_NODES`` of them, evenly thinned beyond), then the final swing's trace (steps
    of at most 2 ms). Arguments as :func:`stop_swing` (scalars).

    The forced phase is sampled by the same compiled kernel as :func:`stop_swing`, one lane
    per node, each lane ending there (``stop_core``'s ``t_stop``): a trace compiles nothing
    beyond the stop model and the traced final swing.
    """
    arrays = dict(theta0=theta0, d=d, t_release=t_release, speed_scale=speed_scale, turn=turn)
    arrays = {k: _f64(k, v) for k, v in arrays.items()}
    if any(np.ndim(v) for v in arrays.values()):
        raise InvalidInputError("stop_trace takes one case: scalar theta0, d, t_release, ...")
    _validate(params, forcing, arrays)
    opts = _options(options)
    t_node = _trace_nodes(forcing, float(arrays["t_release"]), float(arrays["speed_scale"]),
                          opts["substeps"])  # fmt: skip
    lanes = {**arrays, "t_stop": np.concatenate([t_node, [np.inf]])}
    res = _in_chunks(params, lanes, forcing, opts)
    th, om = np.asarray(res.theta_rest), np.asarray(res.omega_rest)
    t_start = float(arrays["t_release"])
    t_arm = float(t_node[-1]) if t_node.size else t_start
    _pending.wait(trace_key(opts))
    sw = swing(params.replace(transmission=1.0), float(th[-1]), float(om[-1]),
               float(arrays["d"]), *map(float, forcing.final_field()), trace=True,
               rtol=opts["rtol"], atol=opts["atol"], max_steps=opts["max_steps"])  # fmt: skip
    n = int(sw.n_steps) + 1
    t_all = np.concatenate([[t_start], t_node, t_arm + np.asarray(sw.trace_t)[1:n]])
    th_all = np.concatenate([[float(arrays["theta0"])], th[:-1], np.asarray(sw.trace_theta)[1:n]])
    om_all = np.concatenate([[0.0], om[:-1], np.asarray(sw.trace_omega)[1:n]])
    keep = np.concatenate([[True], t_all[1:] > np.maximum.accumulate(t_all)[:-1]])
    return t_all[keep], th_all[keep], om_all[keep]


def trace_key(opts: dict) -> tuple:
    """What the traced final swing of :func:`stop_trace` compiles for (its options)."""
    return ("swing trace", opts["rtol"], opts["atol"], opts["max_steps"])


TRACE_NODES = 2047  # grid nodes a trace samples at most (one lane each; with the whole stop,
# 2048 lanes: eight calls of the stop kernel, sorted by their end)


def _trace_nodes(forcing: Forcing, t_release: float, k: float, S: int) -> np.ndarray:
    """Times (s) of the grid nodes after t_release up to the arm's rest (see ``stop_trace``)."""
    rows = np.asarray(forcing.table(), np.float64)
    tau_e = int(_si.rest_sample(rows, np))
    hs = float(forcing.dt) / k
    tau_s = max((t_release - float(forcing.t0)) / hs, 0.0)
    nodes = np.arange(int(np.floor(tau_s * S)) + 1, tau_e * S + 1)
    if nodes.size > TRACE_NODES:
        nodes = nodes[np.unique(np.linspace(0, nodes.size - 1, TRACE_NODES).round().astype(int))]
    return float(forcing.t0) + (nodes / S) * hs


def _sample_window(forcing: Forcing, t_start, t_stop):
    t = float(forcing.t0) + float(forcing.dt) * np.arange(forcing.size)
    lo = -np.inf if t_start is None else float(t_start)
    hi = np.inf if t_stop is None else float(t_stop)
    mask = (t >= lo - 1e-12) & (t <= hi + 1e-12)
    if not mask.any():
        raise InvalidInputError(
            f"no forcing sample in [t_start, t_stop] = [{lo}, {hi}] s; the table spans "
            f"[{t[0]}, {t[-1]}] s"
        )
    return t, mask


@x64
def hold_torque(params: ObjectParams, theta, forcing: Forcing, *, t_start=None, t_stop=None,
                speed_scale=1.0, turn=0.0):  # fmt: skip
    """Largest |T| (N m) the fingers must hold at theta (rad, any shape) over the table's
    samples in [t_start, t_stop] (s; default all), and the sample time (s) where it occurs.
    T is the plane torque of ``jaxpivot.pivot.forcing`` (gravity, a_P, Omega, Omega')."""
    _validate(params, forcing, {"theta": _f64("theta", theta)})
    t, mask = _sample_window(forcing, t_start, t_stop)
    args = (params, jnp.asarray(theta, jnp.float64), forcing.table(), mask,
            jnp.asarray(speed_scale, jnp.float64), jnp.asarray(turn, jnp.float64))  # fmt: skip
    # through the kernel store: a process with the cache filled neither traces nor lowers it
    T, i = _kernel_store.call(_hold_jit, "hold", args, {})
    return T, jnp.asarray(t[np.asarray(i)])


@jax.jit
def _hold_jit(params, theta, rows, mask, speed_scale, turn):
    """(max |T| over the masked rows, its row index) for each theta: one compiled kernel."""
    T = jnp.abs(plane_torque(params, theta[..., None], rows, speed_scale=speed_scale, turn=turn))
    T = jnp.where(mask, T, -jnp.inf)
    return jnp.max(T, axis=-1), jnp.argmax(T, axis=-1)


@x64
def hold_margin(params: ObjectParams, theta, d_hold, forcing: Forcing, *, t_start=None,
                t_stop=None, speed_scale=1.0, turn=0.0):  # fmt: skip
    """The grip check, N m: static friction at d_hold, max(C_s, C)(d_hold), minus the largest
    |T(theta, t)| over the samples in [t_start, t_stop]. < 0: the object slips while carried."""
    d_hold = _f64("d_hold", d_hold)
    _validate(params, forcing, {"d": d_hold})
    C = params.coulomb_torque(d_hold)
    Cthr = jnp.maximum(params.static_coefficient * (params.d0 - d_hold), C)
    T, _ = hold_torque(params, theta, forcing, t_start=t_start, t_stop=t_stop,
                       speed_scale=speed_scale, turn=turn)  # fmt: skip
    return Cthr - T
