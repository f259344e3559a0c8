"""The replay harness reads perceive's status: frame counters and matched readers."""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import serialize_message

from bendpath_ros.replay.live import (
    DIAGNOSTICS_TOPIC,
    _publishers_matched,
    perceive_counters,
    perceive_matched,
)
from bendpath_ros.replay.recorder import Received


def _status(t_ns: int, **values) -> Received:
    status = DiagnosticStatus(name='/perceive: perception', values=[
        KeyValue(key=k, value=v) for k, v in values.items()])
    return Received(DIAGNOSTICS_TOPIC, 'diagnostic_msgs/msg/DiagnosticArray', t_ns,
                    serialize_message(DiagnosticArray(status=[status])))


def test_the_newest_status_tells_the_matched_readers_of_each_output():
    early = _status(1, matched_subscribers='bendpath/mask=0 bendpath/slope=1',
                    frames_received='0')
    late = _status(2, matched_subscribers='bendpath/mask=1 bendpath/slope=2 '
                                          'bendpath/overlay=0', frames_received='3')
    assert perceive_matched([]) == {}
    assert perceive_matched([early]) == {'bendpath/mask': 0, 'bendpath/slope': 1}
    assert perceive_matched([early, late]) == {
        'bendpath/mask': 1, 'bendpath/slope': 2, 'bendpath/overlay': 0}
    assert perceive_counters([early, late]) == {'frames_received': 3}
    wanted = {'bendpath/mask': 1, 'bendpath/slope': 2}
    assert not _publishers_matched([], wanted)
    assert not _publishers_matched([early], wanted)
    assert _publishers_matched([early, late], wanted)
    assert not _publishers_matched([early, late], {**wanted, 'bendpath/overlay': 1})
