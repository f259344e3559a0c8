"""``bendpath bag process``: offline outputs per design.md, stamps, determinism, damage."""

from __future__ import annotations

import csv
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Image
from visualization_msgs.msg import MarkerArray

from bendpath_ros.bags.make import frames_from_synthetic, make_bag, stamp_ns
from bendpath_ros.bags.process import ProcessOptions, process_bag, read_ros_params
from bendpath_ros.bags.reader import BagCorruptError, ImageBag
from bendpath_ros.cli.main import main as cli_main
from bendpath_ros.replay.player import message_class

START = 1_650_000_000 * 10**9
FRAMES = 12
#: design.md topics (resolved in the root namespace) and the types the nodes publish.
EXPECTED = {
    '/bendpath/mask': 'sensor_msgs/msg/Image',
    '/bendpath/surfaces': 'visualization_msgs/msg/MarkerArray',
    '/bendpath/slope': 'geometry_msgs/msg/Vector3Stamped',
    '/bendpath/overlay': 'sensor_msgs/msg/Image',
    '/cmd_vel_advice': 'geometry_msgs/msg/TwistStamped',
    '/bendpath/motion': 'std_msgs/msg/String',
}


@pytest.fixture(scope='module')
def drive(tmp_path_factory):
    """Make a short synthetic drive (320x240, 5 Hz) with its truth."""
    path = tmp_path_factory.mktemp('drive') / 'bag'
    make_bag(frames_from_synthetic(FRAMES, 320, 240, seed=3), path, rate_hz=5.0,
             start_ns=START)
    return path


def read_topics(bag_dir):
    """Return ``{topic: [(log_time, msgtype, msg)]}`` of every topic of a bag."""
    from rosbags.rosbag2 import Reader
    out: dict = {}
    with Reader(bag_dir) as reader:
        for conn, log_time, data in reader.messages():
            msg = deserialize_message(bytes(data), message_class(conn.msgtype))
            out.setdefault(conn.topic, []).append((log_time, conn.msgtype, msg))
    return out


def canonical(value):
    """Return an rclpy message as nested tuples, NaN as a string (NaN != NaN)."""
    if hasattr(value, 'get_fields_and_field_types'):
        return tuple((name, canonical(getattr(value, name)))
                     for name in value.get_fields_and_field_types())
    if isinstance(value, float):
        return 'nan' if value != value else value
    if isinstance(value, (list, tuple)):
        return tuple(canonical(v) for v in value)
    if hasattr(value, 'tobytes'):
        return value.tobytes()
    return value


def stamp_of(msg) -> int:
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


STAMPED = ProcessOptions(advise_overrides={'twist_stamped': True})


def test_outputs_follow_design_and_keep_input_stamps(drive, tmp_path):
    summary = process_bag(drive, tmp_path / 'out', STAMPED)
    assert summary.frames == FRAMES and summary.malformed == 0
    topics = read_topics(tmp_path / 'out')
    assert {t: v[0][1] for t, v in topics.items()} == EXPECTED
    stamps = [stamp_ns(i, 5.0, START) for i in range(FRAMES)]
    for topic, messages in topics.items():
        assert [log for log, _, _ in messages] == stamps, topic
        if topic == '/bendpath/motion':
            assert {m.data for _, _, m in messages} <= {'brake', 'accelerate', 'maintain'}
            continue
        if topic == '/bendpath/surfaces':  # MarkerArray: every marker has the header
            assert [{stamp_of(k) for k in m.markers} for _, _, m in messages] == \
                [{s} for s in stamps]
            assert {k.header.frame_id for _, _, m in messages for k in m.markers} == \
                {'camera_optical_frame'}
            continue
        assert [stamp_of(m) for _, _, m in messages] == stamps, topic
        frame_ids = {m.header.frame_id for _, _, m in messages}
        assert frame_ids == ({'base_link'} if topic == '/cmd_vel_advice'
                             else {'camera_optical_frame'}), topic
    for _, _, mask in topics['/bendpath/mask']:
        assert (mask.height, mask.width, mask.encoding) == (240, 320, 'mono8')
        ids = np.frombuffer(mask.data, np.uint8)
        assert ids.size == 240 * 320 and ids.max() <= 5
    for _, _, overlay in topics['/bendpath/overlay']:
        assert (overlay.height, overlay.width, overlay.encoding) == (240, 320, 'bgr8')
    assert all(isinstance(m, MarkerArray) and m.markers
               for _, _, m in topics['/bendpath/surfaces'])
    # the CSV has one row per frame, joined by stamp, with the advised speed and motion
    rows = list(csv.DictReader(open(summary.csv)))
    assert [int(r['stamp_ns']) for r in rows] == stamps
    motions = [m.data for _, _, m in topics['/bendpath/motion']]
    speeds = [m.twist.linear.x for _, _, m in topics['/cmd_vel_advice']]
    assert [r['motion'] for r in rows] == motions
    assert [float(r['advised_speed']) for r in rows] == speeds
    slopes = [m.vector.x for _, _, m in topics['/bendpath/slope']]
    assert [float(r['slope_rad']) if r['slope_rad'] else float('nan') for r in rows] == \
        pytest.approx(slopes, nan_ok=True)
    assert all(float(r['processing_ms']) > 0 for r in rows)


