# The default configuration: every key of guidance.config.Config at its default value.
# `guidance mission --config configs/default.yaml` is the same run as no --config at all;
# tests/test_cli.py checks that this file and config_from_dict({}) are equal.
# Sources: "paper VII" etc. = sections of the paper ("Fuel Efficient Moving Target Tracking
# using POMDP with Limited FOV Sensor"); "SPEC" = a value the project spec pins where the paper
# is silent (see README, "The model"); "ours" = our choice, with the reason.
# Every number has bounds no real use comes near (guidance/config.py says each): a run lasts
# one planning step to a day of vehicle time, an in-process run takes at most 1,000,000 physics
# steps, time steps are at least 1 ms, speeds at most 100 m/s, |origin.lat_deg| at most 85.

# paper: the paper's model exactly; robust: expected detection (p_vis) in the planner and
# negative information in the tracker (SPEC, "Two modes"); lookahead: robust, and past the
# 12 s horizon the lead-pursuit law flies planner.tail_steps more steps whose cost counts (a
# rollout's cost-to-go; README, "Beyond the paper"). lookahead is the product's default
# (README, "Choosing a mode"); `mode: paper` with planner.lambda2 at "default" is the paper's
# model at its first ratio, 1:0
mode: lookahead

scenario:
  n_targets: 1                  # paper VII: one and two targets; one is the base case
  altitude_m: 500.0             # paper VII flies 200, 500 and 1000 m; ours: the middle one
  duration_s: 400.0             # paper VII: 400 s runs
  target_speed_m_s: 10.0        # paper VII: 10 m/s, constant heading
  target_spawn_radius_m: 200.0  # SPEC scenario generator: uniform within 200 m of the UAV
  heading_spread_deg: 45.0      # SPEC: further targets' headings = first's + U[-45, 45] deg
  init_pos_sigma_m: 10.0        # SPEC: initial track = true position + N(0, 10^2 m^2)
  init_pos_var_m2: 100.0        # SPEC: initial covariance diag(100, 100, 50, 50)
  init_vel_var_m2_s2: 50.0      # SPEC: same; the initial velocity estimate is 0
  wind_speed_m_s: 0.0           # still air, as the paper flies (issue 11: a steady wind)
  wind_from_deg: 0.0            # where the wind comes from, clockwise from north; or random
  gust_sigma_m_s: 0.0           # Gauss-Markov gust per axis, time constant 27 s (models.wind)

uav:
  min_speed_m_s: 16.0           # paper VII: 16 to 25 m/s
  max_speed_m_s: 25.0           # paper VII
  max_bank_deg: 30.0            # paper VII: |bank| <= 30 deg
  max_accel_m_s2: 2.0           # SPEC pin (paper silent): forward acceleration -2 to +2 m/s^2
  initial_speed_m_s: 20.0       # SPEC scenario generator: start at the origin at 20 m/s

camera:
  sensor_width_mm: 5.0          # paper VII: focal plane 5 mm x 3 mm (50.5 deg cross-track)
  sensor_height_mm: 3.0         # paper VII (31.6 deg along-track)
  focal_length_mm: 5.3          # paper VII
  frame_period_s: 2.0           # ours: one frame per planning step T, the paper's observation
                                #   times k; must be a whole multiple of sim.physics_dt_s
  p_detect: 1.0                 # SPEC: detection probability 1 in the FOV (< 1 tests JPDA)
  clutter_per_frame: 0.0        # SPEC: Poisson clutter per frame in the footprint, off
  range_sigma_frac: 0.1         # paper III / SPEC: sigma_range = 0.10 r_eff
  angle_sigma_rad: 0.01         # paper III / SPEC: sigma_angle = 0.01 r_eff (q = 0.01 rad)
  r_eff_b_m: 10.0               # paper III / SPEC: r_eff = sqrt(r^2 + b^2), b = 10 m

tracker:
  accel_noise_var_m2_s4: 0.1    # SPEC pin: CV model, white-noise accel variance 0.1 per axis
  gate_prob: 0.999              # ours: chi-square (2 dof) JPDA gate, d^2 = 13.8; a true
                                #   detection falls outside once in 1000, clutter is off anyway
  neg_info_points: 256          # SPEC (robust item 2): 256 fixed Sobol points for the
                                #   "looked and saw nothing" update
  ring_components: 8            # ours, lookahead mode only: a track whose velocity is
                                #   unknown (the cue's, a ROI's, a restart's) as a ring of
                                #   this many Gaussians over its heading, with the prior's
                                #   mean and covariance (guidance.tracker.ring); 0: one
                                #   Gaussian. 8: both of two targets seen at 200 m in every
                                #   run measured (README, "The ring")

planner:
  kind: nbo                     # ours: NBO global search; slsqp = the fmincon-like baseline;
                                #   clairvoyant = NBO on the true targets (in process only)
  step_s: 2.0                   # paper VII: planning step T = 2 s
  horizon_steps: 6              # paper VII: horizon H = 6 steps (12 s)
  replan_period_s: 4.0          # paper VII: apply u0 and u1 (4 s), then replan
  lambda1: 1.0                  # paper VII: burn ratio lambda1:lambda2
  lambda2: default              # ours: the mode's ratio, 1:400 in lookahead (the fuel its
                                #   sweep saves for the error it costs: README, "Choosing a
                                #   mode"), 1:0 in paper and robust (the paper's first ratio,
                                #   tracking only); or a number
  wtp_gamma: 250.0              # paper VII: WTP gamma = 250
  pvis_rings: 4                 # SPEC (robust item 1): p_vis on 4 rings of 8 points
  pvis_per_ring: 8              # SPEC
  seed: 0                       # ours: seeds the NBO optimiser's differential evolution (its
                                #   draws are made once per planner: same belief, same plan)
  wind_aware: true              # ours: the plan drifts with the wind (in process the world's
                                #   steady wind; in the daemon the vehicle's WIND, else its
                                #   estimate); false: the paper's still-air plan in any wind
  tail_steps: 8                 # ours, lookahead mode only: steps past the horizon ...
  tail_step_s: 4.0              #   ... of this length (32 s more: 44 s in all)

