"""ament_python set-up: ``colcon build`` installs the layout ``ros2 run`` expects."""

import sys
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = 'irst_ros'

# The executables (DESIGN §4) are irst_ros.entry's one list; entry.py imports nothing
# beyond the standard library, so reading it here costs nothing at build time.
sys.path.insert(0, str(Path(__file__).resolve().parent))
from irst_ros.entry import MODULES  # noqa: E402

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
        'console_scripts': [f'{exe} = irst_ros.entry:{exe}' for exe in MODULES]
        + ['irst = irst_ros.cli:main'],
    },
)
