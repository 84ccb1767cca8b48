"""The public API: every exported name resolves; importing stays light."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import jaxpivot


def test_every_name_in_all_resolves():
    missing = [n for n in jaxpivot.__all__ if not hasattr(jaxpivot, n)]
    assert missing == []


def test_unknown_name_raises_attribute_error():
    try:
        jaxpivot.no_such_thing  # noqa: B018
    except AttributeError as e:
        assert "no_such_thing" in str(e)
    else:
        raise AssertionError("expected AttributeError")


def test_import_is_light_and_changes_no_jax_config():
    """``import jaxpivot`` imports none of the heavy dependencies; the pivot side computes in
    float64 without turning on JAX's x64 mode, so the caller's JAX still works in float32.
    (One interpreter for both, tests/test_dynamics.py's old copy of the x64 half included.)"""
    code = textwrap.dedent(
        """
        import sys
        import jaxpivot
        mods = ("jax", "pinocchio", "ompl", "casadi", "matplotlib")
        heavy = [m for m in mods if m in sys.modules]
        assert not heavy, heavy
        import jax, jax.numpy as jnp
        import jaxpivot as jp
        assert not jax.config.read("jax_enable_x64")
        th = jp.rest_angle(jp.ObjectParams.paper(), 0.0, 5.0, 0.0179, 9.7, 0.2)
        assert th.dtype == jnp.float64
        jp.rest_angle(jp.ObjectParams.paper(), 0.1, 2.0, 0.0179, 9.8, -1.0)
        assert not jax.config.read("jax_enable_x64") and not jax.config.jax_enable_x64
        y = jax.jit(lambda x: x * 2)(jnp.ones(3))
        assert y.dtype == jnp.float32 and jnp.asarray(1.0).dtype == jnp.float32
        print("ok")
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


def test_cli_help_lists_the_commands():
    out = subprocess.run([sys.executable, "-m", "jaxpivot", "--help"], capture_output=True,
                         text=True, check=True)
    for cmd in ("demo", "plan"):
        assert cmd in out.stdout
