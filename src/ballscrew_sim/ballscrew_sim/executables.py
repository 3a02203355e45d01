"""ballscrew_sim's node executables, named by its ``setup.py`` (:mod:`hls_common.executables`)."""

from hls_common.executables import node_executable

sim_node = node_executable("ballscrew_sim.sim_node", "sim_node")
cia402_drive = node_executable("ballscrew_sim.cia402_drive", "cia402_drive")
