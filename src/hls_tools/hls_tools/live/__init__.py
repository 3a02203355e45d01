"""Live view: the graph's topics and parameters served to the Foxglove app over WebSocket.

- :mod:`.bridge_node`: the ``foxglove_bridge`` node (``ros2 run hls_tools foxglove_bridge``);
- :mod:`.config`: its validated parameters (``config/foxglove_bridge.yaml``);
- :mod:`.decimator`: the per-topic rate limit that keeps the newest sample;
- :mod:`.cdr_stamp`: the header stamp read from a message's CDR bytes (the log time);
- :mod:`.parameter_names`: ``/<ns>/<node>.<parameter>`` names and value conversions between
  Foxglove and ROS parameters;
- :mod:`.parameter_gateway`: Foxglove get/set parameter requests answered by the nodes'
  parameter services;
- :mod:`.layout`: the shipped Foxglove layout (``config/foxglove_layout.json``).

Only :mod:`.bridge_node` imports ``rclpy`` when imported; ``foxglove`` is imported where it
is used.
"""
