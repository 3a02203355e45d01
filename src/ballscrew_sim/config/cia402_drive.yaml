# Parameters of the simulated CiA 402 servo drive (executable cia402_drive): a CANopen slave
# with config/cia402_drive.eds that steps the ball-screw plant once per SYNC
# (src/ballscrew_sim/README.md, "The simulated CiA 402 drive"). The plant is the simulator's:
# config/sim_node.yaml overlaid by the /**/ballscrew_sim sections of the same params files,
# its period set by the master (0x60C2) and its encoder by 0x608F and the screw constant.
#
#   ros2 run ballscrew_sim cia402_drive --ros-args --params-file canopen_1khz.yaml
/**/cia402_drive:
  ros__parameters:
    node_id: 2                      # the drive's CANopen node id, 1..127
    eds_path: ""                    # the drive's EDS ("": this package's config/cia402_drive.eds)
    bus:
      # virtual: python-can's in-process bus on `channel`, which the drive serves to other
      # processes over python-can-remote's WebSocket bridge on serve_host:serve_port
      # (0: not served); socketcan: a CAN interface (channel can0, vcan0).
      interface: virtual
      channel: hls_canopen
      bitrate_bit_s: 1000000        # the bus's bit rate [bit/s] (a virtual bus has none: for the record)
      serve_host: 127.0.0.1         # the bridge listens here: the loopback range only
      serve_port: 54701             # TCP port of the bridge (ws://127.0.0.1:54701/); 0: no bridge
    # SYNC lost after this long without one in Operation enabled [s]: the abort connection
    # option 0x6007 reacts (the master's heartbeat lost, 0x1016, too).
    sync_timeout_s: 0.1
    bus_off_s: 0.05                 # an injected bus-off keeps the drive off the bus this long [s]
    # 1..99 runs the process under SCHED_FIFO (needs CAP_SYS_NICE or an rtprio limit), so
    # that SYNCs are answered in time on a busy machine; 0: normal scheduling.
    realtime_priority: 0
    status_period_s: 5.0            # a status line (state, SYNCs, position, current) this often [s]; 0: none
