import os
from glob import glob

from setuptools import find_packages, setup

package_name = "hls_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        (os.path.join("share", package_name), ["package.xml"]),
        (os.path.join("share", package_name, "config"), glob("config/*.yaml")),
        (os.path.join("share", package_name, "launch"), glob("launch/*.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="HLS suite maintainers",
    maintainer_email="hls-suite@example.com",
    description="Bring-up of the HLS graph: launch file, scenarios, graph description, the process runner and supervisor, the composed graph, the demo and the hls command.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "supervisor = hls_bringup.executables:supervisor",
            "hls = hls_bringup.cli:main",
        ],
        # hls_run and hls_baseline for any pytest of the environment (-p no:hls turns it off).
        "pytest11": [
            "hls = hls_bringup.pytest_plugin",
        ],
    },
)
