"""hls_controller's node executables, named by its ``setup.py`` (:mod:`hls_common.executables`)."""

from hls_common.executables import node_executable

controller_node = node_executable("hls_controller.controller_node", "controller_node")
reference_node = node_executable("hls_controller.reference_node", "reference_node")