def test_processing_is_deterministic(drive, tmp_path):
    # Compared field by field: rclpy's CDR serialiser leaves alignment padding bytes
    # uninitialised, so equal messages need not be equal bytes.
    process_bag(drive, tmp_path / 'a', ProcessOptions(overlay=False))
    process_bag(drive, tmp_path / 'b', ProcessOptions(overlay=False))
    first, second = read_topics(tmp_path / 'a'), read_topics(tmp_path / 'b')
    assert canonical(list(first.items())) == canonical(list(second.items()))
    assert sum(len(v) for v in first.values()) == FRAMES * 5
    assert '/bendpath/overlay' not in first


@pytest.mark.parametrize('jobs', [1, 2])
def test_truncated_input_keeps_processed_frames_and_fails(drive, tmp_path, jobs):
    storage = next(drive.glob('*.mcap'))
    cut = tmp_path / 'cut.mcap'
    data = storage.read_bytes()
    cut.write_bytes(data[:len(data) * 2 // 3])
    good = []
    with pytest.raises(BagCorruptError):
        good.extend(ImageBag(cut))
    assert 0 < len(good) < FRAMES
    with pytest.raises(BagCorruptError) as info:
        process_bag(cut, tmp_path / 'out', ProcessOptions(jobs=jobs))
    assert info.value.count == len(good) and str(cut) in str(info.value)
    topics = read_topics(tmp_path / 'out')  # closed properly: readable
    assert all(len(v) == len(good) for v in topics.values()) and len(topics) == 6
    rows = list(csv.DictReader(open(tmp_path / 'out' / 'frames.csv')))
    assert len(rows) == len(good)


def test_cli_process_exit_status_and_message(drive, tmp_path, capsys):
    assert cli_main(['bag', 'process', str(drive), '--out', str(tmp_path / 'ok'),
                     '--no-overlay']) == 0
    assert 'frames/s' in capsys.readouterr().out
    broken = tmp_path / 'broken'
    shutil.copytree(drive, broken)
    storage = next(broken.glob('*.mcap'))
    storage.write_bytes(storage.read_bytes()[:storage.stat().st_size // 2])
    assert cli_main(['bag', 'process', str(broken), '--out', str(tmp_path / 'bad')]) == 1
    err = capsys.readouterr().err
    assert str(storage) in err and 'message #' in err and 'kept' in err
    assert (tmp_path / 'bad' / 'metadata.yaml').is_file()
    assert cli_main(['bag', 'process', str(drive), '--out', str(tmp_path / 'ok')]) == 1
    assert 'exists already' in capsys.readouterr().err


def test_params_files_apply_like_ros(tmp_path, drive):
    params = tmp_path / 'advise.yaml'
    params.write_text('/**:\n  ros__parameters:\n    cruise_speed: 0.7\n'
                      'advise:\n  ros__parameters:\n    safe_speed: 0.1\n'
                      'other:\n  ros__parameters:\n    safe_speed: 0.9\n')
    assert read_ros_params(params, 'advise') == {'cruise_speed': 0.7, 'safe_speed': 0.1}
    with pytest.raises(ValueError, match='outside'):
        bad = tmp_path / 'bad.yaml'
        bad.write_text('/**:\n  ros__parameters:\n    safe_speed: 50.0\n')
        process_bag(drive, tmp_path / 'never', ProcessOptions(advise_params=bad))
    assert not (tmp_path / 'never').exists()


def test_image_topic_messages_decode_like_the_node(drive):
    # bag process deserialises with rclpy, as the node receives them
    message = next(iter(ImageBag(drive)))
    msg = deserialize_message(message.rawdata, Image)
    assert (msg.width, msg.height, msg.encoding) == (320, 240, 'bgr8')


def test_compressed_input_gives_full_size_outputs(tmp_path):
    bag = tmp_path / 'jpeg'
    make_bag(frames_from_synthetic(4, 320, 240, seed=3), bag, rate_hz=5.0,
             compressed='jpeg', start_ns=START)
    summary = process_bag(bag, tmp_path / 'out', STAMPED)
    assert summary.frames == 4
    topics = read_topics(tmp_path / 'out')
    assert [stamp_of(m) for _, _, m in topics['/bendpath/mask']] == \
        [stamp_ns(i, 5.0, START) for i in range(4)]
    assert {(m.width, m.height) for _, _, m in topics['/bendpath/mask']} == {(320, 240)}


def test_unknown_parameter_names_in_params_files_are_not_silently_ignored(tmp_path):
    known = {'safe_speed', 'cruise_speed', 'pipeline.outline.gate_d2'}
    own = tmp_path / 'own.yaml'
    own.write_text('advise:\n  ros__parameters:\n    safe_sped: 0.1\n')
    with pytest.raises(ValueError, match="no parameter 'safe_sped' \\(did you mean 'safe_speed'"):
        read_ros_params(own, 'advise', known)
    shared = tmp_path / 'shared.yaml'
    shared.write_text('/**:\n  ros__parameters:\n    use_sim_time: true\n    gain: 2.0\n'
                      '    pipeline:\n      outline:\n        gate_d2: 20.0\n'
                      'advise:\n  ros__parameters:\n    qos_overrides:\n      depth: 1\n'
                      '    safe_speed: 0.2\n')
    with pytest.warns(UserWarning, match="no parameter 'gain'") as caught:
        values = read_ros_params(shared, 'advise', known)
    assert len(caught) == 1            # use_sim_time and qos_overrides.* are ROS's own
    assert values['safe_speed'] == 0.2 and values['pipeline.outline.gate_d2'] == 20.0


def test_the_shipped_params_files_name_only_known_parameters(recwarn):
    from bendpath_ros.bags.process import _advise_configs, _perceive_configs
    root = Path(__file__).resolve().parent.parent / 'config'
    options = ProcessOptions(perceive_params=root / 'perceive.yaml',
                             advise_params=root / 'advise.yaml')
    assert _perceive_configs(options)['session'].method == 'auto'
    assert _advise_configs(options)['node'].mode == 'advisory'
    assert not [w for w in recwarn if issubclass(w.category, UserWarning)]


def test_bag_process_reports_unknown_params_file_names(tmp_path, drive, capsys):
    shared = tmp_path / 'shared.yaml'
    shared.write_text('/**:\n  ros__parameters:\n    smoothing_taw: 0.1\n')
    assert cli_main(['bag', 'process', str(drive), '--out', str(tmp_path / 'a'),
                     '--no-overlay', '--perceive-params', str(shared)]) == 0
    err = capsys.readouterr().err
    assert 'bendpath bag: warning:' in err
    assert "'smoothing_taw' (did you mean 'smoothing_tau'?)" in err
    own = tmp_path / 'own.yaml'
    own.write_text('perceive:\n  ros__parameters:\n    smoothing_taw: 0.1\n')
    assert cli_main(['bag', 'process', str(drive), '--out', str(tmp_path / 'b'),
                     '--no-overlay', '--perceive-params', str(own)]) == 1
    assert 'bendpath bag: error:' in capsys.readouterr().err
    assert not (tmp_path / 'b').exists()


def camera_info_bag(path, infos: dict, frames: int = 4):
    """Write a 320x240 ``/cam/image_raw`` bag, ``infos[i]`` (CameraInfo) before frame i."""
    from bendpath_ros.bags.make import image_message
    from bendpath_ros.bags.writer import BagWriter
    with BagWriter(path) as writer:
        for i, frame in enumerate(frames_from_synthetic(frames, 320, 240, seed=3)):
            t = stamp_ns(i, 5.0, START)
            if i in infos:
                writer.write_rclpy('/cam/camera_info', t - 1, infos[i])
            writer.write_rosbags('/cam/image_raw', t, image_message(frame.image, t, 'cam',
                                                                    None))
    return path


def info_msg(fx: float, width: int = 640, height: int = 480):
    from sensor_msgs.msg import CameraInfo
    msg = CameraInfo(width=width, height=height)
    msg.k = [fx, 0.0, width / 2, 0.0, fx, height / 2, 0.0, 0.0, 1.0]
    return msg


def focal_column(summary) -> list[str]:
    with open(summary.csv) as stream:
        return [row['focal_px'] for row in csv.DictReader(stream)]


def test_a_camera_info_beside_the_image_topic_gives_the_focal_length(tmp_path):
    bag = camera_info_bag(tmp_path / 'in', {1: info_msg(640.0), 2: info_msg(0.0)})
    with pytest.warns(UserWarning, match=r'1 CameraInfo message\(s\) on /cam/camera_info '
                                         r'ignored, first #1: fx \(K\[0\]\) = 0'):
        summary = process_bag(bag, tmp_path / 'out')
    # before the first CameraInfo uncalibrated; then fx scaled 640 -> 320 px wide; the
    # invalid one at frame 2 leaves the valid one in use
    assert focal_column(summary) == ['', '320.0', '320.0', '320.0']
    assert summary.camera_info == '/cam/camera_info (1 valid, fx 640)'
    assert 'intrinsics: /cam/camera_info (1 valid, fx 640)' in summary.describe()


def test_camera_info_is_not_used_when_switched_off_or_absent(tmp_path):
    bag = camera_info_bag(tmp_path / 'in', {0: info_msg(640.0)}, frames=2)
    off = process_bag(bag, tmp_path / 'off',
                      ProcessOptions(perceive_overrides={'use_camera_info': False}))
    assert focal_column(off) == ['', '']
    assert 'not used (use_camera_info false)' in off.camera_info
    plain = camera_info_bag(tmp_path / 'plain', {}, frames=2)
    assert focal_column(process_bag(plain, tmp_path / 'out')) == ['', '']


def test_the_pipeline_file_of_the_perceive_params_is_used(tmp_path, drive, monkeypatch):
    import bendpath_ros.core.session as session
    seen = []
    real = session.PerceptionSession.__init__

    def spy(self, pipeline_config=None, config=None, understand=None):
        seen.append(pipeline_config)
        real(self, pipeline_config, config, understand)
    monkeypatch.setattr(session.PerceptionSession, '__init__', spy)
    pipeline = tmp_path / 'pipeline.yaml'
    pipeline.write_text('lines:\n  max_segments: 77\n')
    params = tmp_path / 'perceive.yaml'
    params.write_text(f"/**:\n  ros__parameters:\n    pipeline_config: '{pipeline}'\n")
    process_bag(drive, tmp_path / 'a', ProcessOptions(perceive_params=params))
    assert seen[-1].lines.max_segments == 77
    pipeline.write_text('lines:\n  max_segmnts: 77\n')
    with pytest.raises(ValueError, match=f"{pipeline}: no such field 'lines.max_segmnts'"):
        process_bag(drive, tmp_path / 'b',
                    ProcessOptions(perceive_overrides={'pipeline_config': str(pipeline)}))


def _hooded_looping_bag(path):
    """Write a 320x240 drive with a static bonnet, a malformed message and a loop.

    Frames 0-10 at 5 Hz, then a message whose data does not fit its size, then frames
    11-15 stamped from the start again (the header stamps go backwards, the log times
    on).  The bonnet (an ellipse over the bottom rows, the same pixels in every frame)
    becomes the session's static region after ``StaticConfig.min_frames`` frames.
    """
    from bendpath_ros.bags.make import image_message
    from bendpath_ros.bags.writer import BagWriter
    images = [f.image.copy() for f in frames_from_synthetic(16, 320, 240, seed=3)]
    yy, xx = np.mgrid[0:240, 0:320]
    bonnet = ((xx - 160) / 192.0) ** 2 + ((yy - 300) / 120.0) ** 2 < 1
    rng = np.random.default_rng(0)
    paint = np.clip(np.array([90.0, 95.0, 100.0]) + rng.normal(0, 2, (int(bonnet.sum()), 3)),
                    0, 255).astype(np.uint8)
    with BagWriter(path) as writer:
        log = 0
        for i, image in enumerate(images):
            image[bonnet] = paint
            if i == 11:
                bad = Image(height=240, width=320, encoding='bgr8', step=960, data=b'\x00' * 7)
                bad.header.stamp.sec = START // 10**9 + 100
                writer.write_rclpy('/image', stamp_ns(log, 5.0, START), bad)
                log += 1
            header = stamp_ns(i if i < 11 else i - 11, 5.0, START)
            writer.write_rosbags('/image', stamp_ns(log, 5.0, START),
                                 image_message(image, header, 'cam', None))
            log += 1
    return path


def _rows_without_timings(csv_path):
    keep = ('index', 'stamp_ns', 'slope_rad', 'confidence', 'raw_slope_rad', 'motion',
            'advised_speed', 'healthy', 'reason', 'focal_px', 'mask_confidence', 'error')
    return [{k: row[k] for k in keep} for row in csv.DictReader(open(csv_path))]


def test_jobs_give_the_same_outputs_in_the_same_order(tmp_path):
    bag = _hooded_looping_bag(tmp_path / 'in')
    one = process_bag(bag, tmp_path / 'one', ProcessOptions(jobs=1))
    two = process_bag(bag, tmp_path / 'two', ProcessOptions(jobs=2))
    assert (one.frames, one.malformed) == (two.frames, two.malformed) == (16, 1)
    first, second = read_topics(tmp_path / 'one'), read_topics(tmp_path / 'two')
    assert canonical(list(first.items())) == canonical(list(second.items()))
    rows = _rows_without_timings(one.csv)
    assert rows == _rows_without_timings(two.csv)
    assert [r['error'] != '' for r in rows] == [False] * 11 + [True] + [False] * 5
    # the static region reached the pipeline in both: without it the masks differ once
    # the bonnet has been seen for min_frames frames, and only then
    off = process_bag(bag, tmp_path / 'off', ProcessOptions(
        jobs=2, perceive_overrides={'static_region': False}))
    masks = [canonical(m) for _, _, m in first['/bendpath/mask']]
    plain = [canonical(m) for _, _, m in read_topics(tmp_path / 'off')['/bendpath/mask']]
    assert off.frames == 16 and masks[:8] == plain[:8] and masks[8:11] != plain[8:11]


def test_jobs_must_be_a_positive_integer():
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match='jobs'):
            ProcessOptions(jobs=bad)


def test_no_mask_writes_the_same_slopes_and_advice_without_the_mask(drive, tmp_path):
    # the frames run the slope method (bending for auto): slopes and advice are auto's
    full, lean = tmp_path / 'full', tmp_path / 'lean'
    whole = process_bag(drive, full, STAMPED)
    summary = process_bag(drive, lean, replace(STAMPED, mask=False))
    a, b = read_topics(full), read_topics(lean)
    assert {'/bendpath/mask', '/bendpath/surfaces'} <= set(a)
    assert not {'/bendpath/mask', '/bendpath/surfaces', '/bendpath/overlay'} & set(b)
    for topic in ('/bendpath/slope', '/cmd_vel_advice', '/bendpath/motion'):
        assert [canonical(m) for _, _, m in a[topic]] == [canonical(m) for _, _, m in b[topic]]
    assert summary.frames == FRAMES
    rows = list(csv.DictReader(summary.csv.open()))
    assert not any(k.startswith('forest.') and rows[0][k] for k in rows[0])
    # no mask, no mask confidence; the full run has one per frame, a probability
    assert all(row['mask_confidence'] == '' for row in rows)
    full_rows = list(csv.DictReader(whole.csv.open()))
    assert all(0.0 <= float(row['mask_confidence']) <= 1.0 for row in full_rows)


def test_the_throughput_benchmark_times_every_pass_over_the_whole_bag(drive, tmp_path):
    import os

    from bendpath_ros.replay.bench import bag_process_throughput
    cpus = os.sched_getaffinity(0)
    passes = bag_process_throughput(drive, tmp_path / 'out', {min(cpus)}, passes=2)
    assert [p.frames for p in passes] == [FRAMES, FRAMES]
    assert all(p.wall_s > 0 and p.bag_s > 0 for p in passes)
    assert os.sched_getaffinity(0) == cpus                  # the pinning is undone
