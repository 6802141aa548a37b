# The world of uav-relay-marl: every node and offline tool reads this file.
# Values marked *paper* are fixed by the paper; all others are our choices (see README).
# Regenerate from the dataclass defaults: python -m uav_common.default_config world.yaml PATH
/**:
  ros__parameters:
    world:
      # *paper*: side of the square ground area, in m; x and y lie in [0, area_size_m].
      area_size_m: 120.0
      # *paper*: lowest UAV altitude, in m.
      altitude_min_m: 15.0
      # *paper*: highest UAV altitude, in m.
      altitude_max_m: 35.0
      # *paper*: number of UAV relays N_U.
      num_uavs: 5
      # *paper*: number of ground user pairs N_C (a source S_n and a destination D_n each).
      num_pairs: 5
      # *paper*: static jammer positions, flattened (x, y, z) per jammer, in m.
      jammer_positions_m: [2.0, 2.0, 1.5, 8.0, 8.0, 1.5]
      # *paper*: transmit power of every jammer (always on), in W.
      jammer_power_w: 0.5
      # *paper*: alpha in G = d^-alpha (deterministic path loss, no fading).
      path_loss_exponent: 2.0
      # *paper*: bandwidth W of the relay band, in Hz.
      bandwidth_hz: 1230000.0
      # *paper*: the UAV transmit power levels, in W (3 levels x 7 moves = 21 actions).
      power_levels_w: [0.05, 0.12, 0.25]
      # sigma^2, in W: kTB at 290 K over 1.23 MHz (-113 dBm) plus a 9 dB receiver noise figure.
      noise_power_w: 4.0e-14
      # Uplink power of every source user, in W: a handheld/vehicle radio below the UAVs' max.
      user_tx_power_w: 0.1
      # Antenna height of ground users, in m: the jammers' height, a vehicle-mounted antenna.
      user_height_m: 1.5
      # Distances below this count as this in the path loss, in m: keeps d^-alpha finite.
      min_link_distance_m: 1.0
      # Most pairs one UAV relays at once; it shares W equally among them (FDMA).
      max_pairs_per_uav: 5
      # Horizontal distance of one N/S/E/W move, in m: about 4 m/s at 1 s per step.
      move_step_m: 4.0
      # Vertical distance of one up/down move, in m: multirotor climb rates are below cruise.
      climb_step_m: 2.0
      # Simulated time of one step, in s (sets energy per step and /clock).
      step_duration_s: 1.0
      # GCV speed, in m per step, moving by random waypoint (uniform waypoints in the area).
      user_speed_m_per_step: 1.0
      # 'independent' (each user its own random waypoint) or 'convoy' (D_n moves with S_n).
      user_mobility: independent
      # Convoy mobility: D_n keeps this distance from S_n, in m (a heading drawn per episode).
      convoy_spacing_m: 30.0
      # Steps per episode; an episode that reaches it is truncated (bootstrapping is valid).
      episode_length: 100
      # UAV battery energy at reset, in J: enough for one episode of continuous climbing.
      battery_capacity_j: 20000.0
      # Power drawn when hovering, in W (every step costs at least this times the step).
      hover_power_w: 100.0
      # Extra power of a horizontal move, in W.
      move_power_w: 40.0
      # Extra power of a climb, in W (a descent costs only hover power).
      climb_power_w: 80.0
      # Two UAVs closer than this, in m, have collided; the safety mask never lets that happen.
      collision_distance_m: 5.0
      # UAV pairs closer than this, in m, pay a collision-risk penalty rising to 1 at contact.
      risk_distance_m: 15.0
      # Apply the safety mask to every policy's actions (the paper's setting); off for study.
      safety_mask: true
      # K: ground users (sources and destinations) in each UAV's local observation.
      obs_num_users: 4
      # Order of the K users in o_i: 'distance' (nearest first) or 'index' (S_1..S_C, D_1..D_C).
      obs_order: distance
      # o_i: 'paper' (own state, K users), 'extended' (+ users' roles, partners, M UAVs) or
      # 'pairs' (every pair, nearest midpoint first, + M UAVs; K and obs_order unused).
      obs_mode: paper
      # M: other UAVs (nearest first) whose relative positions the 'extended'/'pairs' o_i holds.
      obs_num_uavs: 2
      # 'pairs' o_i only: also one flag per pair slot, 1 where the UAV itself relays the pair.
      obs_relayed: false
      # 'pairs' o_i only: its pair slots nearest midpoint first ('distance') or in pair order
      # ('index': slot n is always pair n, so an actor can tell the pairs apart).
      obs_pair_order: distance
      # R_i of r_i: 'relay' (what UAV i relays; paper) or 'marginal' (team - team without i).
      credit: relay
      # Inter-UAV distance at which the spacing part of R_coop saturates, in m.
      ideal_spacing_m: 30.0
      # Weight of total throughput (per Mbit/s) in the global reward R_t (initial value).
      w_thr: 1.0
      # Weight of the cooperation bonus R_coop in R_t (initial value).
      w_coop: 0.5
      # Weight of the collision-risk penalty P_col in R_t (initial value, curriculum-driven).
      w_col: 2.0
      # Weight of the flight-energy penalty P_fly in R_t (initial value).
      w_fly: 0.1
      # Weight of the UAV's own relayed throughput (per Mbit/s) in its individual reward r_i.
      alpha_thr: 1.0
      # Weight of the assignment bonus B_assign in r_i.
      alpha_assign: 0.2
      # Weight of the shared collision-risk penalty in r_i.
      alpha_col: 1.0
      # How a step is computed: 'numpy' (the reference), 'numba' (compiled) or 'auto'.
      kernel: numpy
