"""What ``hls demo``'s fork server loads once for all its child processes.

Importing the modules of a run, the design report and the report costs about 3.5 s of CPU
(python-control alone 2.7 s, with scipy.signal and matplotlib); the compiled kernels of
the simulator and the controller take another second to load from numba's cache in each
process. Done here, in the fork server, every child starts with both (forked memory).

The fork server dies with the demo (SIGKILL on the demo's death, hls_common.lifeline): its
own exit on the demo's end waits for the threads these imports started, so a demo killed
with ``kill -9`` left it running, and with it every task it had forked; now the tasks get
their SIGINT (demo_pool) as the server goes.
"""

from __future__ import annotations

import os
import signal

from hls_common.lifeline import die_with_parent

die_with_parent(signal.SIGKILL)
if os.getppid() == 1:  # the demo died before the line above: nothing to serve
    os._exit(0)

import numpy as np  # noqa: E402

import control  # noqa: F401 - the import is the point
import matplotlib

matplotlib.use("Agg")  # before pyplot: the report and the design plots draw with Agg

import matplotlib.pyplot  # noqa: E402,F401
import rclpy  # noqa: E402,F401

import ballscrew_sim.sim_node  # noqa: E402,F401
import hls_bringup.composed  # noqa: E402,F401
import hls_bringup.demo_tasks  # noqa: E402,F401
import hls_bringup.runner  # noqa: E402,F401
import hls_controller.controller_node  # noqa: E402,F401
import hls_controller.reference_node  # noqa: E402,F401
import hls_design.cli  # noqa: E402,F401
import hls_design.design_node  # noqa: E402,F401
import hls_design.plots  # noqa: E402,F401
import hls_design.report  # noqa: E402,F401
import hls_tools.recorder_node  # noqa: E402,F401
import hls_tools.report  # noqa: E402,F401
from ballscrew_sim.plant import BallscrewPlant, PlantParameters  # noqa: E402
from hls_controller.discrete_controller import DiscreteController  # noqa: E402
from hls_controller.gains import ControllerGains  # noqa: E402


def _load_kernels() -> None:
    """Call the simulator's and the controller's kernels once (their constructors load them
    from numba's cache), on scratch objects of the shapes a run uses."""
    BallscrewPlant(PlantParameters())
    for n_states in (2, 3, 4):
        a = 0.5 * np.eye(n_states)
        DiscreteController(
            ControllerGains(a, np.ones((n_states, 2)), np.ones((1, n_states)), np.zeros((1, 2)), 1e-4)
        )


_load_kernels()
