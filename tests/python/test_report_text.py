"""The launch scripts' report text (launch_scripts/report_text.py, status.py):
no "-0.0", no share of the best above 100 %, and a full account of the
joint states the bad_joint_states fault sends. Needs no running node."""

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "launch_scripts"))

import report_text  # noqa: E402
import status  # noqa: E402


def test_fixed_never_gives_negative_zero():
    for x in (-0.0, -0.04, -1e-9, 0.04):
        assert math.copysign(1.0, report_text.fixed(x)) == 1.0
        assert f"{report_text.fixed(x):.1f}" == "0.0"
    assert report_text.fixed(-0.06) == -0.1
    assert math.isnan(report_text.fixed(math.nan))


def test_share_of_the_best_is_capped():
    assert report_text.mu_share_percent(0.1412, 0.1400) == 100.0
    assert abs(report_text.mu_share_percent(0.07, 0.14) - 50.0) < 1e-9
    assert math.isnan(report_text.mu_share_percent(0.1, 0.0))
    assert math.isnan(report_text.mu_share_percent(math.nan, 0.1))


def test_status_line():
    d = {"mu": "0.141400", "mu_best_global": "0.140000", "lambda_deg": "-0.01", "lambda_goal_deg": "-0.0",
         "state": "tracking", "switches": "3", "cycle_compute_us_p99": "21.0"}
    line = status.format_line(12.0, {"diag": d, "rate": 1000.0, "sim": {"limit_violations": "0"}})
    assert "(100.0%)" in line and "101" not in line, line
    assert "-0.0" not in line and "λ     0.0° →     0.0°" in line, line


def test_every_joint_state_is_accounted_for():
    sent = {"too short": 105, "an extra joint": 104, "wrong names": 104, "NaN": 104, "empty": 104,
            "duplicate names": 104, "fewer positions than names": 104}
    bad = set(sent) - {"an extra joint"}
    ok, text = report_text.joint_state_account(sent, bad, 625.0)
    assert ok
    assert text.startswith("729 joint states sent: 625 malformed (too short 105, "), text
    assert "625 of them rejected" in text and "104 an extra joint accepted" in text, text
    assert "not seen" not in text
    ok, text = report_text.joint_state_account(sent, bad, 600.0)
    assert ok and "25 not seen by the node" in text, text
    ok, text = report_text.joint_state_account(sent, bad, 700.0)
    assert not ok and "75 more rejections" in text, text
