# The 1 kHz loop through a CiA 402 servo drive on CANopen (docs/canopen.md): the controller
# runs the loop in its own process with the canopen_cia402 drive (hls_canopen), SYNC-driven
# over the bus every 1 ms; the drive is ballscrew_sim's simulated CiA 402 drive in a process
# of its own, which serves its bus to the controller over python-can-remote's bridge on
# 127.0.0.1. The design is realtime_1khz.yaml's (the paper's weights scaled by 1/4 for 1 ms):
#
#   ros2 run ballscrew_sim cia402_drive      --ros-args --params-file realtime_1khz.yaml --params-file canopen_1khz.yaml
#   ros2 run hls_design design_node          --ros-args --params-file realtime_1khz.yaml
#   ros2 run hls_controller controller_node  --ros-args --params-file realtime_1khz.yaml --params-file canopen_1khz.yaml
#   ros2 run hls_controller reference_node   --ros-args --params-file canopen_1khz.yaml
#
# or all of it, with the recorder: hls run --scenario step --drive canopen --out DIR
# (--drive simulated: the same controller with ballscrew_sim's plant in its process instead).
# For a real drive, change the /**/canopen_cia402 section: its EDS, node id, bus (socketcan,
# can0, the bit rate) and scaling, and run no cia402_drive.
/**/hls_controller:
  ros__parameters:
    control_period_s: 1.0e-3       # the design's sample time, and the SYNC period
    realtime_priority: 50          # the drive loop's thread; the node's other threads (CANopen's receive thread too) at 49
    drive:
      plugin: canopen_cia402       # hls_canopen's CiA 402 drive over CANopen
      params_file: "package://hls_bringup/config/canopen_1khz.yaml"   # its /**/canopen_cia402 section below
      # The loop's thread, CANopen's receive thread and the heartbeat's hand the interpreter
      # on several times a period: Python's 5 ms switch interval held a TPDO up for
      # milliseconds (python -m bench canopen).
      gil_switch_interval_s: 1.0e-4
    # The 1 kHz design alone stick-slips around a 1 mm step (the error steps from 17 to 2
    # and -6 um over 3 s); the friction feed-forward (its defaults are the plant's Tustin
    # parameters) brings it within +-1 um in about 0.1 s.
    feedforward:
      enabled: true
/**/canopen_cia402:
  ros__parameters:
    node_id: 2
    eds_path: "package://ballscrew_sim/config/cia402_drive.eds"   # the simulated drive's EDS
    bus:
      interface: remote            # the simulated drive's bridge
      channel: "ws://127.0.0.1:54701/"
      bitrate_bit_s: 1000000
    # The simulated drive answers from Python in another process, over a WebSocket bridge,
    # on a machine it shares with the controller: its TPDOs come late more often, and a
    # stall of the host can silence a heartbeat for longer, than a drive on a real bus
    # (python -m bench canopen). Timeouts that ride through such stalls; a real drive keeps
    # canopen_cia402.yaml's.
    heartbeat:
      drive_timeout_s: 0.5
      master_timeout_s: 0.5
    timeouts:
      state_s: 5.0
    cycle:
      late_tpdo_limit: 100
/**/cia402_drive:
  ros__parameters:
    node_id: 2
    realtime_priority: 50          # SYNCs answered in time on a busy machine
    bus:
      interface: virtual
      channel: hls_canopen
      bitrate_bit_s: 1000000
      serve_host: 127.0.0.1
      serve_port: 54701
/**/reference_node:
  ros__parameters:
    # The loop's stamps count from its start (k x 1 ms): the step 10 ms into the loop.
    start_time_s: 0.01
