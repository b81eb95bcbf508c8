"""The ROS graph of the running binaries: nodes, topics and their types,
diagnostics keys, and the parameter services (list, get, describe, set;
read-only and out-of-range values rejected with a reason)."""

import collections
import math
import time

import pytest

from rosprobe import NODE_STATUS, SIM_STATUS, wait_until

NODE_PUBS = {
    "/forward_position_controller/commands": "std_msgs/msg/Float64MultiArray",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/armangle_node/arm_angle": "std_msgs/msg/Float64",
    "/armangle_node/manipulability": "std_msgs/msg/Float64",
    "/armangle_node/null_space_profile": "std_msgs/msg/Float64MultiArray",
}
NODE_SUBS = {
    "/target_pose": "geometry_msgs/msg/PoseStamped",
    "/joint_states": "sensor_msgs/msg/JointState",
}
SIM_PUBS = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "/srs_sim/limit_violations": "std_msgs/msg/Float64",
}
SIM_SUBS = {"/forward_position_controller/commands": "std_msgs/msg/Float64MultiArray"}

NODE_DIAG_KEYS = [
    "state", "hold_reason", "lambda_deg", "lambda_goal_deg", "mu", "mu_best_reachable", "mu_best_global",
    "lambda_best_global_deg", "branch", "intervals_deg", "switches",
    "cycle_compute_us_p50", "cycle_compute_us_p99", "cycle_compute_us_max",
    "period_error_us_p50", "period_error_us_p99", "period_error_us_p99_9", "period_error_us_max", "overruns",
    "commands_published", "records_dropped", "rejected_frame", "rejected_quaternion", "rejected_nonfinite",
    "rejected_joint_state", "targets_received", "realtime",
]
SIM_DIAG_KEYS = ["limit_violations", "commands_received", "position_violations", "velocity_violations", "nonfinite_commands"]
STATES = {
    "waiting for joint states", "tracking", "holding: no target yet", "holding: stale target",
    "holding: joint states missing or stale", "holding: target unreachable", "holding: no admissible arm angle",
}

PARAM_DEFAULTS = {
    "robot": "kuka_iiwa14_r820",
    "limit_margin_deg": 2.0,
    "hysteresis_ratio": 0.05,
    "dwell_time_s": 0.05,
    "lambda_rate_max_deg_s": 45.0,
    "lambda_accel_max_deg_s2": 90.0,
    "target_timeout_s": 0.5,
    "joint_state_timeout_s": 0.25,
}
PARAM_NAMES = ["robot", "base_frame", "limit_margin_deg", "cycle_period_us", "sweep_step_deg", "hysteresis_ratio",
               "dwell_time_s", "lambda_rate_max_deg_s", "lambda_accel_max_deg_s2", "target_timeout_s",
               "joint_state_timeout_s", "command_interface", "realtime_priority", "lock_memory"]


def _endpoints(probe, node, ns, kind):
    f = probe.node.get_publisher_names_and_types_by_node if kind == "pub" else probe.node.get_subscriber_names_and_types_by_node
    return {name: types for name, types in f(node, ns)}


def test_nodes_visible(probe, stack):
    names = wait_until(lambda: {("armangle_node", "/"), ("srs_sim", "/")} <= probe.node_names() and probe.node_names(),
                       10, what="both nodes in the graph")
    assert ("armangle_node", "/") in names and ("srs_sim", "/") in names, names


@pytest.mark.parametrize("who,kind,expected", [
    ("armangle_node", "pub", NODE_PUBS), ("armangle_node", "sub", NODE_SUBS),
    ("srs_sim", "pub", SIM_PUBS), ("srs_sim", "sub", SIM_SUBS),
])
def test_node_endpoints_and_types(probe, stack, who, kind, expected):
    def ok():
        eps = _endpoints(probe, who, "/", kind)
        return eps if all(t in eps.get(n, []) for n, t in expected.items()) else None
    try:
        wait_until(ok, 10, what=f"{who} {kind} endpoints")
    except AssertionError:
        eps = _endpoints(probe, who, "/", kind)
        missing = {n: (t, eps.get(n)) for n, t in expected.items() if t not in eps.get(n, [])}
        raise AssertionError(f"{who} {kind}: missing or mistyped {missing}; has {eps}")


