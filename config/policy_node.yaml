# policy_node: the next 0.45 m step_goal and the predicted social_plan.
policy_node:
  ros__parameters:
    model_path: models/rlslm_generalist.zip   # bundled model; '' = greedy SLM policy
    sigma: 0.5                 # weight of the social discomfort term (0..24; the paper uses 0.5)
    goal_tolerance_m: 0.1
    step_tolerance_m: 0.05
    input_timeout_s: 1.0       # persons / robot_pose older than this stop all output
    frame_id: map
    lookahead_steps: 2         # greedy policy lookahead (steps)
    plan_max_steps: 200
    room_width_m: 15.0
    room_height_m: 15.0
    slm_variant: full
    max_persons: 10000
    person_change_m: 0.05
    summary_period_s: 10.0
    check_rate_hz: 10.0
    warn_throttle_s: 2.0
