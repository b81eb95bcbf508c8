# Parameters of armangle_node (ROS 2 params file; `--params-file` and
# `-p name:=value` override). Read-only parameters cannot be set at run time
# (`ros2 param set` answers "read-only at run time: <name>").
/**:
  ros__parameters:
    robot: kuka_iiwa14_r820          # preset name, YAML path, urdf:PATH or robot_description (read-only)
    base_frame: ""                   # "" = the robot's base_frame, e.g. world (read-only)
    limit_margin_deg: 2.0            # joint limits tightened by this [deg], [0, 20] (read-only)
    following_error_deg: [5.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0]  # hold at the measured joints beyond this distance from the command [deg], each (0, 90] (read-only)
    cycle_period_us: 1000            # control period [us], [250, 20000] (read-only)
    sweep_step_deg: 1.0              # arm-angle grid step [deg], [0.25, 10] (read-only)
    hysteresis_ratio: 0.05           # switch peaks if mu_new >= (1 + h) mu_tracked, [0, 1]
    dwell_time_s: 0.05               # ... for this long [s], [0, 10]
    lambda_rate_max_deg_s: 45.0      # max |d lambda/dt| [deg/s], (0, 720]
    lambda_accel_max_deg_s2: 90.0    # max |d2 lambda/dt2| [deg/s^2], (0, 7200]
    target_timeout_s: 0.5            # hold when the target is older [s], (0, 3600]
    joint_state_timeout_s: 0.25      # hold when joint states are older [s], (0, 10]
    command_interface: float64_multi_array   # or joint_trajectory (read-only)
    realtime_priority: 80            # SCHED_FIFO priority, 0 = normal scheduling (read-only)
    lock_memory: true                # mlockall at start-up (read-only)
    cpu_affinity: -1                 # pin the control thread to this CPU (the node's other threads keep off it), -1 = no pinning (read-only)
    cpu_dma_latency_us: 0            # hold /dev/cpu_dma_latency at this [us] while running, -1 = leave it (read-only)
    deadline_spin_us: 0              # wake this long [us] before each deadline and busy-wait to it, 0 = sleep to it (read-only)
    cache_warm_up: false             # in that spin, run the step once on a shadow controller so the real one finds warm caches; needs deadline_spin_us > 0 (read-only)
    telemetry_rate_hz: 100.0         # ~/arm_angle, ~/manipulability [Hz] (read-only)
    profile_rate_hz: 10.0            # ~/null_space_profile [Hz] (read-only)
    diagnostics_rate_hz: 1.0         # /diagnostics [Hz] (read-only)
    markers_rate_hz: 20.0            # ~/markers (RViz MarkerArray) [Hz], (0, 100] (read-only)
