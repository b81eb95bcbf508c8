# Parameters of srs_sim (ROS 2 params file; `--params-file` and
# `-p name:=value` override).
/**:
  ros__parameters:
    robot: kuka_iiwa14_r820                       # preset name or YAML path (read-only)
    home_deg: [0.0, 30.0, 0.0, -60.0, 0.0, 60.0, 0.0]  # start configuration [deg] (read-only)
    latency_ms: 0.0                               # command-to-motion latency [ms], whole 1 ms command cycles, [0, 64] (read-only)
    noise_rad: 0.0                                # Gaussian noise on published positions [rad], [0, 0.1] (read-only)
    rate_hz: 1000.0                               # /joint_states and simulation rate [Hz] (read-only)
    seed: 1                                       # noise seed (read-only)
    realtime_priority: 70                         # SCHED_FIFO priority of the sim loop, 0 = normal scheduling (read-only)
    freeze: false                                 # the arm stands still whatever it is commanded (settable at run time)
