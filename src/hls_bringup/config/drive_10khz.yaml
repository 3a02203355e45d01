# The paper's 10 kHz loop in real time, in one process with its drive (docs/ros2.md): the
# controller reads and writes the drive itself every 100 us in a
# SCHED_FIFO thread, as ros2_control's controller manager runs its hardware (each period
# compiled off the interpreter: drive.compiled, the default), and publishes every period on
# loop_samples (hls_interfaces/LoopSamples). No simulator node: the drive is
# ballscrew_sim's plant loaded as the `simulated` plugin. Every node takes this one file,
#
#   ros2 run hls_design design_node          --ros-args --params-file drive_10khz.yaml
#   ros2 run hls_controller controller_node  --ros-args --params-file drive_10khz.yaml
#   ros2 run hls_controller reference_node   --ros-args --params-file drive_10khz.yaml  (optional)
#
# and reads its own section. The design is the default one: Case 2, the paper's weights, at
# 0.1 ms. tests/hls_bringup/test_drive_recipe.py runs this graph and checks it;
# `python -m bench drive` measures its missed periods and latencies.
/**/hls_controller:
  ros__parameters:
    control_period_s: 1.0e-4       # the design's sample time: gains for another period are refused
    realtime_priority: 50          # the drive loop's thread; the node's other threads at 49
    drive:
      plugin: simulated            # a machine's package registers its amplifier the same way
      publish_period_s: 0.1        # 1000 periods per message: fewer executor wake-ups, fewer missed periods
/**/reference_node:
  ros__parameters:
    # A 0.1 mm step 0.5 s into the loop (its stamps count from the loop's start, k x 0.1 ms).
    amplitude_m: 1.0e-4
    start_time_s: 0.5
