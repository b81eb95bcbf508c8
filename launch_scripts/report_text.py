"""Text helpers of the launch scripts' reports (status.py, reliability.py).

Standard library only, so tests/python/test_report_text.py checks them
without ROS.
"""

from __future__ import annotations

import math


def fixed(x: float, decimals: int = 1) -> float:
    """x rounded to `decimals`, with -0.0 (a tiny negative value rounded, or
    a negative zero received) turned into 0.0 so that it prints as 0.0."""
    if not math.isfinite(x):
        return x
    r = round(x, decimals)
    return 0.0 if r == 0 else r


def mu_share_percent(mu: float, best: float) -> float:
    """μ as a percentage of the best μ of the target's pose, at most 100.

    The node reports μ at the commanded joints and the best as the global
    peak of the sweep over the target's pose (refined between grid points).
    While the arm moves, the commanded pose lags the target, so μ of the
    commanded pose can exceed the best of the target's pose; at rest the two
    differ by the peak refinement's rounding. Neither is μ beating the
    optimum, so the share is capped at 100 %."""
    if not (math.isfinite(mu) and math.isfinite(best) and best > 0):
        return math.nan
    return min(100.0, 100.0 * mu / best)


def joint_state_account(sent: dict[str, int], must_reject: set[str], rejected: float) -> tuple[bool, str]:
    """Where each joint state sent by the bad_joint_states fault went.

    `sent` counts the messages of each kind; the kinds in `must_reject` are
    malformed (the node must refuse them); the others are well-formed
    states that the node accepts as documented (e.g. one with an extra
    joint: other joints are ignored). `rejected` is the node's
    rejected_joint_state counter over the run. Returns (consistent, text):
    consistent when no more were rejected than malformed ones were sent.
    The node's joint-state reader is best-effort keep-last 1, so a
    malformed state overwritten in the reader by the next message before
    the node reads it is never seen: those are counted as not seen."""
    total = sum(sent.values())
    bad = {k: n for k, n in sent.items() if k in must_reject}
    ok_kinds = {k: n for k, n in sent.items() if k not in must_reject}
    n_bad = sum(bad.values())
    rej = int(round(rejected))
    parts = [f"{total} joint states sent: {n_bad} malformed ("
             + ", ".join(f"{k} {n}" for k, n in bad.items()) + f"), {rej} of them rejected"]
    if rej < n_bad:
        parts.append(f"{n_bad - rej} not seen by the node (overwritten in its best-effort "
                     "keep-last-1 reader by a newer message)")
    elif rej > n_bad:
        parts.append(f"{rej - n_bad} more rejections than malformed states sent")
    if ok_kinds:
        parts.append(", ".join(f"{n} {k}" for k, n in ok_kinds.items())
                     + " accepted (well-formed: other joints are ignored)")
    return rej <= n_bad, "; ".join(parts)
