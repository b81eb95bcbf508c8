"""Fixtures for the rclpy black-box tests of the real binaries.

- `probe` (session): one rclpy node that records everything and publishes
  targets (rosprobe.Probe).
- `stack` (module): srs_sim + armangle_node started from target/release
  with the module's SIM_ARGS / NODE_ARGS (lists of --ros-args items),
  ready when joint states, commands and node diagnostics flow; stopped by
  PID at the end of the module.
- `safety` (function, autouse): after each test, every command seen was
  finite and within the joint limits less the margin, and srs_sim counted
  no violation.

The numpy kinematics these tests judge the node by live in kin.py; the
process and probe helpers in rosprobe.py.
"""

from __future__ import annotations

import math
import os
import subprocess
import time

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters

import kin
from rosprobe import BIN, NODE_STATUS, SIM_STATUS, Probe, node_proc, sim_proc, wait_until

STARTUP_TIMEOUT_S = 20.0


def pytest_configure(config):
    missing = [b for b in ("armangle_node", "srs_sim", "armangle") if not (BIN / b).is_file()]
    if missing:
        raise pytest.UsageError(f"missing binaries {missing} in {BIN}: run cargo build --release --bins")
    if os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") != "LOCALHOST":
        raise pytest.UsageError("run through launch_scripts/test.sh (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, private netns)")
    # DDS must not leave the machine: only loopback may exist here.
    ifaces = subprocess.run(["ip", "-o", "link", "show"], capture_output=True, text=True).stdout
    names = [line.split(": ")[1].split("@")[0] for line in ifaces.splitlines() if ": " in line]
    if names != ["lo"] and os.environ.get("ARMANGLE_ALLOW_HOST_NETWORK") != "1":
        raise pytest.UsageError(f"not in a private network namespace (interfaces {names}): run launch_scripts/test.sh")


@pytest.fixture(scope="session")
def probe():
    p = Probe()
    yield p
    p.close()


