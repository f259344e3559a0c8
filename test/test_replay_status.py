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


def test_motions_pair_with_their_advice_even_when_one_message_was_lost():
    from bendpath_ros.replay.report import _pair_motions
    ms = 1_000_000
    # advise publishes motion k, then advice k, about 1 ms later, every 160 ms
    motions = [(k * 160 * ms, name) for k, name in enumerate(['brake', 'maintain', 'accelerate',
                                                             'maintain'])]
    advice = [t + ms for t, _ in motions]
    assert _pair_motions(motions, advice) == ['brake', 'maintain', 'accelerate', 'maintain']
    # the recorder lost advice 1: the later ones keep their own motions
    assert _pair_motions(motions, advice[:1] + advice[2:]) == ['brake', 'accelerate',
                                                              'maintain']
    # it lost motion 2: that advice has none within the window, the others theirs
    assert _pair_motions(motions[:2] + motions[3:], advice) == ['brake', 'maintain', None,
                                                               'maintain']
