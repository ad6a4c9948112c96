"""Nothing lost: bag1 and bag2's wheel messages, one after the other, published at 20 times
their pace and as fast as the test's publisher goes, give one odom, /tf, cmd_vel and
wheels_rpm per wheel message, stamped with the wheel messages' stamps in their order; the
node's /diagnostics count them in and out. (Its CPU per message: bench/ros2_throughput.py.)"""

import pytest

from testsupport.ros2_harness import OUTPUTS, wheel_readings


@pytest.mark.parametrize('rate', [pytest.param(20.0, id='20x'),
                                  pytest.param(None, id='as-fast-as-the-publisher')])
def test_one_output_per_wheel_message(harness, start_node, course_bag, rate):
    readings = wheel_readings(course_bag('bag1')) + wheel_readings(course_bag('bag2'))
    start_node()
    harness.publish_wheels(readings, rate)
    harness.wait_count('/wheels_rpm', len(readings), timeout=120)
    stamps = [divmod(stamp, 1000000000) for stamp, _, _, _ in readings]
    for topic in OUTPUTS:
        received = [(t.header.stamp.sec, t.header.stamp.nanosec) for m in harness.messages(topic)
                    for t in (m.transforms if topic == '/tf' else [m])]
        assert received == stamps, topic
    _, values = harness.diagnostics()
    assert (values['input messages'], values['odometry published']) == \
        (str(len(readings)), str(len(readings)))
    assert values['input dropped (queue full)'] == '0'
