"""numpy, imported when it is first used.

The per-message paths of the odometry (the node, odometry_from_bag) need only math; numpy
serves the whole-trajectory computations (evaluation, calibration, the simulator). Its
import is a fifth of a second of an offline run on a bag of the course's length, which
tools that never touch an array should not pay.
"""


class _Numpy:
    def __getattr__(self, name):
        import numpy
        return getattr(numpy, name)


np = _Numpy()
