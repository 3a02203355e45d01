# Parameters of the canopen_cia402 drive (hls_canopen): a CiA 402 servo drive on CANopen in
# cyclic synchronous torque mode, the drive of the controller's in-process loop
# (hls_controller's drive.plugin: canopen_cia402, drive.params_file: a file with this
# section). One source of truth: the drive reads its defaults here and a params file's
# /**/canopen_cia402 section replaces them. Units are in the names; the CANopen object each
# one is written to is in its comment. docs/canopen.md: how to point it at a real drive.
/**/canopen_cia402:
  ros__parameters:
    joint_name: ballscrew           # the joint the drive moves
    # The axis file (hls_common.axis; "" = the suite's default axis): its torque constant Kt
    # (motor.torque_constant_n_m_per_a, 0x6076 = Kt x rated current) and screw constant R
    # (position.screw_constant_m_per_rad: one revolution moves the table 2 pi R) scale the
    # drive, unless this section sets them.
    axis_file: ""
    node_id: 2                      # the drive's CANopen node id, 1..127
    master_node_id: 127             # this master's node id: its heartbeat 0x700 + id, which the drive consumes (0x1016)
    # The drive's EDS: a path, or package://PACKAGE/PATH inside an installed package's share
    # directory (the simulated drive's: package://ballscrew_sim/config/cia402_drive.eds).
    eds_path: ""
    bus:
      interface: remote             # virtual (one process) | remote (python-can-remote bridge on 127.0.0.1) | socketcan (can0)
      channel: "ws://127.0.0.1:54701/"  # virtual: a name; remote: the bridge's URL; socketcan: the interface
      bitrate_bit_s: 1000000        # the bus's bit rate [bit/s]: the cycle's load is computed against it
      # The fraction of the bus one axis's cycle may take: a control_period_s whose SYNC, RPDO
      # and TPDOs (and the heartbeats) take more is refused.
      max_load: 0.6
    motor:
      rated_current_a: 0.65         # 0x6075 (written in mA): 1000 per mille of the target torque 0x6071
      current_limit_a: 2.0          # 0x6072 max torque (per mille of the rated torque)
    position:
      increments_per_revolution: 40000  # position actual value 0x6064 per motor revolution (checked against 0x608F)
      software_limit_min_m: 0.001   # 0x607D:01 software position limit (written in increments)
      software_limit_max_m: 0.099   # 0x607D:02
    heartbeat:
      drive_period_s: 0.02          # 0x1017: the drive's heartbeat period (written in ms)
      drive_timeout_s: 0.1          # no heartbeat from the drive this long: a fault (0x8130)
      master_period_s: 0.02         # this master's heartbeat period
      master_timeout_s: 0.1         # 0x1016:01: the drive's timeout for it (written in ms)
    reactions:
      abort_connection: 1           # 0x6007 on the master's heartbeat or SYNC lost: 0 none, 1 fault, 2 disable voltage, 3 quick stop
      quick_stop: 2                 # 0x605A quick stop option code, 0..8
      fault_reaction: 2             # 0x605E fault reaction option code, 0..4
    cycle:
      # The TPDOs answering a SYNC count only if they arrive within this fraction of
      # control_period_s after it; a late or missing one is never used (the measurement is
      # NaN: the controller holds its command), it is counted, and more than
      # late_tpdo_limit periods in a row without one is a fault (0x8250).
      tpdo_deadline_fraction: 0.8
      late_tpdo_limit: 10
      # 0x1400:02 of the RPDO (controlword, target torque): 255 applies it on arrival, in the
      # period it was computed for; 1 applies it at the next SYNC, one period later.
      rpdo_transmission_type: 255
      # The drive's object that echoes the SYNC's counter, mapped last in each TPDO, so that a
      # TPDO answering an earlier SYNC is told from this one's (the simulated drive's 0x2F01 =
      # 12033; a vendor's object on a real drive). 0: the drive has none; only the deadline
      # is checked, and a TPDO later than a whole period could pass for the next one's.
      sync_counter_echo_index: 12033
    timeouts:
      boot_s: 3.0                   # NMT reset to boot-up [s]
      sdo_s: 0.5                    # one SDO answer [s]
      state_s: 0.5                  # each CiA 402 transition [s]: the drive stuck in a state longer is refused, naming it
