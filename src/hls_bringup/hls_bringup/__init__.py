"""Bring-up of the HLS graph: the graph description and launch file, the process runner and
supervisor, the composed graph, the ``hls`` command line, the demo and ``hls sweep``.
"""
