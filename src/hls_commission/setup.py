import os
from glob import glob

from setuptools import find_packages, setup

package_name = "hls_commission"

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
    description="Commissioning of a user's axis through the controller's Drive interface: safety envelope, friction passes and Stribeck fit, multisine FRF under a stabilising loop, model fit with uncertainties and the nu-gap, a design checked on the measured FRF, and the identified axis file.",
    license="Apache-2.0",
)
