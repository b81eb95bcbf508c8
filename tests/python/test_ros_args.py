"""Standard ROS arguments of the binaries: namespace and node-name
remapping, topic remapping, -p overrides and --params-file (the shipped
msg_config/armangle_node.params.yaml and a test one), and a bad argument
that must fail at start-up with a message."""

import subprocess
import time

import pytest

from conftest import ParamClient
from rosprobe import BIN, REPO, node_proc, sim_proc, wait_until


@pytest.fixture
def procs():
    started = []
    yield started
    for p in started:
        p.stop()


def test_namespace_node_name_topic_remap_and_params(probe, procs, tmp_path):
    params = tmp_path / "p.yaml"
    params.write_text("/**:\n  ros__parameters:\n    dwell_time_s: 0.2\n    hysteresis_ratio: 0.07\n")
    # Relative names: the namespace moves every topic of the arm; a
    # relative remap renames one inside it.
    sim = sim_proc("-r", "__ns:=/arm2", "-r", "forward_position_controller/commands:=commands",
                   log_name="ros_args-srs_sim")
    node = node_proc("-r", "__ns:=/arm2", "-r", "__node:=resolver",
                     "-r", "forward_position_controller/commands:=commands",
                     "--params-file", str(params), "-p", "hysteresis_ratio:=0.2", log_name="ros_args-node")
    procs += [node, sim]
    sim.start()
    node.start()
    wait_until(lambda: ("resolver", "/arm2") in probe.node_names(), 15, what="/arm2/resolver in the graph")
    wait_until(lambda: ("srs_sim", "/arm2") in probe.node_names(), 15, what="/arm2/srs_sim in the graph")

    def pubs():
        return dict(probe.node.get_publisher_names_and_types_by_node("resolver", "/arm2"))

    def subs():
        return dict(probe.node.get_subscriber_names_and_types_by_node("resolver", "/arm2"))

    wait_until(lambda: "/arm2/commands" in pubs() and "/arm2/resolver/arm_angle" in pubs(), 10,
               what="remapped publishers")
    wait_until(lambda: "/arm2/target_pose" in subs() and "/arm2/joint_states" in subs(), 10,
               what="namespaced subscriptions")
    assert "/forward_position_controller/commands" not in pubs()
    assert "/arm2/forward_position_controller/commands" not in pubs()
    pc = ParamClient(probe, "/arm2/resolver")
    # -p wins over --params-file, which wins over the defaults.
    assert pc.get("hysteresis_ratio", "dwell_time_s", "lambda_rate_max_deg_s") == [0.2, 0.2, 45.0]
    # The remapped pair works end to end: the node gets joint states.
    t0 = time.monotonic()
    def no_target_reported():
        return any(d.state == "holding: no target yet"
                   for name in list(probe.diags) if name != "srs_sim" for _, d in probe.diags[name].since(t0))

    wait_until(no_target_reported, 10, what="the remapped node reporting 'holding: no target yet'")
    assert node.alive() and sim.alive()


def test_shipped_params_file_loads(probe, procs):
    node = node_proc("--params-file", str(REPO / "msg_config" / "armangle_node.params.yaml"),
                     log_name="ros_args-params-file")
    procs.append(node)
    node.start()
    wait_until(lambda: ("armangle_node", "/") in probe.node_names(), 15, what="armangle_node in the graph")
    pc = ParamClient(probe)
    assert pc.get("hysteresis_ratio", "limit_margin_deg") == [0.05, 2.0]
    assert node.alive()


@pytest.mark.parametrize("args", [["-p", "hysteresis_ratio:=7.0"], ["-p", "limit_margin_deg:=-1.0"],
                                  ["-p", "robot:=no_such_robot"]])
def test_invalid_start_parameters_fail_with_message(args):
    r = subprocess.run([str(BIN / "armangle_node"), "--ros-args", *args], capture_output=True, text=True, timeout=20)
    out = r.stdout + r.stderr
    assert r.returncode != 0, f"armangle_node started with {args}:\n{out[-2000:]}"
    name = args[1].split(":=")[0]
    assert name in out, f"the error for {args} does not name {name}:\n{out[-2000:]}"
