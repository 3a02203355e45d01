# Recorder (`ros2 run hls_controller recorder`, node name `recorder`): every topic of the
# graph into one rosbag2 bag (MCAP storage, metadata version 9), written with rosbags.
# The node takes its declared defaults from this file; `--ros-args -p name:=value` or
# `--params-file` override them. See src/hls_controller/README.md, "Recording and reports".
recorder:
  ros__parameters:
    # Bag directory to create. Empty: rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory.
    # An existing path is refused (a bag is never overwritten).
    bag_path: ""
    # Storage plugin. Only "mcap" (chunked, recoverable after SIGKILL) is supported.
    storage: mcap
    # When the disk fills: stop_recording closes the bag for what it holds (readable, its
    # metadata written), logs one ERROR with the path and the free space, reports it on
    # /diagnostics, and the graph goes on; stop_run does the same and asks `hls run` to stop
    # the run cleanly (run.json says why). A recording fault never stops an axis by itself.
    on_disk_full: stop_recording
    topics:
      # Python regular expressions matched against the whole absolute topic name.
      # A topic is recorded when it matches include_regex and does not match
      # exclude_regex (empty: exclude nothing). Changeable at run time; affects topics
      # not yet subscribed.
      include_regex: ".*"
      exclude_regex: ""
    # Period of the graph poll for new topics [s] (> 0). Changeable at run time.
    discovery_period_s: 0.2
    # KEEP_LAST depth of every subscription: as deep as the publishers' (data topics use
    # 10000, 1 s at 10 kHz), so that a recorder lagging by up to that many samples loses none.
    queue_depth: 10000
    # Uncompressed MCAP chunk size at which a chunk is written out [bytes], 1024..1048576.
    chunk_size_bytes: 262144
    # A pending chunk is written out at least this often [s] (> 0): a SIGKILL loses at
    # most this much data. Changeable at run time.
    flush_period_s: 0.5
    # Period of the /diagnostics status with per-topic counts [s] (> 0).
    diagnostics_period_s: 1.0
    # Executor spinning the node in `ros2 run`: "events" (rclpy.experimental.EventsExecutor,
    # several times the throughput) or "single_threaded".
    executor: events
    # 0: normal scheduling; 1..99: run under SCHED_FIFO (needs CAP_SYS_NICE or an rtprio
    # limit). With a real-time loop, below the loop's priority: in real time the loop's
    # publishers keep 0.1 s of samples, and a recorder further behind loses samples.
    realtime_priority: 0
    drain:
      # On SIGINT/SIGTERM: keep taking queued messages until no message has arrived for
      # idle_s [s], but at most timeout_s [s] (a second signal ends the drain at once);
      # then close the bag. Topics still published by others keep the drain going until
      # timeout_s, so stop the recorder last.
      idle_s: 0.3
      timeout_s: 5.0
