"""ament_python set-up: ``colcon build`` installs the layout ``ros2 run`` expects."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'irst_ros'

# Executables of DESIGN §4, as they exist.
EXECUTABLES = {
    'plant': 'irst_ros.entry:plant',
    'controller': 'irst_ros.entry:controller',
    'disturbance': 'irst_ros.entry:disturbance',
    'stability_monitor': 'irst_ros.entry:stability_monitor',
    'recorder': 'irst_ros.entry:recorder',
    'replay': 'irst_ros.entry:replay',
    'container': 'irst_ros.entry:container',
}

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    package_data={PACKAGE: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
        (f'share/{PACKAGE}/config', glob('config/*.yaml') + glob('config/*.xml')),
        (f'share/{PACKAGE}/config/scenarios', glob('config/scenarios/*.yaml')),
        (f'share/{PACKAGE}/config/campaigns', glob('config/campaigns/*.yaml')),
        (f'share/{PACKAGE}/launch', glob('launch/*.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='irst_ros developers',
    maintainer_email='irst-ros@example.com',
    description='Three-axis IRST gimbal servo emulation, tuning and analysis for ROS 2 Jazzy',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [f'{name} = {target}' for name, target in EXECUTABLES.items()]
        + ['irst = irst_ros.cli:main'],
    },
)
