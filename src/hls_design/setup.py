import os
from glob import glob

from setuptools import find_packages, setup

package_name = "hls_design"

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
    description="H-infinity loop-shaping (McFarlane-Glover) design of a ball-screw positioning controller: shaped plant, Riccati synthesis, balanced reduction, discretisation, analysis, and a design node serving the gains as ROS parameters.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "design_node = hls_design.executables:design_node",
        ],
    },
)
