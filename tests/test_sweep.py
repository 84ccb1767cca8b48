"""Tests of jaxpivot.sweeps: batched, sharded parameter sweeps, and the ``sweep`` CLI."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from jaxpivot.errors import InvalidInputError
from jaxpivot.pivot.dynamics import rest_angle
from jaxpivot.pivot.params import PAPER_FINGER_DISTANCES, ObjectParams
from jaxpivot.sweeps.grid import sweep

P = ObjectParams.paper()
AXES = {
    "omega0": np.linspace(-21, 0, 40),
    "d": np.array(PAPER_FINGER_DISTANCES),
    "mu": [0.005, 0.00568],
}
FIXED = {"theta0": float(np.radians(6)), "g_p": 9.8, "alpha": float(np.radians(-90))}
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def result():
    return sweep(P, AXES, FIXED, theta_d=0.0)


def test_values_equal_direct_rest_angle(result):
    W, D, M = np.meshgrid(*AXES.values(), indexing="ij")
    ref = np.asarray(
        rest_angle(P.replace(mu=M), FIXED["theta0"], W, D, FIXED["g_p"], FIXED["alpha"])
    )
    assert result.theta_f.shape == (40, 5, 2)
    # equal up to the integrator's tolerance (XLA fuses the two batch shapes differently)
    np.testing.assert_allclose(result.theta_f, ref, atol=1e-6)
    np.testing.assert_array_equal(result.success, np.abs(ref) <= 0.05)
    assert result.success[:, 0].any() and not result.success[:, 2:].any()  # exp1: tight fingers


def test_save_writes_npz_and_png(result, tmp_path):
    npz, png = result.save(tmp_path / "exp1")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    z = np.load(npz)
    assert list(z["axes"]) == ["omega0", "d", "mu"]
    np.testing.assert_array_equal(z["axis_d"], AXES["d"])
    np.testing.assert_array_equal(z["theta_f"], result.theta_f)
    meta = json.loads(str(z["metadata"]))
    assert meta["theta_d"] == 0.0 and meta["units"]["omega0"] == "rad/s"


def test_sharded_over_two_host_devices_equals_one(result, tmp_path):
    np.savez(tmp_path / "axes.npz", **{k: np.asarray(v) for k, v in AXES.items()})
    code = f"""
