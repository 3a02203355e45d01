# The CANopen loop at 250 Hz, for the simulated drive over python-can-remote's bridge on a
# small host: layered on canopen_1khz.yaml by
#
#   hls run --scenario step --drive canopen --params src/hls_bringup/config/canopen_bridge_250hz.yaml --out DIR
#
# Why: between two Python processes a SYNC's round trip through the bridge takes several
# thread wake-ups, each a sizeable part of a millisecond on a small VM; at 1 kHz whole runs
# of periods then miss the 0.8 ms TPDO deadline and the drive latches 0x8250 (python -m
# bench canopen measures the 1 kHz loop). A drive on a real bus keeps 1 kHz.
/**/design_node:
  ros__parameters:
    sample_time: 4.0e-3            # the loop's period [s]
    # A CiA 402 drive applies the torque of a SYNC's RPDO at the next SYNC: one period of
    # delay, 4 ms here, which the analysis takes into account. Q^1/2 is lowered until the
    # loop keeps its margins with it (crossover ~100 rad/s, phase margin ~54 deg, gain
    # margin ~5 dB, in the design node's analysis; q_sqrt [100, 5] keeps 23 deg and 2 dB).
    q_sqrt: [60.0, 4.0]
    discretisation:
      computation_delay: loop
/**/hls_controller:
  ros__parameters:
    control_period_s: 4.0e-3       # the design's sample time, and the SYNC period
    # The softer loop alone sticks short of a 1 mm step by more than 1 um with the
    # feed-forward of canopen_1khz.yaml; the hybrid integrator (controller_node.yaml) brings
    # it within +-1 um in most runs. Its breakaway ramp and brake act per period: at 4 ms the
    # defaults (375 A/s, 0.15 A) step 1.5 A a period and brake 40 times longer than at
    # 10 kHz, so the ramp is slower and the brake off.
    hybrid_integrator:
      enabled: true
      breakaway_ramp_a_per_s: 10.0
      breakaway_brake_a: 0.0