class Stack:
    """srs_sim + armangle_node, and what a test needs to drive them."""

    def __init__(self, probe: Probe, sim_args=(), node_args=(), tag="stack"):
        self.probe = probe
        self.sim_args = list(sim_args)
        self.node_args = list(node_args)
        self.tag = tag
        self.sim = sim_proc(*self.sim_args, log_name=f"{tag}-srs_sim")
        self.node = node_proc(*self.node_args, log_name=f"{tag}-armangle_node")

    # ---------------------------------------------------------- lifecycle
    def start(self):
        self.start_sim()
        self.start_node()
        return self

    def start_sim(self, wait=True):
        t0 = time.monotonic()
        self.sim.start()
        if wait:
            wait_until(lambda: self.probe.joint_states.count_since(t0) > 50 or not self.sim.alive(),
                       STARTUP_TIMEOUT_S, what="joint states from srs_sim")
            assert self.sim.alive(), f"srs_sim exited ({self.sim.returncode()}):\n{self.sim.log_tail()}"

    def start_node(self, wait=True):
        t0 = time.monotonic()
        self.node.start()
        if wait:
            wait_until(lambda: (self.probe.diags[NODE_STATUS].count_since(t0) > 0
                                and self.probe.commands.count_since(t0) > 50) or not self.node.alive(),
                       STARTUP_TIMEOUT_S, what="commands and diagnostics from armangle_node")
            assert self.node.alive(), f"armangle_node exited ({self.node.returncode()}):\n{self.node.log_tail()}"

    def stop(self):
        rcs = {}
        for p in (self.node, self.sim):
            if p.popen is not None:
                rcs[p.name] = p.stop()
        return rcs

    def assert_alive(self):
        for p in (self.sim, self.node):
            assert p.alive(), f"{p.name} died ({p.returncode()}):\n{p.log_tail()}"

    # ------------------------------------------------------------ helpers
    def go_to(self, q_goal, settle_timeout=40.0, duration=None):
        """Stream a ruckig pose trajectory from the current flange pose to
        FK(q_goal), then hold it; wait until the joints settle on the pose.
        Returns the settled joint state."""
        import trajectories

        q_now = self.probe.current_q()
        traj = trajectories.PoseTrajectory.between_configs(q_now, q_goal)
        t0 = time.monotonic()
        self.probe.stream_target(traj.target_fn(t0))
        time.sleep(traj.duration)
        return self.wait_settled_on(*kin.fk(q_goal), timeout=settle_timeout)

    def wait_settled_on(self, r_t, p_t, timeout=15.0, pos_tol=1e-3, rot_tol=math.radians(0.1), still_s=0.5,
                        require_still=True):
        """Wait until FK(/joint_states) is on the pose (over the whole last
        still_s) and, if require_still, the joints are still (λ settled)."""
        deadline = time.monotonic() + timeout
        last = None
        while time.monotonic() < deadline:
            time.sleep(0.1)
            now = time.monotonic()
            window = self.probe.joint_states.since(now - still_s)
            if len(window) < 10:
                continue
            qs = np.array([q for _, q in window])
            errs = [kin.pose_error(q, r_t, p_t) for q in qs[::10]] + [kin.pose_error(qs[-1], r_t, p_t)]
            e_p = max(e[0] for e in errs)
            e_r = max(e[1] for e in errs)
            moving = float(np.max(np.ptp(qs, axis=0)))
            last = (e_p, math.degrees(e_r), math.degrees(moving))
            if e_p < pos_tol and e_r < rot_tol and (moving < math.radians(0.01) or not require_still):
                return qs[-1]
        d = self.probe.last_diag()
        raise AssertionError(f"did not settle on the target within {timeout}s: "
                             f"(pos err m, rot err deg, joint motion deg) = {last}; "
                             f"node diag: {None if d is None else d.values}")

    def node_counter(self, key):
        d = self.probe.last_diag(NODE_STATUS)
        return None if d is None else d.f(key)

    def sim_diag(self):
        return self.probe.last_diag(SIM_STATUS)

    SIM_COUNTERS = ("limit_violations", "position_violations", "velocity_violations", "nonfinite_commands")

    def mark_baseline(self):
        """Remember srs_sim's counters now (per simulator instance), so that a
        test is judged by the violations it caused, not by earlier ones."""
        d = self.probe.last_diag(SIM_STATUS)
        vals = {k: (d.f(k) if d is not None else 0.0) for k in self.SIM_COUNTERS}
        self._baseline = (self.sim.starts, vals)

    def baseline_violations(self, key="limit_violations") -> float:
        starts, vals = getattr(self, "_baseline", (None, {}))
        if starts != self.sim.starts:
            return 0.0  # the simulator was restarted since: a fresh count
        v = vals.get(key, 0.0)
        return 0.0 if math.isnan(v) else v

    def assert_sim_clean(self, timeout=3.0):
        """srs_sim's counters (fresh, published after now) grew by nothing
        since the test's start (or since the simulator's restart)."""
        d = self.probe.wait_diag(lambda d: True, timeout, name=SIM_STATUS)
        assert d.values.get("limit_violations") is not None, f"srs_sim diagnostics lack limit_violations: {d.values}"
        grown = {k: (self.baseline_violations(k), d.f(k)) for k in self.SIM_COUNTERS if d.f(k) > self.baseline_violations(k)}
        assert not grown, (f"srs_sim counted violations (before, now): {grown}; max_speed_ratio "
                           f"{d.values.get('max_speed_ratio')}")


@pytest.fixture(scope="module")
def stack(request, probe):
    mod = request.module
    s = Stack(probe, getattr(mod, "SIM_ARGS", ()), getattr(mod, "NODE_ARGS", ()),
              tag=mod.__name__.rsplit(".", 1)[-1])
    request.node._armangle_stack = s
    try:
        s.start()
        yield s
    finally:
        probe.stop_stream()
        s.stop()


