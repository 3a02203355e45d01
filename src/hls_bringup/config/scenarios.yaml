# The experiment graph and its scenarios: the single description read by `hls run` and by
# launch/ballscrew_graph.launch.py, so the tested runner and the launch file cannot drift.
#
# Each node starts with its package's own params file (config/<node>.yaml); a case and a
# scenario add overrides, keyed by node name, in ROS dotted parameter names.
nodes:
  - {package: hls_design, executable: design_node, name: design_node}
  - {package: ballscrew_sim, executable: sim_node, name: ballscrew_sim}
  - {package: hls_controller, executable: controller_node, name: hls_controller}
  - {package: hls_controller, executable: reference_node, name: reference_node}
  - {package: hls_tools, executable: recorder, name: recorder}
  # the live view (Foxglove WebSocket server): only with `hls run --view` / launch view:=true
  - {package: hls_tools, executable: foxglove_bridge, name: foxglove_bridge}

# Applied to every run: sim time where a node keeps time, a lockstep simulator and a
# controller whose lifecycle the runner drives (autostart: false; the simulator's activation
# is the go, once every subscriber is matched, and the controller activates with its gains),
# and frequent recorder counts (the runner stops the publishers only once the bag holds
# every step). The design node and the reference node keep no time, so they are spared the
# 10 kHz /clock: the reference node publishes its trajectory once, its point times taken
# from the profile, not from a clock (a streaming reference, output: stream, follows /clock
# by its own subscription; only a stream with publish_period_s > 0 needs use_sim_time: true).
common:
  ballscrew_sim: {mode: lockstep, autostart: false, lockstep_republish: false}
  hls_controller: {use_sim_time: true, autostart: false}
  recorder: {use_sim_time: true, diagnostics_period_s: 0.2}

cases:
  case1:   # Ŵ(s) = 10/s: the same low-frequency gain as Case 2, no shaping near 10 rad/s
    design_node: {weight.preset: case1}
  case2:   # W(s) = (5s+10)/(0.01s+1)·1/s, §4.1
    design_node: {weight.preset: case2}
  eq9:     # W(s) = (10s+10)/(0.01s+1)·1/s, Eq. 9
    design_node: {weight.preset: eq9}
  case2_2dof:   # beyond the paper: Case 2's W and Q^1/2 with a 2-DOF prefilter (hls_design.two_dof)
    design_node: {weight.preset: case2, two_dof.enabled: true}
  robust:  # beyond the paper: the 2-DOF Case 2 with the hybrid integrator (no hunting against stiction)
    design_node: {weight.preset: case2, two_dof.enabled: true}
    hls_controller: {hybrid_integrator.enabled: true}
  pid:     # the baseline: PID with anti-windup tuned to the Case-2 crossover
    design_node: {weight.preset: case2}
    hls_controller: {gains_source: pid}

scenarios:
  step:    # 1 mm step from mid-stroke (Fig. 8-11); 1 s shows Case 2 settling into ±1 µm
    duration_s: 1.0
    reference_node: {profile: step, amplitude_m: 1.0e-3, start_time_s: 0.01}
  ramp:    # 0.1 mm/s: slow enough that friction dominates (Fig. 12-15)
    duration_s: 3.0
    reference_node: {profile: ramp, speed_m_s: 1.0e-4, start_time_s: 0.01}
  sine:    # 0.1 mm amplitude at 10 rad/s, the paper's stick-slip frequency
    duration_s: 2.0
    reference_node: {profile: sine, amplitude_m: 1.0e-4, frequency_rad_s: 10.0, start_time_s: 0.01}
  hold:    # hold mid-stroke, for goals from other nodes (MoveTo) or set points on reference
    duration_s: 60.0
    reference_node: {profile: step, amplitude_m: 0.0}
