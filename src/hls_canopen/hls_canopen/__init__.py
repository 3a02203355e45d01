"""A CiA 402 servo drive over CANopen as a drive of the controller's in-process loop.

The plugin ``canopen_cia402`` of the entry-point group ``hls_controller.drives``
(:func:`hls_canopen.drive.canopen_cia402`); see the package README.
"""
