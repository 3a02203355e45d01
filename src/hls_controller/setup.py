import os
from glob import glob

from setuptools import find_packages, setup

package_name = "hls_controller"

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
    description="Discrete runtime of the loop-shaping controller (anti-windup, bumpless gain switching, trajectory following, PID baseline, friction feed-forward) and the controller and reference nodes. Needs neither the simulator nor the synthesis code.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "controller_node = hls_controller.executables:controller_node",
            "reference_node = hls_controller.executables:reference_node",
        ],
    },
)
