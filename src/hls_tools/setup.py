import os
from glob import glob

from setuptools import find_packages, setup

package_name = "hls_tools"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        (os.path.join("share", package_name), ["package.xml"]),
        (os.path.join("share", package_name, "config"), glob("config/*.yaml") + glob("config/*.json")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="HLS suite maintainers",
    maintainer_email="hls-suite@example.com",
    description="Tools around the HLS graph: the rosbag2 recorder node, bag writer, recovery and reader, metrics, reports, offline replay, the fused offline closed loop, the open-loop experiments and the live view (Foxglove WebSocket bridge).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "recorder = hls_tools.executables:recorder",
            "foxglove_bridge = hls_tools.executables:foxglove_bridge",
        ],
    },
)
