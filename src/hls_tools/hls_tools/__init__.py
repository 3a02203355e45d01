"""Tools around the HLS graph: the rosbag2 recorder node, bags, metrics and reports, offline
replay, the fused offline closed loop, the open-loop experiments and robustness sweeps.

Functional core: no module here imports rclpy except :mod:`hls_tools.recorder_node`.
"""
