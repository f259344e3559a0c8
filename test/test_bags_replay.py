"""End to end: a generated bag through both REAL nodes in separate processes over DDS.

``perceive`` and ``advise`` run as their own processes (the installed ``ros2 run``
launchers when present), discovery on the loopback only, ROS_DOMAIN_ID 61 (this file's),
ROS_LOG_DIR in tmp.  The bag is played after the graph has matched (no fixed sleeps).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from rclpy.serialization import deserialize_message

from bendpath_ros.bags.make import frames_from_synthetic, make_bag
from bendpath_ros.bags.process import ProcessOptions, process_bag
from bendpath_ros.bags.reader import ImageBag, cdr_header_stamp_ns
from bendpath_ros.bags.truth import read_truth
from bendpath_ros.bags.writer import BagWriter
from bendpath_ros.core.advisor import AdvisorConfig
from bendpath_ros.replay import report
from bendpath_ros.replay.live import advise_count, run_live
from bendpath_ros.replay.player import message_class

DOMAIN_ID = 61
FRAMES = 36
RATE_HZ = 6.0
#: The drive is the bending paper's scene (planks, fences): its method is what is tested.
METHOD = 'bending'
#: Share of the clear frames the advisor trusts (confidence at or above its
#: ``min_confidence``) on which the advice must equal the true Table 3 motion.  A trusted
#: confidence is a calibrated probability of at least that much; a sign error anywhere in
#: the chain (slope, Table 3, advisor, messages) turns every trusted sloped frame wrong and
#: fails both assertions.
MIN_AGREEMENT = 0.6
#: Trusted clear frames advised the opposite of the truth (accelerate on a down-slope or
#: brake on an up-slope): the dangerous error, allowed on at most this many of them.
MAX_OPPOSITE = 2
#: The advisor's timeout runs on the receipt clock between slopes (advise node docstring):
#: a loaded machine can stall the live pipeline past 1 s, which offline processing cannot
#: reproduce.  The replay compares per-frame numbers, so the timeout is set well above any
#: stall (the start-up fail-safe the replay waits for then takes 5 s);
#: the timeout itself is tested in test_nodes_advise.py.
ADVISE_PARAMS = {'twist_stamped': True, 'timeout': 5.0}


#: The replay runs once more when a slope perceive published never reached advise.  Both
#: ends report their match before the bag plays (``run_live``), yet in a few full-suite runs
#: on this loaded 2-core machine one such message was lost (advise counted 35 of 36, in
#: runs where this file alone passed again and again); advise's state, and so every
#: comparison with the offline reference, then differs.  That is transport between two
#: processes, not the package: a second replay that loses one too still fails the tests.
SLOPE_LOSS_RETRIES = 1


def _slope_lost_between_nodes(run) -> bool:
    """Tell whether advise counted fewer slopes than perceive processed frames."""
    done = run.perceive_counters.get('frames_processed')
    return done is not None and advise_count(run.received, 'slopes_received') != done


@pytest.fixture(scope='module')
def replay(tmp_path_factory):
    """Make the drive, replay it through the nodes, return (bag, run, records, extras)."""
    root = tmp_path_factory.mktemp('replay')
    bag = root / 'drive'
    make_bag(frames_from_synthetic(FRAMES, 640, 480, seed=5, workers=2), bag,
             rate_hz=RATE_HZ)
    for attempt in range(1 + SLOPE_LOSS_RETRIES):
        run = run_live(bag, root / f'run{attempt}', DOMAIN_ID, advise_params=ADVISE_PARAMS,
                       perceive_params={'publish_overlay': True,
                                        'qos_reliability': 'reliable', 'method': METHOD},
                       record_overlay=True)
        if not _slope_lost_between_nodes(run):
            break
    records = report.frame_records(bag, read_truth(bag))
    cfg = AdvisorConfig()
    report.mark_clear(records, clear_rad=2 * cfg.slope_enter_rad, settle_s=0.5)
    extras = report.join_live(records, run)
    return bag, run, records, extras, root


def _unrecorded_advice(records, extras) -> set[int]:
    """Stamps of processed frames whose stamped advice the recording lacks.

    advise answers every slope it receives with one stamped cmd_vel_advice (its own count
    is checked below); on this loaded 2-core machine the test's recorder, a Python
    process that also plays and records the images, has lost one such message in
    transport in about one run of fifteen.
    """
    stamps = {r.stamp_ns for r in records}
    advice = {s for s, _ in extras['headers']['cmd_vel_advice'] if s in stamps}
    return {r.stamp_ns for r in records if r.processed} - advice


def test_nodes_ran_and_shut_down_cleanly(replay):
    _, run, records, extras, _ = replay
    assert run.published == FRAMES and run.play_error == ''
    assert run.returncodes == {'perceive': 0, 'advise': 0}
    processed = [r for r in records if r.processed]
    counters = run.perceive_counters
    # reliable input QoS, depth 1: under load DDS may still replace a sample in the
    # reader queue (newest only) before the node takes it; what the node got it processed
    # or counted as stale, and every processed frame's outputs were recorded
    assert 0 <= run.lost_in_transport <= FRAMES // 4
    assert counters['frames_processed'] == len(processed)
    assert counters['frames_processed'] + counters['frames_dropped'] == \
        counters['frames_received']
    assert len(processed) >= FRAMES // 2  # at 6 Hz the node keeps up on 2 shared cores
    # advise received every slope perceive published; at most one of its answers was
    # lost on the way to the recorder, and every frame whose answer arrived has a latency
    assert advise_count(run.received, 'slopes_received') == counters['frames_processed']
    lost = _unrecorded_advice(records, extras)
    assert len(lost) <= 1, sorted(lost)
    assert all(math.isfinite(r.latency_ms) and r.latency_ms > 0 for r in processed
               if r.stamp_ns not in lost)


def test_every_output_keeps_the_input_stamp_and_frame_id(replay):
    bag, _, records, extras, _ = replay
    stamps = {r.stamp_ns for r in records}
    processed = {r.stamp_ns for r in records if r.processed}
    headers = extras['headers']
    for topic in ('mask', 'slope', 'overlay'):
        assert {s for s, _ in headers[topic]} == processed, topic
        assert len(headers[topic]) == len(processed), topic  # one message per frame
        assert {f for _, f in headers[topic]} == {'camera_optical_frame'}, topic
    # advice: one stamped cmd_vel_advice per processed frame (timer advice has other
    # stamps), but for one the recorder may have lost (_unrecorded_advice)
    advice = [s for s, _ in headers['cmd_vel_advice'] if s in stamps]
    assert len(advice) == len(set(advice)) and set(advice) <= processed
    assert len(processed - set(advice)) <= 1
    assert processed <= stamps


def test_masks_have_the_input_size_and_valid_ids(replay):
    _, _, _, extras, _ = replay
    assert extras['masks']
    for mask in extras['masks'].values():
        assert mask.shape == (480, 640)
        assert mask.max() <= 5
    for overlay in extras['overlays'].values():
        assert overlay.shape == (480, 640, 3)


def test_advised_motion_matches_the_true_slope_where_it_is_clear(replay):
    """Where the advisor trusts the slope it advises the true motion; elsewhere it brakes.

    Trusted = the published (calibrated) confidence reaches the advisor's
    ``min_confidence``; below it the advisor is in its fail-safe, whose motion is brake.
    """
    _, _, records, extras, _ = replay
    lost = _unrecorded_advice(records, extras)
    clear = [r for r in records if r.processed and r.clear and r.stamp_ns not in lost]
    assert len(clear) >= 8
    cfg = AdvisorConfig()
    floor = cfg.min_confidence
    assert all(r.motion == 'brake' for r in clear if r.confidence < floor - 1e-6)
    # the advisor leaves its fail-safe after recover_count trusted slopes in a row
    done = [r for r in records if r.processed]
    run = {}
    for i, r in enumerate(done):
        run[r.index] = (run.get(done[i - 1].index, 0) + 1 if i and r.confidence >= floor
                        else int(r.confidence >= floor))
    trusted = [r for r in clear if run[r.index] >= cfg.recover_count]
    assert len(trusted) >= 3, [(r.index, r.confidence) for r in clear]
    agree = sum(r.motion == r.true_motion for r in trusted)
    detail = [(r.index, r.segment, r.true_motion, r.motion, round(r.confidence, 2))
              for r in trusted if r.motion != r.true_motion]
    assert agree >= MIN_AGREEMENT * len(trusted), detail
    opposite = [d for d in detail if {d[2], d[3]} == {'brake', 'accelerate'}]
    assert len(opposite) <= MAX_OPPOSITE, detail


def test_bag_process_gives_the_live_numbers(replay):
    """Offline processing of exactly the frames the live node processed is identical.

    The live node may drop stale frames (that changes its slope smoothing); feeding
    ``bag process`` the same sequence of frames must give the same slopes, motions and
    speeds, and masks equal pixel for pixel.
    """
    bag, run, records, extras, root = replay
    processed = {r.stamp_ns for r in records if r.processed}
    same_frames = root / 'same_frames'
    with BagWriter(same_frames) as writer:
        for message in ImageBag(bag):
            if cdr_header_stamp_ns(message.rawdata) in processed:
                writer.write_raw(message.topic, message.log_time_ns, message.msgtype,
                                 message.rawdata)
    offline = report.frame_records(same_frames, None)
    summary = process_bag(same_frames, root / 'offline',
                          ProcessOptions(advise_overrides=ADVISE_PARAMS,
                                         perceive_overrides={'method': METHOD}))
    report.join_offline(offline, summary.csv)
    live = {r.stamp_ns: r for r in records if r.processed}
    lost = _unrecorded_advice(records, extras)
    assert len(offline) == len(live) > 0
    for r in offline:
        mine = live[r.stamp_ns]
        for name in ('slope', 'confidence', 'raw_slope', 'speed'):
            if name == 'speed' and r.stamp_ns in lost:
                continue                 # the live advice of this frame was not recorded
            a, b = getattr(r, name), getattr(mine, name)
            assert (math.isnan(a) and math.isnan(b)) or a == b, (r.index, name, a, b)
        assert r.motion == mine.motion or r.stamp_ns in lost, r.index
    from rosbags.rosbag2 import Reader
    with Reader(root / 'offline') as reader:
        masks = [c for c in reader.connections if c.topic == '/bendpath/mask']
        for _, _, data in reader.messages(connections=masks):
            msg = deserialize_message(bytes(data), message_class('sensor_msgs/msg/Image'))
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            offline_mask = np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.width)
            assert np.array_equal(offline_mask, extras['masks'][stamp])
