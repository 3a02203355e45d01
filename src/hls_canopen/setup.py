import os
from glob import glob

from setuptools import find_packages, setup

package_name = "hls_canopen"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        (os.path.join("share", package_name), ["package.xml"]),
        (os.path.join("share", package_name, "config"), glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="HLS suite maintainers",
    maintainer_email="hls-suite@example.com",
    description="A CiA 402 servo drive over CANopen (cyclic synchronous torque) as a drive of the controller loop: plugin canopen_cia402.",
    license="Apache-2.0",
    entry_points={
        # The drive of the controller's in-process loop (hls_controller.drive: found by name,
        # never imported by the controller).
        "hls_controller.drives": [
            "canopen_cia402 = hls_canopen.drive:canopen_cia402",
        ],
    },
)