def test_topics_in_graph_with_types(probe, stack):
    topics = probe.topics()
    for name, t in {**NODE_PUBS, **NODE_SUBS, **SIM_PUBS}.items():
        assert t in topics.get(name, []), f"{name}: {topics.get(name)}"


def test_node_diagnostics_keys_and_rate(probe, stack):
    t0 = time.monotonic()
    d1 = probe.next_diag(5)
    d2 = probe.wait_diag(lambda d: d.t > d1.t, 5)
    d3 = probe.wait_diag(lambda d: d.t > d2.t, 5)
    missing = [k for k in NODE_DIAG_KEYS if k not in d3.values]
    assert not missing, f"missing diagnostics keys {missing}; has {sorted(d3.values)}"
    assert d3.name == NODE_STATUS
    # The message is the state text; the state key its first word(s).
    assert d3.message in STATES, d3.message
    assert d3.message.startswith(d3.values["state"]), (d3.message, d3.values["state"])
    # 1 Hz: two intervals of about one second.
    dt = (d3.t - d1.t) / 2
    assert 0.7 < dt < 1.4, f"diagnostics period {dt:.2f}s"
    assert time.monotonic() - t0 < 6


def test_sim_diagnostics_keys(probe, stack):
    d = probe.next_diag(5, name=SIM_STATUS)
    missing = [k for k in SIM_DIAG_KEYS if k not in d.values]
    assert not missing, f"srs_sim diagnostics lack {missing}; has {sorted(d.values)}"
    assert float(d.values["commands_received"]) > 0
    assert float(d.values["limit_violations"]) == 0


def test_sim_limit_violations_topic(probe, stack):
    t0 = time.monotonic()
    wait_until(lambda: probe.sim_violations.count_since(t0) >= 5, 3, what="5 messages on /srs_sim/limit_violations (10 Hz)")
    assert probe.sim_violations.last()[1] == 0


def test_joint_states_names(probe, stack):
    # Probe only records joint states with exactly the A1..A7 names.
    t0 = time.monotonic()
    wait_until(lambda: probe.joint_states.count_since(t0) > 100, 3, what="/joint_states named joint_a1..joint_a7")


def test_parameters_listed(params):
    names = params.list()
    missing = [n for n in PARAM_NAMES if n not in names]
    assert not missing, f"parameters missing from list_parameters: {missing}; has {names}"


def test_parameters_defaults(params):
    got = dict(zip(PARAM_DEFAULTS, params.get(*PARAM_DEFAULTS)))
    for k, v in PARAM_DEFAULTS.items():
        if isinstance(v, float):
            assert got[k] is not None and math.isclose(got[k], v, rel_tol=1e-12), (k, got[k])
        else:
            assert got[k] == v, (k, got[k])


PARAM_SERVICES = ["list_parameters", "get_parameters", "get_parameter_types", "set_parameters",
                  "set_parameters_atomically", "describe_parameters"]


def _request_readers_per_participant(probe, who, service):
    """Readers of the service's DDS request topic, counted per participant
    (the first 12 bytes of a GUID): a node killed by an earlier test module
    may linger in the graph until its lease ends, but never inside the live
    participant."""
    infos = probe.node.get_subscriptions_info_by_topic(f"rq/{who}/{service}Request", no_mangle=True)
    return collections.Counter(bytes(i.endpoint_gid[:12]) for i in infos)


@pytest.mark.parametrize("who", ["armangle_node", "srs_sim"])
def test_one_server_per_parameter_service(probe, stack, who):
    # Two servers on one service both answer and the client keeps the
    # first reply: ros2-client's built-in describe (no read-only flags)
    # once raced the node's own.
    def found():
        c = {s: _request_readers_per_participant(probe, who, s) for s in PARAM_SERVICES}
        return c if all(c.values()) else None
    wait_until(found, 10, what=f"{who} parameter services in the graph")
    time.sleep(1.0)  # any second server is discovered by now too
    c = {s: dict(_request_readers_per_participant(probe, who, s)) for s in PARAM_SERVICES}
    assert all(v == 1 for per in c.values() for v in per.values()), c


