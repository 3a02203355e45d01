import os
from glob import glob

from setuptools import find_packages, setup

package_name = 'hls_controller'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        (os.path.join('share', package_name), ['package.xml']),
        (os.path.join('share', package_name, 'config'), glob('config/*.yaml')),
        (os.path.join('share', package_name, 'launch'), glob('launch/*.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='HLS suite maintainers',
    maintainer_email='hls-suite@example.com',
    description='Discrete runtime of the loop-shaping controller, the controller, reference and recorder nodes, the hls command (design, run, report) and the launch file of the whole graph.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller_node = hls_controller.controller_node:main',
            'reference_node = hls_controller.reference_node:main',
            'recorder = hls_controller.recorder_node:main',
            'supervisor = hls_controller.supervisor:main',
            'hls = hls_controller.cli:main',
        ],
    },
)
