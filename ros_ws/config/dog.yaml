# Bundled parameters of the three Bionic Dog nodes (any namespace, /dog by default), used by run_dog.sh and `make demo`.
# Every parameter is documented in docs/ros.md; values not listed keep their dataclass defaults.
/**:
  ros__parameters:
    decision_period_s: 0.05   # must be the same for all three nodes
    executor: events          # rclpy.experimental.EventsExecutor driven by spin_once

/**/sim_bridge:
  ros__parameters:
    mode: realtime            # run_dog.sh --lockstep switches sim and executor to lockstep
    seed: 0
    auto_reset: true
    episode_s: 10.0
    realtime_factor: 1.0
    status_period_s: 1.0

/**/joint_executor:
  ros__parameters:
    mode: realtime
    target_timeout_s: 0.5
    kp_nm_per_rad: 300.0
    kd_nms_per_rad: 8.0
    torque_limit_nm: 80.0

/**/dqn_decision:
  ros__parameters:
    mode: run
    policy: shipped