def test_describe_marks_read_only(params):
    ds = {d.name: d for d in params.describe("robot", "limit_margin_deg", "hysteresis_ratio")}
    assert ds["robot"].read_only and ds["limit_margin_deg"].read_only, ds
    assert not ds["hysteresis_ratio"].read_only, ds["hysteresis_ratio"]


def test_set_tuning_parameter(params, probe):
    try:
        [(ok, reason)] = params.set(hysteresis_ratio=0.1)
        assert ok, f"setting hysteresis_ratio=0.1 rejected: {reason!r}"
        assert params.get("hysteresis_ratio") == [0.1]
        [(ok, reason)] = params.set(lambda_rate_max_deg_s=30.0)
        assert ok, reason
        assert params.get("lambda_rate_max_deg_s") == [30.0]
    finally:
        params.set(hysteresis_ratio=0.05)
        params.set(lambda_rate_max_deg_s=45.0)
    assert params.get("hysteresis_ratio", "lambda_rate_max_deg_s") == [0.05, 45.0]


def test_set_tuning_parameter_reaches_the_controller(params, probe):
    """A set value is used, not only echoed: with target_timeout_s 3 s a
    target that stops is held as fresh for 4 s, with 0.5 s for 0.5 s."""
    import kin
    q = probe.current_q()
    try:
        for timeout in (4.0, 0.5):
            [(ok, reason)] = params.set(target_timeout_s=timeout)
            assert ok, reason
            t = time.monotonic()
            probe.stream_q(q)
            probe.wait_state("tracking", timeout=5, after=t)
            time.sleep(0.3)
            probe.stop_stream()
            t_stop = time.monotonic()
            d = probe.wait_state("holding: stale target", timeout=timeout + 5, after=t_stop)
            waited = d.t - t_stop
            print(f"target_timeout_s {timeout}: stale after {waited:.2f} s")
            # diagnostics come at 1 Hz: the report lags the change by up to 1 s
            # (2 s of slack for a loaded machine, still apart from the other value)
            assert timeout <= waited + 0.05 <= timeout + 2.0, f"stale after {waited:.2f} s with target_timeout_s {timeout}"
    finally:
        params.set(target_timeout_s=0.5)
        probe.stream_q(q)
    assert kin.within_limits(probe.current_q(), margin=0.0)


@pytest.mark.parametrize("name,value", [("limit_margin_deg", 5.0), ("robot", "kuka_lwr4plus"), ("cycle_period_us", 2000)])
def test_set_read_only_rejected_with_reason(params, name, value):
    before = params.get(name)
    [(ok, reason)] = params.set(**{name: value})
    assert not ok, f"read-only {name} was accepted"
    assert reason and "read" in reason.lower(), f"rejection of {name} gives no reason: {reason!r}"
    assert params.get(name) == before


@pytest.mark.parametrize("name,value", [
    ("hysteresis_ratio", 1.5), ("hysteresis_ratio", -0.1), ("hysteresis_ratio", math.nan),
    ("dwell_time_s", -1.0), ("lambda_rate_max_deg_s", 0.0), ("lambda_accel_max_deg_s2", -5.0),
    ("target_timeout_s", 0.0), ("joint_state_timeout_s", -0.1),
])
def test_out_of_range_tuning_rejected(params, name, value):
    before = params.get(name)
    [(ok, reason)] = params.set(**{name: value})
    assert not ok, f"{name}={value} was accepted"
    assert reason, f"rejection of {name}={value} gives no reason"
    assert params.get(name) == before


def test_wrong_type_rejected(params):
    before = params.get("hysteresis_ratio")
    [(ok, reason)] = params.set(hysteresis_ratio="high")
    assert not ok and reason
    assert params.get("hysteresis_ratio") == before


def test_node_alive_after_graph_tests(stack):
    stack.assert_alive()
    stack.assert_sim_clean()
