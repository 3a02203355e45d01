"""hls_tools's node executables, named by its ``setup.py`` (:mod:`hls_common.executables`)."""

from hls_common.executables import node_executable

recorder = node_executable("hls_tools.recorder_node", "recorder")
foxglove_bridge = node_executable("hls_tools.live.bridge_node", "foxglove_bridge")
