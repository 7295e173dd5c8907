# comfort_field_node: the SLM comfort field as nav_msgs/OccupancyGrid on social_costmap.
# cost = round(100 * min(F, saturation) / saturation), F = summed F' of all persons.
# The grid: a rolling window around the robot, else the extent of the map (from `map`), else
# the fixed grid below until a map arrives.
comfort_field_node:
  ros__parameters:
    resolution_m: 0.05
    width_m: 15.0              # fixed grid (before a map) or rolling window: extent along x (m)
    height_m: 15.0
    origin_x_m: 0.0            # fixed grid before a map: lower-left corner (m)
    origin_y_m: 0.0
    rolling_window: false      # true: a width_m x height_m window centred on robot_pose
    rate_hz: 10.0              # maximum update rate (Hz); updates only when inputs change
    keepalive_s: 5.0           # republish an unchanged grid this often (s)
    saturation: 1.0            # F mapped to cost 100 (one person's F' is at most 1)
    heading_mode: goal         # goal | robot_yaw | fixed (docs/design.md section 2)
    fixed_yaw_rad: 0.0
    slm_variant: full          # full | wo_hrsc | wo_hisc | wo_cac
    field_threads: 2           # bands of rows computed in parallel (1: one thread)
    frame_id: map
    max_persons: 10000
    input_timeout_s: 2.0
    summary_period_s: 10.0
    warn_throttle_s: 2.0
    max_map_cells: 4194304     # maps with more cells (width x height) are refused (at most 2048 x 2048)
    # Person tracking of the `persons` detections, as in policy_node.
    detection_yaw: auto        # pose | velocity | auto (the orientation unless it is the identity quaternion)
    track_max_coast_s: 1.0     # a person missed by the detector is coasted this long (s)
    track_gate_m: 1.0
    track_max_speed_mps: 3.0
    track_confirm_hits: 2
    track_standing_max_mps: 0.15
    # Detections in the robot's own frame are placed in frame_id with the robot pose at their stamp.
    robot_frame: base_link
    robot_frame_max_gap_s: 0.25   # that needs a robot_pose this close to the detections' stamp (s)
