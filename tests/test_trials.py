"""Trial logs: loading, validation with row/column in the messages, round trips."""

from __future__ import annotations

import json

import numpy as np
import pytest

from jaxpivot.errors import TrialLogError
from jaxpivot.fit.synthetic import simulate_trials
from jaxpivot.fit.trials import Trials, load_trials
from jaxpivot.pivot.params import ObjectParams

HEADER = "theta0,omega0,d,g_p,alpha,theta_f"
GOOD = ["0.1,5.0,0.0179,9.81,-1.5,0.4", "0.0,-3.0,0.0175,0.0,0.0,-0.2"]


def write(tmp_path, lines, name="log.csv"):
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def test_load_csv_si_and_comments(tmp_path):
    t = load_trials(write(tmp_path, ["# a comment", HEADER, *GOOD, ""]), ObjectParams.paper())
    assert len(t) == 2 and t.theta0.dtype == np.float64
    np.testing.assert_allclose(t.omega0, [5.0, -3.0])
    assert t.object == ("", "")


def test_degree_and_mm_columns(tmp_path):
    lines = [
        "theta0_deg,omega0_deg_s,d_mm,g_p,alpha_deg,theta_f_deg,object,notes",
        "90,180,17.9,9.81,-90,45,mug,first try",
    ]
    t = load_trials(write(tmp_path, lines))
    np.testing.assert_allclose(
        [t.theta0[0], t.omega0[0], t.d[0], t.alpha[0], t.theta_f[0]],
        [np.pi / 2, np.pi, 0.0179, -np.pi / 2, np.pi / 4],
    )
    assert t.object == ("mug",) and t.notes == ("first try",)


def test_jsonl_and_rows(tmp_path):
    rows = [dict(zip(HEADER.split(","), map(float, g.split(",")), strict=True)) for g in GOOD]
    path = tmp_path / "log.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    a, b = load_trials(path), load_trials(rows)
    np.testing.assert_array_equal(a.theta_f, b.theta_f)


def test_roundtrip_csv(tmp_path):
    t = simulate_trials(ObjectParams.paper(), 4, seed=3)
    back = load_trials(t.to_csv(tmp_path / "x.csv"))
    for k in ("theta0", "omega0", "d", "g_p", "alpha", "theta_f"):
        np.testing.assert_array_equal(getattr(back, k), getattr(t, k))
    assert back.object == t.object
    back2 = load_trials(t.to_jsonl(tmp_path / "x.jsonl"))
    np.testing.assert_array_equal(back2.theta_f, t.theta_f)


@pytest.mark.parametrize(
    "lines, match",
    [
        ([], "empty"),
        ([HEADER], "empty"),
        (["theta0,omega0,d,g_p,alpha", "0,1,0.017,9.8,0"], "missing column 'theta_f'"),
        ([HEADER + ",colour", GOOD[0] + ",red"], "unknown column 'colour'"),
        (
            ["theta0,theta0_deg,omega0,d,g_p,alpha,theta_f", "0,0,1,0.017,9.8,0,0"],
            "both give theta0",
        ),
        ([HEADER, GOOD[0], "0.1,nan,0.0179,9.81,-1.5,0.4"], r"row 2 \(line 3\), column 'omega0'"),
        (
            [HEADER, "0.1,fast,0.0179,9.81,-1.5,0.4"],
            r"row 1 \(line 2\), column 'omega0': not a number",
        ),
        ([HEADER, GOOD[0], GOOD[1], "0.1,5,0.0189,9.81,-1.5,0.4"], r"row 3 .*column 'd'.*d0"),
        ([HEADER, "0.1,5,0,9.81,-1.5,0.4"], r"row 1 .*'d'.*> 0"),
        ([HEADER, "0.1,5,0.017,-9.81,-1.5,0.4"], r"row 1 .*'g_p'"),
        ([HEADER, "0.1,5,0.017"], r"row 1 \(line 2\): 3 values for 6 columns"),
    ],
)
def test_bad_logs_name_row_and_column(tmp_path, lines, match):
    path = write(tmp_path, lines)
    with pytest.raises(TrialLogError, match=match):
        load_trials(path, ObjectParams.paper())


def test_bad_rows_and_missing_file(tmp_path):
    with pytest.raises(TrialLogError, match="row 2, column 'theta_f'"):
        load_trials(
            [
                dict(theta0=0, omega0=1, d=0.017, g_p=0, alpha=0, theta_f=0.1),
                dict(theta0=0, omega0=1, d=0.017, g_p=0, alpha=0, theta_f="x"),
            ]
        )
    with pytest.raises(TrialLogError, match="cannot read"):
        load_trials(tmp_path / "nope.csv")
    with pytest.raises(TrialLogError, match="empty"):
        load_trials([])


def test_trials_stack_take():
    t = simulate_trials(ObjectParams.paper(), 4, seed=1)
    b = Trials.stack([t, t])
    assert b.shape == (2, 4)
    assert len(t.take([0, 2])) == 2 and t.take([0, 2]).object == ("sim", "sim")
    with pytest.raises(TrialLogError, match="equal length"):
        Trials.stack([t, t.take([0])])
