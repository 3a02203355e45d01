import os
from glob import glob

from setuptools import find_packages, setup

package_name = "hls_common"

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
    description="Plumbing shared by the HLS suite: QoS profiles, the spin loop, real-time scheduling, node main(), the params-file loader, the axis description, topic names, base errors and the Tustin friction law.",
    license="Apache-2.0",
)
