"""``ros2 launch irst_ros irst.launch.py scenario:=scan``: the stack as ``irst up`` runs it.

Everything is in :mod:`irst_ros.launching`, which reads the one plan of a stack
(:func:`irst_ros.scenario.plan`); ``ros2 launch irst_ros irst.launch.py --show-args``
lists the arguments.
"""

from irst_ros.launching import launch_description


def generate_launch_description():
    return launch_description()
