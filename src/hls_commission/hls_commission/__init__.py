"""Commissioning of a user's axis through the controller's Drive interface.

``hls commission --params my_axis.yaml --out DIR`` identifies the axis (friction, frequency
response, model), designs for it and checks the design on what was measured
(:mod:`hls_commission.commission`). Only :mod:`hls_controller.drive` talks to the machine:
the same run works with the ``simulated`` drive, a CANopen drive or a machine's own.
"""