sim:
  physics_dt_s: 2.0             # ours: the in-process world's step (guidance mission,
                                #   experiments), the planner's T, so it integrates the same
                                #   explicit-Euler kinematics (SPEC) the planner predicts with
  vehicle_dt_s: 0.02            # ours: sim-vehicle's tick, 50 Hz of vehicle time (its 20 Hz
                                #   ATTITUDE needs <= 0.05); divides step_s and frame_period_s
  loiter_bank_deg: 20.0         # ours: sim-vehicle's loiter after the 3 s attitude-target
                                #   timeout; <= uav.max_bank_deg (sim-vehicle --loiter-bank-deg)
  battery_low_pct: 20.0         # ours: sim-vehicle's battery is low below this % remaining
                                #   (BATTERY_STATUS charge_state LOW, a STATUSTEXT), as
                                #   ArduPlane's BATT_LOW_MAH; 0: never
  battery_critical_pct: 10.0    # ours: ... critical below this: RTL (ArduPlane's BATT_CRT_MAH
                                #   with BATT_FS_CRT_ACT = RTL); 0: never. The 5 Ah pack lasts
                                #   about 2,400 s, so missions up to about 1,900 s never see
                                #   either level

origin:
  lat_deg: 39.0                 # SPEC: geodetic origin of the local NED frame
  lon_deg: -84.0                # SPEC
  alt_amsl_m: 300.0             # SPEC: 300 m above mean sea level

daemon:
  plan_deadline_s: 0.5          # ours: vehicle seconds a plan may take after the instant it
                                #   answers before it counts as late (guidance --plan-deadline)
  position_max_age_s: 1.0       # ours: vehicle seconds a position may be old and be planned
                                #   from (10 samples at 10 Hz); older: GLOBAL_POSITION_INT for
                                #   a stale LOCAL_POSITION_NED, with neither no commands
  attitude_max_age_s: 1.0       # ours: the same for ATTITUDE's roll (no substitute)
  airspeed_max_age_s: 1.0       # ours: the same for VFR_HUD's airspeed (the ground speed then)
  camera_max_age_s: 6.0         # ours: three frames at 2 s (keep it above the camera's
                                #   frame period); an older frame is not used
  turn_rate_factor: 1.0         # ours: k of the planner's turn, theta' = theta + k g dt
                                #   tan(phi) / V (1: the paper's coordinated turn); fit: the
                                #   k the daemon measures in flight, flown against planned
                                #   course between plans (1 until 20 s of turning). Measured
                                #   and recorded either way (ArduPlane SITL 0.60-0.65)
  wind_triangle: false          # ours: where the vehicle sends no WIND, plan with the
                                #   daemon's wind triangle (ground velocity less airspeed
                                #   along the yaw; needs the true airspeed, which PX4's SIH
                                #   and ArduPlane's VFR_HUD do not give); recorded either way

fuel:
  table_file: null              # ours: the aircraft's own power table (guidance fit-power
                                #   writes one; a relative path is from the working
                                #   directory); null: the paper's Table I

publish:                        # what the daemon shows a ground station (read by guidance
                                #   --mavlink only)
  enabled: true                 # ours: false sends neither message, whatever the rates
  geo_status_hz: 1.0            # ours: the primary track as CAMERA_TRACKING_GEO_STATUS (276)
  tracks_hz: 1.0                # ours: every track as ADSB_VEHICLE (246), the message that
                                #   QGroundControl, MAVProxy and Mission Planner draw on
                                #   their maps; callsign TRK1, TRK1LOST while lost
  adsb_on_px4: false            # ours: PX4 takes ADSB_VEHICLE as air traffic ("Traffic
                                #   alert" for each track in SITL; it lands or returns if
                                #   NAV_TRAFF_AVOID says so): no tracks to PX4 unless true

lost:                           # the lost-target rule (guidance --mavlink)
  after_s: 60.0                 # ours: lost after this long without a detection (from the
                                #   mission's start or its ROI if never detected)
  sigma_m: 200.0                # ours: or, once detected, when its position sigma (sqrt of
                                #   the trace) is over this
  action: search                # ours: once every track is lost: search (plan on, today's
                                #   behaviour), loiter (circle the last estimate until a
                                #   detection), rtl, or hand_back (the autopilot's own loiter:
                                #   ArduPlane LOITER, PX4 Hold); STATUSTEXT either way

roi:                            # a ground station's "set ROI here" (MAV_CMD_DO_SET_ROI_LOCATION)
  sigma_m: 200.0                # ours: the track it sets starts there with this position
                                #   sigma, velocity 0 with scenario.init_vel_var_m2_s2 (a ROI
                                #   300 m from a target 1 km off, 4 seeds: first detection
                                #   8-86 s after it, mean 50 s; 10-104 s, mean 70 s at 100 m)