import jax, numpy as np
from jaxpivot.pivot.params import ObjectParams
from jaxpivot.sweeps.grid import sweep
z = np.load({str(tmp_path / "axes.npz")!r})
axes = {{k: z[k] for k in ("omega0", "d", "mu")}}
r = sweep(ObjectParams.paper(), axes, {{k: float(v) for k, v in {FIXED!r}.items()}}, theta_d=0.0)
assert len(jax.devices()) == 2 and r.metadata["n_devices"] == 2
np.save({str(tmp_path / "two.npy")!r}, r.theta_f)
"""
    env = dict(
        os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_PLATFORMS="cpu"
    )
    subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=ROOT, timeout=300)
    np.testing.assert_array_equal(np.load(tmp_path / "two.npy"), result.theta_f)


def test_bad_sweeps_raise():
    with pytest.raises(InvalidInputError, match="unknown"):
        sweep(P, {"omega": [1.0]}, FIXED)
    with pytest.raises(InvalidInputError, match="omega0"):
        sweep(P, {"d": [0.017]}, FIXED)
    with pytest.raises(InvalidInputError, match="both"):
        sweep(P, {"g_p": [9.8]}, dict(FIXED, omega0=1.0, d=0.017))
    with pytest.raises(InvalidInputError, match="mass"):
        sweep(P, {"mass": [-1.0]}, dict(FIXED, omega0=1.0, d=0.017))
    with pytest.raises(InvalidInputError, match=r"rtol must be a tolerance in \(0, 1\), got nan"):
        sweep(P, {"omega0": [1.0]}, dict(FIXED, d=0.017), rtol=float("nan"))
    with pytest.raises(InvalidInputError, match=r"max_steps must be an integer in \[1, 1000000\]"):
        sweep(P, {"omega0": [1.0]}, dict(FIXED, d=0.017), max_steps=0)


def test_cli_sweep(tmp_path, capsys):
    from jaxpivot.cli.app import main

    out = tmp_path / "s"
    rc = main(
        [
            "sweep",
            "--axis",
            "omega0=-21:0:40",
            "--axis",
            "d=" + ",".join(map(str, PAPER_FINGER_DISTANCES)),
            "--axis",
            "mu=0.005,0.00568",
            "--theta0-deg",
            "6",
            "--alpha-deg",
            "-90",
            "--g-p",
            "9.8",
            "--theta-d-deg",
            "0",
            "--out",
            str(out),
            "--json",
        ]
    )
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["shape"] == [40, 5, 2] and Path(summary["png"]).exists()
    assert main(["sweep", "--axis", "omega0=0:21:5", "--out", str(out), "--force"]) == 2
    assert "theta0" in capsys.readouterr().err


# the figure ----------------------------------------------------------------------------------


def _labels_apart(ax, fig) -> bool:
    """True when no two x tick labels of ``ax`` overlap on the rendered canvas."""
    fig.canvas.draw()
    boxes = sorted((t.get_window_extent() for t in ax.get_xticklabels() if t.get_text()),
                   key=lambda b: b.x0)  # fmt: skip
    return all(a.x1 < b.x0 for a, b in zip(boxes, boxes[1:], strict=False))


def test_success_figure_is_two_coloured_in_mm_and_says_what_is_mapped(result):
    fig = result.figure()
    assert len(fig.axes) == 1  # no continuous colour bar
    ax = fig.axes[0]
    mesh = ax.collections[0]
    assert mesh.cmap.N == 2 and len(np.unique(mesh.get_array())) == 2
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()][0] == "success"
    assert ax.get_xlabel() == "d [mm]" and ax.get_ylabel() == "omega0 [rad/s]"
    ticks = [float(t.get_text()) for t in ax.get_xticklabels()]
    np.testing.assert_allclose(ticks, np.array(PAPER_FINGER_DISTANCES) * 1000)
    assert _labels_apart(ax, fig)
    title = ax.get_title()
    assert "success map" in title and "theta_d = 0 deg" in title and "delta = 2.86 deg" in title
    assert "theta0 = 6 deg" in title and "alpha = -90 deg" in title
    assert f"{100 * result.success[:, :, 0].mean():.0f}%" in title
    assert "mu = 0.005 N m s (first of 2)" in title


def test_rest_angle_figure_shows_angles_in_degrees():
    alpha = np.radians(np.linspace(-180, 0, 19))
    res = sweep(P, {"alpha": alpha, "d": np.linspace(0.017, 0.0188, 40)},
                {"theta0": 0.1, "g_p": 9.8, "omega0": -3.0})  # fmt: skip
    fig = res.figure()
    ax, bar = fig.axes  # the map and a colour bar (theta_f is continuous)
    assert bar.get_ylabel().startswith("rest angle theta_f [deg]")
    assert ax.get_ylabel() == "alpha [deg]" and ax.get_xlabel() == "d [mm]"
    lo, hi = sorted(ax.get_ylim())
    assert lo == pytest.approx(-185.0) and hi == pytest.approx(5.0)  # degrees, not radians
    x_lo, x_hi = sorted(ax.get_xlim())
    assert 16.9 < x_lo < 17.0 and 18.8 < x_hi < 18.9  # millimetres
    assert _labels_apart(ax, fig)
    assert ax.get_title().startswith("rest angle theta_f") and "omega0 = -3 rad/s" in ax.get_title()
    np.testing.assert_allclose(ax.collections[0].get_array().reshape(19, 40),
                               np.degrees(res.theta_f))  # fmt: skip


def test_one_axis_success_figure_is_a_step():
    res = sweep(P, {"theta0": np.radians(np.linspace(0, 20, 21))},
                {"omega0": -4.0, "d": 0.0171, "g_p": 9.8, "alpha": -np.pi / 2}, theta_d=0.0)
    ax = res.figure().axes[0]
    assert ax.get_xlabel() == "theta0 [deg]"
    assert [t.get_text() for t in ax.get_yticklabels()] == ["miss", "success"]
    x, y = ax.get_lines()[0].get_data()
    np.testing.assert_allclose(x, np.linspace(0, 20, 21))
    np.testing.assert_array_equal(y, res.success.astype(float))
