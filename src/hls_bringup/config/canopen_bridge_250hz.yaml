# The CANopen loop at 250 Hz, for the simulated drive over python-can-remote's bridge on a
# small host: layered on canopen_1khz.yaml by
#
#   hls run --scenario step --drive canopen --params src/hls_bringup/config/canopen_bridge_250hz.yaml --out DIR
#
# Why: between two Python processes a SYNC's round trip through the bridge takes several
# thread wake-ups, which on the 2-core VMs this suite runs on cost 0.2-0.8 ms each; at 1 kHz
# whole runs of periods then miss the 0.8 ms TPDO deadline and the drive latches 0x8250
# (python -m bench canopen measures the 1 kHz loop). A drive on a real bus keeps 1 kHz.
/**/design_node:
  ros__parameters:
    sample_time: 4.0e-3            # the loop's period [s]
    # Q^1/2 lowered until the crossover (~150 rad/s) is below 0.2 x pi/4e-3 = 157 rad/s
    # (the design node checks it).
    q_sqrt: [100.0, 5.0]
/**/hls_controller:
  ros__parameters:
    control_period_s: 4.0e-3       # the design's sample time, and the SYNC period
    # The softer loop alone sticks a few um short of a 1 mm step with the feed-forward of
    # canopen_1khz.yaml; the hybrid integrator (controller_node.yaml) brings it within +-1 um.
    hybrid_integrator:
      enabled: true
