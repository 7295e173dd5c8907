# policy_node: the next step_goal (a 0.45 m step, a half step or a stay) and the predicted social_plan.
# Whole numbers are accepted for decimal parameters (as doubles).
policy_node:
  ros__parameters:
    model_path: models/rlslm_generalist.zip   # bundled model; '' = greedy SLM policy
    sigma: 2.0                 # weight of social comfort (0..24); calibrated on the paper's ratings (its nominal 0.5)
    goal_tolerance_m: 0.1
    step_tolerance_m: 0.05
    input_timeout_s: 1.0       # persons / robot_pose older than this stop all output
    frame_id: map
    lookahead_steps: 2         # greedy policy lookahead (steps)
    plan_max_steps: 200
    slm_variant: full
    max_persons: 10000         # persons messages with more detections are skipped
    person_change_m: 0.05      # tracked persons moving this far re-choose the pending step (m)
    summary_period_s: 10.0
    check_rate_hz: 10.0        # staleness check, stay timing and person_markers rate (Hz)
    warn_throttle_s: 2.0
    # The static map arrives on `map` (nav_msgs/OccupancyGrid, latched); without one: free space.
    max_map_cells: 4194304     # maps with more cells (width x height) are refused (at most 2048 x 2048)
    # Person tracking of the `persons` detections (PoseArray without ids or velocities).
    detection_yaw: auto        # pose | velocity | auto (the orientation unless it is the identity quaternion)
    track_max_coast_s: 1.0     # a person missed by the detector is coasted this long (s)
    track_gate_m: 1.0          # association gate around a track's prediction (m)
    track_max_speed_mps: 3.0   # no track is faster; a faster jump starts a new track (m/s)
    track_confirm_hits: 2      # detections that confirm a new person
    track_standing_max_mps: 0.15   # a slower track stands (detector noise gives standing persons a speed) (m/s)
    # Detections in the robot's own frame are placed in frame_id with the robot pose at their stamp.
    robot_frame: base_link
    robot_frame_max_gap_s: 0.25   # that needs a robot_pose this close to the detections' stamp (s)
