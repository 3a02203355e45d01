"""hls_design's node executables, named by its ``setup.py`` (:mod:`hls_common.executables`)."""

from hls_common.executables import node_executable

design_node = node_executable("hls_design.design_node", "design_node")
