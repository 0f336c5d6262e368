"""The stack's ROS 2 nodes, one process each (``ros2 run irst_ros <name>``)."""

import os

# Before numpy loads: the nodes' matrices are 6x6 to 12x12, and OpenBLAS worker
# threads spin after every call, taking a core from the loop for nothing.
for _var in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_var, '1')