@pytest.fixture(autouse=True)
def safety(request, probe):
    """Every command seen during the test was finite and within limits less
    margin; srs_sim counted no new violation during the test."""
    n0 = len(probe.violations)
    bad0 = probe.bad_commands
    st = getattr(request.node.parent, "_armangle_stack", None) if request.node.parent else None
    if st is not None:
        st.mark_baseline()
    yield
    new = probe.violations[n0:]
    # the list keeps the first 1000; the counter sees every bad command
    nbad = probe.bad_commands - bad0
    assert not new and nbad == 0, f"{max(len(new), nbad)} bad commands during the test, first: {new[:3]}"
    if st is not None and st.sim.alive():
        time.sleep(0.15)
        lv = probe.sim_violations.last()
        base = st.baseline_violations()
        assert lv is not None, "no /srs_sim/limit_violations count ever arrived"
        assert lv[1] <= base, f"/srs_sim/limit_violations grew from {base} to {lv[1]} during the test"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    if rep.failed:
        s = getattr(item.parent, "_armangle_stack", None)
        if s is not None:
            for p in (s.node, s.sim):
                rep.sections.append((f"{p.name} log tail ({p.log_path})", p.log_tail(30)))


# ---------------------------------------------------------------- params
class ParamClient:
    """rcl_interfaces parameter services of one node."""

    def __init__(self, probe: Probe, node_fqn="/armangle_node"):
        n = probe.node
        self.node_fqn = node_fqn
        self.list_c = n.create_client(ListParameters, f"{node_fqn}/list_parameters")
        self.get_c = n.create_client(GetParameters, f"{node_fqn}/get_parameters")
        self.set_c = n.create_client(SetParameters, f"{node_fqn}/set_parameters")
        self.desc_c = n.create_client(DescribeParameters, f"{node_fqn}/describe_parameters")

    def _call(self, client, req, timeout=9.0, tries=3):
        """Call with retries: right after discovery a DDS service may not yet
        have matched our reply reader and its first reply is lost (a known
        DDS service race, not a failure of the node)."""
        assert client.wait_for_service(timeout_sec=10.0), f"service {client.srv_name} not available"
        for _ in range(tries):
            fut = client.call_async(req)
            deadline = time.monotonic() + timeout / tries
            while not fut.done() and time.monotonic() < deadline:
                time.sleep(0.01)
            if fut.done():
                return fut.result()
            client.remove_pending_request(fut)
        raise AssertionError(f"{client.srv_name}: no response to {tries} tries within {timeout}s")

    def list(self):
        return sorted(self._call(self.list_c, ListParameters.Request()).result.names)

    def get(self, *names):
        res = self._call(self.get_c, GetParameters.Request(names=list(names)))
        return [value_of(v) for v in res.values]

    def describe(self, *names):
        return self._call(self.desc_c, DescribeParameters.Request(names=list(names))).descriptors

    def set(self, **values):
        """Returns [(successful, reason)] per parameter, in order."""
        req = SetParameters.Request(parameters=[Parameter(name=k, value=make_value(v)) for k, v in values.items()])
        res = self._call(self.set_c, req)
        return [(r.successful, r.reason) for r in res.results]


def make_value(v) -> ParameterValue:
    pv = ParameterValue()
    if isinstance(v, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, v
    elif isinstance(v, int):
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, v
    elif isinstance(v, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, v
    elif isinstance(v, str):
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, v
    elif isinstance(v, (list, tuple)) and all(isinstance(x, float) for x in v):
        pv.type, pv.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, list(v)
    else:
        raise TypeError(v)
    return pv


def value_of(pv: ParameterValue):
    t = pv.type
    return {
        ParameterType.PARAMETER_NOT_SET: lambda: None,
        ParameterType.PARAMETER_BOOL: lambda: pv.bool_value,
        ParameterType.PARAMETER_INTEGER: lambda: pv.integer_value,
        ParameterType.PARAMETER_DOUBLE: lambda: pv.double_value,
        ParameterType.PARAMETER_STRING: lambda: pv.string_value,
        ParameterType.PARAMETER_DOUBLE_ARRAY: lambda: list(pv.double_array_value),
        ParameterType.PARAMETER_INTEGER_ARRAY: lambda: list(pv.integer_array_value),
        ParameterType.PARAMETER_STRING_ARRAY: lambda: list(pv.string_array_value),
        ParameterType.PARAMETER_BOOL_ARRAY: lambda: list(pv.bool_array_value),
    }.get(t, lambda: ("unknown type", t))()


@pytest.fixture(scope="module")
def params(probe, stack):
    return ParamClient(probe)
