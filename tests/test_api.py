"""The public API: every exported name resolves; importing stays light."""

from __future__ import annotations

import subprocess
import sys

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
    code = (
        "import sys, jaxpivot\n"
        "mods = ('jax', 'pinocchio', 'ompl', 'casadi', 'matplotlib')\n"
        "heavy = [m for m in mods if m in sys.modules]\n"
        "print(heavy)\n"
        "import jax, jaxpivot as jp\n"
        "p = jp.ObjectParams.paper()\n"
        "jp.rest_angle(p, 0.1, 2.0, 0.0179, 9.8, -1.0)\n"
        "import jax.numpy as jnp\n"
        "print(jax.config.jax_enable_x64, jnp.asarray(1.0).dtype)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    lines = out.stdout.strip().splitlines()
    assert lines[0] == "[]"
    assert lines[1] == "False float32"


def test_cli_help_lists_the_commands():
    out = subprocess.run([sys.executable, "-m", "jaxpivot", "--help"], capture_output=True,
                         text=True, check=True)
    for cmd in ("demo", "plan"):
        assert cmd in out.stdout
