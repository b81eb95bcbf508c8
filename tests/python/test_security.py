"""SROS2: a keystore made by `armangle keystore`, a secured srs_sim +
armangle_node + `armangle demo-targets` + `armangle watch` (the secured
observer), and the session's rclpy probe as the unsecured attacker (rclpy
from PyPI has no DDS-Security, so it cannot be a secured peer).

- the secured arm tracks the secured targets, commands flow at ~1 kHz;
- the unsecured probe receives none of it, and its target poses and joint
  states do not move the arm;
- Enforce with a missing enclave: the node exits non-zero and says why;
  Permissive: it starts unsecured and warns;
- an enclave whose permissions do not allow publishing /target_pose cannot
  publish it.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import time

import numpy as np
import pytest

import kin
from rosprobe import BIN, NODE_STATUS, Proc, node_proc, sim_proc, wait_until

ENCLAVES = ["/armangle_node", "/srs_sim", "/armangle_demo", "/armangle_watch"]


def armangle(*args: str) -> str:
    r = subprocess.run([str(BIN / "armangle"), *args], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, f"armangle {' '.join(args)}: {r.stderr}"
    return r.stdout


@pytest.fixture(scope="module")
def keystore(tmp_path_factory):
    ks = tmp_path_factory.mktemp("sros2") / "keystore"
    armangle("keystore", "create", str(ks))
    for e in ENCLAVES:
        armangle("keystore", "enclave", str(ks), e)
    armangle("keystore", "enclave", str(ks), "/restricted", "--publish", "/joint_states")
    return ks


def secure_env(ks, strategy="Enforce", **extra) -> dict:
    env = {"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_KEYSTORE": str(ks),
           "ROS_SECURITY_STRATEGY": strategy}
    env.update(extra)
    return env


@contextlib.contextmanager
def environ(values: dict):
    """os.environ with `values` while a process starts (Proc copies it)."""
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def start(proc: Proc, env: dict) -> Proc:
    with environ(env):
        proc.start()
    return proc


def cli_proc(name: str, *args: str, log_name: str) -> Proc:
    return Proc(name, [str(BIN / "armangle"), *args], log_name)


def watch_lines(p: Proc) -> list[dict]:
    """The JSON lines `armangle watch` printed so far."""
    try:
        text = p.log_path.read_text(errors="replace")
    except OSError:
        return []
    out = []
    for line in text.splitlines():
        if line.startswith("{"):
            with contextlib.suppress(json.JSONDecodeError):
                out.append(json.loads(line))
    return out


@pytest.fixture
def procs():
    started: list[Proc] = []
    yield started
    for p in reversed(started):
        p.stop()


def test_secured_stack_tracks_and_unsecured_peers_are_shut_out(probe, procs, keystore):
    env = secure_env(keystore)
    t0 = time.monotonic()
    watch = start(cli_proc("armangle_watch", "watch", "--ros-args", "-e", "/armangle_watch",
                           log_name="security-watch"), env)
    procs.append(watch)
    procs.append(start(sim_proc("-e", "/srs_sim", log_name="security-srs_sim"), env))
    procs.append(start(node_proc("-e", "/armangle_node", log_name="security-armangle_node"), env))

    def flowing():
        ls = watch_lines(watch)
        return len(ls) >= 2 and ls[-1]["commands"] > 800 and ls[-1]["joint_states"] > 800

    wait_until(lambda: flowing() or not all(p.alive() for p in procs), 25,
               what="secured commands and joint states at ~1 kHz (armangle watch)")
    for p in procs:
        assert p.alive(), f"{p.name} exited:\n{p.log_tail()}"
        # the whole log: the unsecured probe's discovery floods the tail with
        # refused-message errors
        assert "DDS security: enclave" in p.log_path.read_text(errors="replace"), \
            f"{p.name} not secured:\n{p.log_tail()}"
    q0 = np.array(watch_lines(watch)[-1]["q"])
    assert q0.shape == (7,)

    # The unsecured attacker: its targets and joint states must not move the
    # arm, and it must not see a single command or joint state.
    t_att = time.monotonic()
    q_far = q0 + np.array([0.4, -0.3, 0.3, 0.4, -0.3, 0.3, 0.3])
    probe.stream_q(q_far)
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:
        probe.publish_joint_state(kin.JOINT_NAMES, q_far)
        time.sleep(0.01)
    probe.stop_stream()
    probe.close_joint_state_publisher()
    n_before = len(watch_lines(watch))
    wait_until(lambda: len(watch_lines(watch)) >= n_before + 1, 3, what="a watch line after the attack")
    after = [ln for ln in watch_lines(watch) if ln["t_s"] > 0 and ln["q"]][-4:]
    for ln in after:
        dq = np.abs(np.array(ln["q"]) - q0).max()
        assert dq < 1e-3, f"the unsecured publisher moved the arm by {dq} rad: {ln}"
        assert ln["commands"] > 800, f"commands stalled under attack: {ln}"
    assert probe.commands.count_since(t0) == 0, "the unsecured subscriber received commands"
    # (it hears its own joint states, and only those)
    theirs = [q for _, q in probe.joint_states.since(t0) if np.abs(np.asarray(q) - q_far).max() > 1e-9]
    assert not theirs, f"the unsecured subscriber received {len(theirs)} joint states of the secured sim"
    assert probe.diags[NODE_STATUS].count_since(t0) == 0, "the unsecured subscriber received diagnostics"
    assert time.monotonic() - t_att < 10

    # The secured target publisher moves it.
    demo = start(cli_proc("armangle_demo", "demo-targets", "--waypoints", "1", "--move-s", "1.5",
                          "--dwell-s", "1", "--ros-args", "-e", "/armangle_demo",
                          log_name="security-demo"), env)
    procs.append(demo)
    moved = lambda: any(ln["q"] and np.abs(np.array(ln["q"]) - q0).max() > 0.05 for ln in watch_lines(watch))
    wait_until(lambda: moved() or not demo.alive() and not moved(), 15, what="the arm following the secured targets")
    assert moved(), f"the arm did not follow the secured demo targets:\n{demo.log_tail()}"
    rates = [ln["commands"] for ln in watch_lines(watch)[1:]]
    print(f"secured commands/s (armangle watch, 1 s windows): {rates}")
    assert np.median(rates) > 900, rates
    assert probe.commands.count_since(t0) == 0


def test_enforce_missing_enclave_exits_with_reason(keystore):
    p = start(node_proc("-e", "/no_such_enclave", log_name="security-enforce"), secure_env(keystore))
    try:
        wait_until(lambda: not p.alive(), 15, what="armangle_node to exit under Enforce")
        rc = p.returncode()
        log = p.log_tail(50)
    finally:
        p.stop()
    assert rc not in (0, None), log
    assert "Enforce" in log and "no_such_enclave" in log and "does not exist" in log, log


def test_permissive_missing_enclave_starts_unsecured_and_warns(probe, keystore):
    env = secure_env(keystore, strategy="Permissive")
    p = start(node_proc("-e", "/no_such_enclave", log_name="security-permissive"), env)
    t0 = time.monotonic()
    try:
        # unsecured: the rclpy probe sees its diagnostics
        wait_until(lambda: probe.diags[NODE_STATUS].count_since(t0) > 0 or not p.alive(), 20,
                   what="diagnostics of the unsecured node")
        assert p.alive(), p.log_tail()
        log = p.log_tail(200)
    finally:
        p.stop()
    assert "UNSECURED" in log and "no_such_enclave" in log, log


def test_enclave_without_publish_permission_is_refused(keystore):
    p = start(cli_proc("armangle_demo", "demo-targets", "--waypoints", "1", "--ros-args",
                       "-e", "/restricted", log_name="security-restricted"), secure_env(keystore))
    try:
        wait_until(lambda: not p.alive(), 20, what="demo-targets to be refused")
        rc = p.returncode()
        log = p.log_tail(50)
    finally:
        p.stop()
    assert rc not in (0, None), log
    assert "not allowed by security" in log and "rt/target_pose" in log, log
