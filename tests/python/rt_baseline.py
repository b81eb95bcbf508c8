"""The platform's own 1 kHz baseline: a thread that does nothing but wake
at absolute 1 ms deadlines (SCHED_FIFO where permitted, the node's deadline
policy: after a late wake the missed slots are skipped), for a given time.
Prints one JSON line: cycles run, wall time, and the wake-up lateness
percentiles. Run next to the node, it tells how many cycles per second this
machine lets any periodic thread have; the node is judged against it.

    python rt_baseline.py SECONDS [FIFO_PRIORITY]
"""

import json
import os
import sys
import time

PERIOD_NS = 1_000_000


def main():
    secs = float(sys.argv[1])
    prio = int(sys.argv[2]) if len(sys.argv) > 2 else 80
    fifo = False
    if prio > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
            fifo = True
        except OSError:
            pass
    t0 = time.monotonic_ns()
    end = t0 + int(secs * 1e9)
    deadline = t0 + PERIOD_NS
    late = []
    cycles = 0
    while deadline < end:
        now = time.monotonic_ns()
        if deadline > now:
            # Python >= 3.11 sleeps with clock_nanosleep to an absolute monotonic deadline
            time.sleep((deadline - now) * 1e-9)
        wake = time.monotonic_ns()
        late.append(wake - deadline)
        cycles += 1
        deadline += PERIOD_NS
        if wake >= deadline:
            deadline = wake + PERIOD_NS
    wall = (time.monotonic_ns() - t0) * 1e-9
    late.sort()
    q = lambda f: late[min(len(late) - 1, int(f * len(late)))] / 1e3
    print(json.dumps({"cycles": cycles, "wall_s": wall, "rate_hz": cycles / wall, "fifo": fifo,
                      "late_us_p50": q(0.5), "late_us_p99": q(0.99), "late_us_max": late[-1] / 1e3}))


if __name__ == "__main__":
    main()
