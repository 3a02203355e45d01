# Live view (`ros2 run hls_tools foxglove_bridge`, node name `foxglove_bridge`, root namespace):
# a Foxglove WebSocket server (foxglove-sdk) that serves the graph's topics as they are on the
# wire (CDR, with the ros2msg definitions the recorder writes into MCAP bags) and maps the
# Foxglove app's parameter requests onto the nodes' ROS parameters. `hls run --view` starts it.
# See src/hls_tools/README.md and the README's "Live view".
foxglove_bridge:
  ros__parameters:
    # Address the WebSocket server listens on (ws://host:port). 127.0.0.1: this machine only;
    # another address lets other hosts connect, with no authentication (docs/safety.md).
    host: "127.0.0.1"
    # TCP port of the WebSocket server, 0..65535 (0: any free port, logged at start).
    port: 8765
    # Axis namespaces to serve, comma-separated ("/x,/y"). Empty: every namespace in which one
    # of the axis topics below appears on the graph (polled every discovery_period_s).
    namespaces: ""
    # Period of the graph poll for new topics and namespaces [s] (> 0).
    discovery_period_s: 0.5
    # Outgoing messages buffered per client before the oldest is dropped (the SDK's default,
    # 1024, drops silently under load), 1..10000000.
    message_backlog_size: 65536
    # Executor spinning the node: "events" (rclpy.experimental.EventsExecutor) or
    # "single_threaded".
    executor: events
    # Log time of a message sent to the client: "header" (the message's header stamp when it
    # starts with one, else the newest stamp seen: the same time base as a lockstep bag's) or
    # "receipt" (this node's clock when it took the message).
    log_time: header
    # Highest rate at which a topic is sent to the clients [Hz], >= 0; 0: every message.
    # Above it the newest sample is kept and sent once per 1/max_rate_hz (the last one is
    # never held back longer than that). Keys: the axis topics (relative, the same in every
    # axis) and the global /diagnostics.
    max_rate_hz:
      # sensor_msgs/JointState from the simulator (10 kHz in lockstep).
      joint_states: 100.0
      # hls_interfaces/PlantState, the true state (10 kHz in lockstep).
      true_state: 100.0
      # hls_interfaces/CurrentCommand from the controller (10 kHz in lockstep).
      current_command: 100.0
      # hls_interfaces/ControllerState, one per controller update (10 kHz in lockstep).
      controller_state: 100.0
      # std_msgs/Float64 position references (rare).
      reference: 0.0
      # trajectory_msgs/JointTrajectory, latched.
      reference_trajectory: 0.0
      # hls_interfaces/DesignRecord, latched, one per design revision.
      design_record: 0.0
      # hls_interfaces/ControllerRecord, latched, one per controller change.
      controller_record: 0.0
      # diagnostic_msgs/DiagnosticArray (global), a few per second per node.
      diagnostics: 0.0
    parameters:
      # Nodes (in every served namespace) whose ROS parameters the Foxglove client gets and
      # sets; a client names them "<namespace>/<node>.<parameter>"
      # ("/ballscrew/design_node.weight.preset").
      nodes: ["design_node", "hls_controller"]
      # Parameters not offered to the client (Python regex, full match of the ROS name):
      # the design node's whole result as JSON is too large for a parameter panel.
      exclude_regex: "design_json"
      # Longest wait for a node's answer to a parameter request [s] (> 0); a node that does
      # not answer in time is reported to the client as an error.
      timeout_s: 3.0
      # Whether a client may set parameters (redesign a running axis, change its current
      # limit): false answers every set request with the values in force and an error
      # status; the client still reads them. Anyone who can reach the port could set them.
      allow_set: false
    client_publish:
      # Whether a client may publish on ROS topics (Foxglove's ClientPublish capability):
      # false does not offer it. true offers it for the topics below only.
      allow: false
      # Topics a client may publish on when allowed (Python regex, full match of the absolute
      # name): the references, never current_command (which the drive refuses from anyone
      # but its controller anyway).
      topics_regex: ".*/reference(_trajectory)?"
