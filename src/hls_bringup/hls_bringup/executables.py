"""hls_bringup's node executables, named by its ``setup.py`` (:mod:`hls_common.executables`)."""

from hls_common.executables import node_executable

supervisor = node_executable("hls_bringup.supervisor", "supervisor")
