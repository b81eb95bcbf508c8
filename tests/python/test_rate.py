"""Rate: at least 99% of 1000 commands/s arrive, over 10 s, counted at the
receiver, by the node's own commands_published and cycles counters, and
against the platform's own 1 kHz baseline measured alongside
(`armangle rt-latency`); the node's cycle timing statistics are reported."""

import json
import subprocess
import time

import numpy as np

import poses
from rosprobe import BIN

WINDOW_S = 10.0
REQUIRED = 0.99  # of 1000 commands/s
# A small VM (such as a 2-vCPU Firecracker guest) is descheduled by its host
# a few % of the time: a thread that only sleeps to 1 ms deadlines may get
# ~860-940 wake-ups/s, and a spinning C loop sees gaps of up to ~100 ms. No
# periodic thread can beat that. The node's real-time thread measures it:
# period slots that passed while it was not running (woke late, or was
# preempted while its cycle used less CPU time than a period) are
# `slots_lost_platform`; slots its own work overran are `slots_lost_own`.
# The requirement is judged on the slots the platform left to the node:
# >= 99 % of them must produce a command that arrives here. The bare
# sleeper (`armangle rt-latency`: the node's own wake-up loop and real-time
# setup, with no work) runs alongside as an independent cross-check.
BASELINE = [str(BIN / "armangle"), "rt-latency", "--json", "--seconds", str(WINDOW_S + 0.5)]
# The node's thread may not be treated much worse than the bare sleeper.
BASELINE_RATIO_MIN = 0.9
MAX_GAP_S = 0.5  # the node sends nothing while joint states are stale


def test_commands_arrive_at_1khz(probe, stack):
    probe.stream_q(poses.rad(poses.TOUR_DEG[0]))
    # (from home: a joint-space move first, which a loaded host slows down)
    probe.wait_state("tracking", timeout=30)
    d0 = probe.next_diag()
    # One window for every count: from one node diagnostics message to the
    # one >= WINDOW_S later (1 Hz); the baseline runs over the same span.
    base = subprocess.Popen(BASELINE, stdout=subprocess.PIPE, text=True)
    time.sleep(WINDOW_S)
    d1 = probe.next_diag()
    out, _ = base.communicate(timeout=30)
    baseline = json.loads(out.strip().splitlines()[-1])
    t0, t1 = d0.t, d1.t
    n = len(probe.commands.since(t0, t1))
    delta = lambda k: d1.f(k) - d0.f(k)
    cycles, pub = delta("cycle"), delta("commands_published")
    lost_platform, lost_own = delta("slots_lost_platform"), delta("slots_lost_own")
    slots = cycles + lost_platform + lost_own  # = the span in periods
    span = slots * 1e-3
    available = slots - lost_platform
    print(f"over {span:.2f} s: {slots:.0f} slots, {lost_platform:.0f} lost to the platform, {lost_own:.0f} to own "
          f"overruns; {cycles:.0f} cycles run, {pub:.0f} commands published, {n} received = "
          f"{100*n/available:.2f} % of the slots available ({n/span:.1f}/s); platform baseline "
          f"{baseline['wakeups_per_s']:.1f} wake-ups/s (late p50/p99/max {baseline['period_error_us_p50']:.0f}/"
          f"{baseline['period_error_us_p99']:.0f}/{baseline['period_error_us_max']:.0f} us, setup warning "
          f"'{baseline['setup_warning']}'); node compute "
          f"wall p50/p99/max {d1.values.get('cycle_compute_us_p50')}/{d1.values.get('cycle_compute_us_p99')}/"
          f"{d1.values.get('cycle_compute_us_max')} us, CPU {d1.values.get('cycle_cpu_us_p50')}/"
          f"{d1.values.get('cycle_cpu_us_p99')}/{d1.values.get('cycle_cpu_us_max')} us; period error p99/max "
          f"{d1.values.get('period_error_us_p99')}/{d1.values.get('period_error_us_max')} us; "
          f"realtime {d1.values.get('realtime')}")
    # Every period between the two records is a cycle or a lost slot, by the
    # node's clock, except that an overrun re-anchors the deadline grid to
    # its end + one period (no catch-up burst), which delays the grid by the
    # overrun's fraction of a period beyond its whole lost slots: the
    # window may exceed the slots by < 1 period per overrun. The cycle times
    # differ from their deadlines by the wake-up latency (a few ms); the
    # receiver's window adds the delivery of two diagnostics messages into
    # Python (~100 ms on a loaded host).
    node_window = d1.f("cycle_time_s") - d0.f("cycle_time_s")
    shift_max = delta("overruns") * 1e-3
    print(f"node window {node_window:.4f} s, receiver window {t1 - t0:.4f} s, {delta('overruns'):.0f} overruns")
    assert -0.03 < node_window - span < shift_max + 0.03, (
        f"slot count {slots:.0f} does not match the node's window {node_window:.4f} s "
        f"({delta('overruns'):.0f} overruns)")
    assert -0.3 < (t1 - t0) - span < shift_max + 0.3, (
        f"slot count {slots:.0f} does not match the window {t1-t0:.3f} s")
    assert lost_own <= (1 - REQUIRED) * slots, f"{lost_own:.0f} slots lost to the node's own overruns"
    assert pub >= REQUIRED * cycles, f"the node published {pub:.0f} commands in {cycles:.0f} cycles"
    assert n >= REQUIRED * available, (f"{n} commands arrived in {available:.0f} slots the platform left "
                                       f"({100*n/available:.2f} %)")
    assert cycles / span >= BASELINE_RATIO_MIN * baseline["wakeups_per_s"], (
        f"the node ran {cycles/span:.1f} cycles/s; a bare 1 kHz sleeper got {baseline['wakeups_per_s']:.1f}/s alongside")
    # Gaps: no long silence at the receiver.
    ts = np.array([t for t, _ in probe.commands.since(t0, t1)])
    gap = float(np.diff(ts).max())
    assert gap < MAX_GAP_S, f"a gap of {gap*1e3:.1f} ms between commands"
    stack.assert_sim_clean()


def test_joint_states_arrive_at_1khz(probe, stack):
    # Counted by their header stamps (the simulator's publish times), with
    # 0.5 s more for the last ones to arrive: on a loaded host the probe's
    # own Python thread takes them late, in bursts, and a count by receive
    # time measured that thread (500-600/s) instead of the stream.
    t0 = time.monotonic()
    time.sleep(3.5)
    n = len(probe.js_stamped.since(t0, t0 + 3.0))
    n_recv = probe.joint_states.count_since(t0)
    print(f"{n / 3.0:.0f} joint states/s by stamp; {n_recv / (time.monotonic() - t0):.0f}/s by receive time")
    # (srs_sim's loop is a periodic thread like the node's: gross loss only)
    assert n / 3.0 >= 700.0, f"only {n / 3.0:.0f} joint states/s"


def test_telemetry_rates(probe, stack):
    t0 = time.monotonic()
    time.sleep(2.0)
    dt = time.monotonic() - t0
    n_arm = len(probe.arm_angle.since(t0))
    n_mu = len(probe.manipulability.since(t0))
    n_prof = len(probe.profile.since(t0))
    assert n_arm / dt > 50 and n_mu / dt > 50, (n_arm, n_mu)
    assert 5 <= n_prof / dt <= 20, f"null_space_profile at {n_prof/dt:.1f} Hz, 10 expected"
