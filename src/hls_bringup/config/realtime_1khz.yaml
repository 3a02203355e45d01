# The graph in real time at 1 kHz, node by node, on a machine like the 2-core one these
# figures come from (docs/ros2.md): every node takes this one file,
#
#   ros2 run hls_design design_node          --ros-args --params-file realtime_1khz.yaml
#   ros2 run ballscrew_sim sim_node          --ros-args --params-file realtime_1khz.yaml
#   ros2 run hls_controller controller_node  --ros-args --params-file realtime_1khz.yaml
#
# and reads its own section. Why not the 10 kHz defaults: the paper's Q^1/2 = diag(4000, 50)
# crosses over at ~2200 rad/s and needs a 0.1 ms period; separate Python processes on two
# cores do not keep 10 kHz in real time (the simulator ran at 0.4x, and the controller
# answered 61 % of the measurements). At 1 ms the design is re-weighted to cross over below
# 0.2 x Nyquist (tests/hls_bringup/test_realtime_recipe.py runs this graph and checks it).
/**/design_node:
  ros__parameters:
    sample_time: 1.0e-3            # the loop's period [s]
    # Q^1/2 = the paper's diag(4000, 50) scaled by 1/4:
    # crossover ~560 rad/s < 0.2 x pi/1e-3 = 628 rad/s (the design node checks it).
    q_sqrt: [1000.0, 12.5]
/**/ballscrew_sim:
  ros__parameters:
    mode: realtime
    control_period_s: 1.0e-3
    substeps: 11                   # h = 1 ms / 11 = 91 us <= M/Fv = 98 us
    # SCHED_FIFO, as ros2_control's controller manager runs its loop (needs CAP_SYS_NICE or
    # an rtprio limit; without them the node warns and keeps normal scheduling).
    realtime_priority: 50
/**/hls_controller:
  ros__parameters:
    control_period_s: 1.0e-3       # must equal the simulator's: gains for another period are refused
    realtime_priority: 50
