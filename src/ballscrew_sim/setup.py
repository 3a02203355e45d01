import os
from glob import glob

from setuptools import find_packages, setup

package_name = "ballscrew_sim"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        (os.path.join("share", package_name), ["package.xml"]),
        (os.path.join("share", package_name, "config"), glob("config/*.yaml") + glob("config/*.eds")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="HLS suite maintainers",
    maintainer_email="hls-suite@example.com",
    description="Ball-screw table simulator with Tustin/Stribeck friction, stick/slip, encoder quantisation and travel limits, plus the simulator node (lockstep or real time).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_node = ballscrew_sim.executables:sim_node",
            "cia402_drive = ballscrew_sim.executables:cia402_drive",
        ],
        # The simulated table as a drive of the controller's in-process loop
        # (hls_controller.drive: a plugin, so that the controller never imports this package).
        "hls_controller.drives": [
            "simulated = ballscrew_sim.drive:simulated_drive",
        ],
    },
)
