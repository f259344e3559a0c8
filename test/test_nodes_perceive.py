"""The perceive node as a real process over loopback DDS (ROS_DOMAIN_ID 63).

One node process serves the whole file (start-up costs seconds); the tests run in file
order: start-up diagnostics, every encoding with header and mask checks, malformed and
stale input, run-time parameters, camera_info, SIGINT.
"""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from nodes_harness import (
    REPO,
    NodeProcess,
    Probe,
    collect,
    diagnostics_values,
    get_parameters,
    ros_env,
    set_parameters,
)
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from test_nodes_codec_camera import mosaic, packed_422
from visualization_msgs.msg import MarkerArray

from bendpath_ros.messages.image_codec import fill_image

DOMAIN = 63
NODE = 'perceive_under_test'
OUT_TOPICS = {'bendpath/mask': Image, 'bendpath/surfaces': MarkerArray,
              'bendpath/slope': Vector3Stamped, 'bendpath/overlay': Image}


def corridor(h: int, w: int, seed: int = 0) -> np.ndarray:
    """Draw a BGR corridor: floor, walls and edges converging to a vanishing point."""
    rng = np.random.default_rng(seed)
    img = np.full((h, w, 3), 90, np.uint8)
    vp = (w // 2, h // 2 - h // 10)
    floor = np.array([[0, h - 1], [w - 1, h - 1], [vp[0] + w // 12, vp[1] + h // 10],
                      [vp[0] - w // 12, vp[1] + h // 10]], np.int32)
    cv2.fillPoly(img, [floor], (60, 120, 60))
    for k in range(12):
        x = int(k * (w - 1) / 11)
        cv2.line(img, (x, h - 1), vp, (230, 230, 230), 2)
        cv2.line(img, (x, 0), vp, (30, 30, 30), 2)
    noise = rng.integers(0, 12, img.shape, dtype=np.uint8)
    return cv2.add(img, noise)


class Rig:
    """The node process, the probe, its publishers and everything received."""

    def __init__(self, tmp: object) -> None:
        self.tmp = tmp
        env = ros_env(tmp, DOMAIN)
        self.node = NodeProcess('perceive', [
            '-r', f'__node:={NODE}', '--params-file', str(REPO / 'config' / 'perceive.yaml'),
            '-p', 'subscribe_compressed:=true', '-p', 'diagnostics_period:=0.2',
            '-p', 'warn_throttle:=0.0',
            '-p', 'mask_smoothing_tauu:=0.1',    # misspelt on purpose: warned, ignored
            '-p', 'pipeline.lines.max_side:=320'],  # a parameter of earlier releases
            env, tmp / 'perceive.log')
        self.probe = Probe(DOMAIN)
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.pub = self.probe.node.create_publisher(Image, 'image', reliable)
        self.cpub = self.probe.node.create_publisher(CompressedImage, 'image/compressed',
                                                     reliable)
        self.got = {t: collect(self.probe, cls, t) for t, cls in OUT_TOPICS.items()}
        self.diag = collect(self.probe, DiagnosticArray, '/diagnostics')
        self.published = 0  # messages published on `image`
        self.probe.spin_until(
            lambda: self.pub.get_subscription_count() >= 1
            and self.cpub.get_subscription_count() >= 1
            and all(self.probe.node.count_publishers(t) >= 1 for t in OUT_TOPICS),
            60, 'perceive to match', self.node)

    def status(self):
        """Return (level, message, values) of the newest perception diagnostics."""
        for array in reversed(self.diag):
            found = diagnostics_values(array, 'perception')
            if found is not None:
                return found
        return None

    def wait_status(self, condition, what: str, timeout: float = 30.0):
        """Wait for a diagnostics message newer than now that satisfies ``condition``."""
        start = len(self.diag)

        def ok():
            for array in self.diag[start:]:
                found = diagnostics_values(array, 'perception')
                if found is not None and condition(*found):
                    return True
            return False
        try:
            self.probe.spin_until(ok, timeout, what, self.node)
        except AssertionError as exc:
            raise AssertionError(f'{exc}\nlast status: {self.status()}') from None
        return self.status()

    def fresh_status(self):
        """Return a status produced after everything sent so far was counted."""
        self.wait_status(lambda *s: True, 'a diagnostics message')
        return self.wait_status(lambda *s: True, 'a second diagnostics message')

    def outputs_of(self, topic: str, sec: int, nanosec: int) -> list:
        """Return the received messages of ``topic`` with this stamp."""
        def header(m):
            return m.markers[0].header if isinstance(m, MarkerArray) else m.header
        return [m for m in self.got[topic]
                if (header(m).stamp.sec, header(m).stamp.nanosec) == (sec, nanosec)]

    def send_until(self, msg, topic: str = 'bendpath/slope', timeout: float = 30.0,
                   publisher=None) -> None:
        """Publish ``msg`` (again every second) until ``topic`` answers with its stamp."""
        pub = publisher or self.pub
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        deadline = [0.0]

        def answered():
            if self.outputs_of(topic, *stamp):
                return True
            if time.monotonic() > deadline[0]:
                pub.publish(msg)
                self.published += pub is self.pub
                deadline[0] = time.monotonic() + 1.0
            return False
        self.probe.spin_until(answered, timeout, f'{topic} for stamp {stamp}', self.node)


@pytest.fixture(scope='module')
def rig(tmp_path_factory):
    rig = Rig(tmp_path_factory.mktemp('perceive'))
    try:
        yield rig
    finally:
        rig.probe.close()
        rig.node.close()


def image_msg(array: np.ndarray, encoding: str, sec: int, nanosec: int, frame: str,
              pad: int = 0) -> Image:
    msg = fill_image(Image(), array, None if encoding in ('rgb8', 'rgba8') else encoding)
    if encoding in ('rgb8', 'rgba8'):
        msg.encoding = encoding  # the bytes are what they are: channel order is the test
    if pad:
        rows = np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.step)
        padded = np.concatenate([rows, np.full((msg.height, pad), 77, np.uint8)], axis=1)
        msg.step += pad
        msg.data = padded.tobytes()
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    msg.header.frame_id = frame
    return msg


def test_image_is_subscribed_with_the_sensor_data_profile(rig):
    def ours(topic):
        return [i for i in rig.probe.node.get_subscriptions_info_by_topic(topic)
                if i.node_name == NODE]
    rig.probe.spin_until(lambda: ours('image') and ours('image/compressed'), 30,
                         'subscription info with the node name', rig.node)
    infos = ours('image')
    assert len(infos) == 1
    assert infos[0].qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    assert infos[0].qos_profile.durability == DurabilityPolicy.VOLATILE
    assert ours('image/compressed')[0].qos_profile.reliability == \
        ReliabilityPolicy.BEST_EFFORT


def test_warns_before_any_image(rig):
    level, message, values = rig.wait_status(lambda *s: True, 'first diagnostics')
    assert level == 1  # DiagnosticStatus.WARN
    assert message == 'no image received yet'
    assert values['frames_received'] == '0'


BGR = corridor(240, 320)
CASES = [
    ('bgr8', BGR, 0),
    ('rgb8', BGR[:, :, ::-1], 3),
    ('bgra8', cv2.cvtColor(BGR, cv2.COLOR_BGR2BGRA), 0),
    ('rgba8', cv2.cvtColor(BGR, cv2.COLOR_BGR2RGBA), 8),
    ('mono8', cv2.cvtColor(BGR, cv2.COLOR_BGR2GRAY), 5),
    ('mono16', cv2.cvtColor(BGR, cv2.COLOR_BGR2GRAY).astype(np.uint16) * 257, 2),
    ('yuyv', packed_422(BGR, 'yuyv'), 4),          # a USB camera's raw format
    ('bayer_rggb8', mosaic(BGR, 'RGGB'), 0),        # a machine-vision camera's
]


@pytest.mark.parametrize(('index', 'case'), list(enumerate(CASES)), ids=[c[0] for c in CASES])
def test_every_output_keeps_the_header_and_the_mask_the_size(rig, index, case):
    encoding, pixels, pad = case
    sec, nanosec, frame = 1000 + index, 123456789 - index, f'cam{index}_optical'
    rig.send_until(image_msg(pixels, encoding, sec, nanosec, frame, pad),
                   'bendpath/overlay')
    for topic in OUT_TOPICS:
        msgs = rig.outputs_of(topic, sec, nanosec)
        assert msgs, topic
        heads = [x.markers[0].header if topic == 'bendpath/surfaces' else x.header
                 for x in msgs]
        assert all(h.frame_id == frame for h in heads), topic
    mask = rig.outputs_of('bendpath/mask', sec, nanosec)[-1]
    assert (mask.height, mask.width, mask.encoding) == (240, 320, 'mono8')
    ids = np.unique(np.frombuffer(mask.data, np.uint8))
    assert set(ids.tolist()) <= {0, 1, 2, 3, 4, 5}
    markers = rig.outputs_of('bendpath/surfaces', sec, nanosec)[-1].markers
    assert markers[0].action == 3  # DELETEALL first
    assert all(m.header.frame_id == frame and m.header.stamp.sec == sec for m in markers)
    overlay = rig.outputs_of('bendpath/overlay', sec, nanosec)[-1]
    assert (overlay.height, overlay.width, overlay.encoding) == (240, 320, 'bgr8')


def test_weak_evidence_warns(rig):
    flat = image_msg(np.full((240, 320), 128, np.uint8), 'mono8', 1500, 0, 'flat')
    rig.send_until(flat, 'bendpath/slope')  # a featureless frame: no slope evidence
    slope = rig.outputs_of('bendpath/slope', 1500, 0)[-1].vector
    assert np.isnan(slope.z)
    level, message, values = rig.wait_status(
        lambda lvl, m, v: m.startswith('evidence too weak'), 'weak evidence WARN')
    assert level == 1 and float(values['evidence']) < 0.3
    assert values['slope_source'] == 'none'
    assert values['work_scale'] == '1'                   # a 320x240 frame: never halved


def test_compressed_input_is_processed(rig):
    msg = CompressedImage(format='jpeg')
    msg.data = cv2.imencode('.jpg', BGR)[1].tobytes()
    msg.header.stamp.sec, msg.header.frame_id = 2000, 'jpeg_optical'
    rig.send_until(msg, 'bendpath/mask', publisher=rig.cpub)
    mask = rig.outputs_of('bendpath/mask', 2000, 0)[-1]
    assert (mask.height, mask.width, mask.header.frame_id) == (240, 320, 'jpeg_optical')


def test_malformed_messages_are_skipped_counted_and_warned(rig):
    bad = [image_msg(BGR, 'bgr8', 3000, 0, 'bad'), image_msg(BGR, 'bgr8', 3001, 0, 'bad'),
           image_msg(BGR, 'bgr8', 3002, 0, 'bad')]
    bad[0].encoding = 'nv21'
    bad[1].data = bytes(100)            # shorter than height * step
    bad[2].height, bad[2].width = 0, 0  # zero dimensions
    corrupt = CompressedImage(format='jpeg')
    corrupt.data = b'\xff\xd8' + bytes(range(256)) * 3
    for msg, pub in [(m, rig.pub) for m in bad] + [(corrupt, rig.cpub)]:
        before = int(rig.status()[2]['frames_malformed'])
        pub.publish(msg)  # one at a time: a burst would be dropped as stale
        rig.wait_status(lambda lvl, m, v, b=before: int(v['frames_malformed']) > b,
                        f'malformed frame counted ({msg.header.stamp.sec})')
    assert rig.node.alive()
    good = image_msg(BGR, 'bgr8', 3100, 0, 'good')
    rig.send_until(good, 'bendpath/mask')  # still serving
    log = rig.node.output()
    assert 'malformed raw image skipped: unknown encoding' in log
    assert 'data has 100 bytes' in log
    assert 'malformed compressed image skipped: cannot decode' in log
    assert not rig.outputs_of('bendpath/mask', 3000, 0)


def test_stale_frames_are_dropped_and_the_newest_is_processed(rig):
    def skipped(v):  # replaced in the mailbox, or never reached the callback
        return int(v['frames_dropped']) + int(v['frames_unseen'])

    def seen(v):
        return int(v['frames_received']) + int(v['frames_unseen'])
    big = corridor(480, 640, seed=3)
    frames = [image_msg(big, 'bgr8', 4000 + k, 0, 'burst') for k in range(25)]
    pipeline = rig.tmp / 'max_side_640.yaml'
    pipeline.write_text('lines:\n  max_side: 640\n')
    assert set_parameters(rig.probe, NODE, {'pipeline_config': str(pipeline)})[0].successful
    values = rig.fresh_status()[2]
    skipped_before, seen_before = skipped(values), seen(values)
    published_before = rig.published
    for msg in frames:  # a 100 Hz camera, faster than the pipeline
        rig.pub.publish(msg)
        rig.published += 1
        rig.probe.executor.spin_once(timeout_sec=0.01)
    rig.send_until(frames[-1], 'bendpath/mask')
    got = {m.header.stamp.sec for m in rig.got['bendpath/mask']} & set(range(4000, 4025))
    assert 4024 in got
    assert len(got) < 25  # the node did not process the backlog
    # The frames not processed were replaced in the mailbox (frames_dropped) or never
    # reached the callback (frames_unseen, publication sequence-number gaps).  The count
    # can miss a frame that DDS neither delivered nor numbered as lost (seen once in ~15
    # runs), it never counts more than were skipped.
    resent = rig.published - published_before - len(frames)
    values = rig.wait_status(
        lambda lvl, m, v: seen(v) >= seen_before + len(frames) - 1,
        'the burst counted')[2]
    values = rig.fresh_status()[2]
    assert 1 <= skipped(values) - skipped_before <= len(frames) + resent - len(got), values
    assert float(values['input_rate_hz']) >= 0.0


def test_parameters_change_at_run_time_and_invalid_ones_are_refused(rig):
    results = set_parameters(rig.probe, NODE, {'overlay_alpha': 2.0})
    assert not results[0].successful
    assert 'not within bounds' in results[0].reason or 'range' in results[0].reason, \
        results[0].reason
    results = set_parameters(rig.probe, NODE, {'method': 'nope'})
    assert not results[0].successful and "method='nope'" in results[0].reason
    results = set_parameters(rig.probe, NODE, {'qos_depth': 5})
    assert not results[0].successful and 'read-only' in results[0].reason
    results = set_parameters(rig.probe, NODE, {'smoothing_tau': 'fast'})
    assert not results[0].successful and 'type' in results[0].reason, results[0].reason
    assert get_parameters(rig.probe, NODE, ['overlay_alpha', 'method', 'qos_depth',
                                            'smoothing_tau']) == [0.45, 'auto', 1, 0.15]
    bad = rig.tmp / 'bad_pipeline.yaml'
    bad.write_text('lines:\n  max_segments: -3\n')
    results = set_parameters(rig.probe, NODE, {'pipeline_config': str(bad)})
    assert not results[0].successful
    assert f'{bad}: lines.max_segments: -3 is outside its range' in results[0].reason
    pipeline = rig.tmp / 'max_segments_200.yaml'
    pipeline.write_text('lines:\n  max_segments: 200\n')
    ok = set_parameters(rig.probe, NODE, {'method': 'bending', 'publish_overlay': False,
                                          'pipeline_config': str(pipeline)})
    assert all(r.successful for r in ok), [r.reason for r in ok]
    assert get_parameters(rig.probe, NODE, ['method', 'pipeline_config']) == \
        ['bending', str(pipeline)]
    rig.wait_status(lambda lvl, m, v: v['method'] == 'bending'
                    and v['pipeline_config'] == str(pipeline), 'method in diagnostics')
    first, second = (image_msg(BGR, 'bgr8', 5000 + k, 0, 'p') for k in range(2))
    rig.send_until(first, 'bendpath/slope')
    rig.send_until(second, 'bendpath/slope')  # overlay of `first` would have come by now
    assert not rig.outputs_of('bendpath/overlay', 5000, 0)
    assert not rig.outputs_of('bendpath/overlay', 5001, 0)


def camera_info(fx: float, width: int = 640, height: int = 480, fy: float | None = None,
                sec: int = 0) -> CameraInfo:
    msg = CameraInfo(width=width, height=height, distortion_model='plumb_bob')
    msg.k = [float(fx), 0.0, width / 2, 0.0, float(fy or fx), height / 2, 0.0, 0.0, 1.0]
    msg.header.stamp.sec, msg.header.frame_id = sec, 'cam_optical'
    return msg


def send_camera_info(rig, msg, counter: str) -> None:
    """Publish ``msg`` on ``camera_info`` (again every second) until ``counter`` grows."""
    if not hasattr(rig, 'info_pub'):
        rig.info_pub = rig.probe.node.create_publisher(
            CameraInfo, 'camera_info', QoSProfile(depth=1,
                                                  reliability=ReliabilityPolicy.RELIABLE))
        rig.probe.spin_until(lambda: rig.info_pub.get_subscription_count() >= 1, 30,
                             'perceive to subscribe camera_info', rig.node)
    before = int(rig.fresh_status()[2][counter])
    deadline = [0.0]

    def counted():
        status = rig.status()
        if status is not None and int(status[2][counter]) > before:
            return True
        if time.monotonic() > deadline[0]:
            rig.info_pub.publish(msg)
            deadline[0] = time.monotonic() + 1.0
        return False
    rig.probe.spin_until(counted, 30, f'{counter} to grow', rig.node)


def test_frames_run_uncalibrated_before_any_camera_info(rig):
    rig.send_until(image_msg(BGR, 'bgr8', 6000, 0, 'u'), 'bendpath/slope')
    values = rig.fresh_status()[2]
    assert values['camera_info_topic'] == '/camera_info'  # beside /image
    assert (values['intrinsics'], values['focal_px']) == ('none', 'nan')
    assert values['camera_info_received'] == '0'


@pytest.mark.parametrize(('msg', 'reason'), [
    (camera_info(0.0), 'fx (K[0]) = 0 is not positive'),
    (camera_info(float('nan')), 'not finite'),
    (camera_info(500.0, width=0), 'width = 0 is not a positive integer'),
    (camera_info(500.0, fy=50.0), 'fx / fy = 10'),
], ids=['fx 0', 'fx nan', 'width 0', 'fx/fy 10'])
def test_a_malformed_camera_info_is_ignored_with_a_warning(rig, msg, reason):
    send_camera_info(rig, msg, 'camera_info_rejected')
    assert 'camera_info on /camera_info ignored: ' in rig.node.output()
    assert reason in rig.node.output()
    assert rig.status()[2]['last_problem'].startswith('camera_info ignored')
    assert rig.node.alive()


def test_camera_info_fx_scaled_to_the_image_width_is_the_focal_length(rig):
    send_camera_info(rig, camera_info(500.0, 640, 480), 'camera_info_received')
    rig.send_until(image_msg(BGR, 'bgr8', 6100, 0, 'c'), 'bendpath/slope')  # 320 wide
    values = rig.fresh_status()[2]
    assert (values['intrinsics'], values['focal_px']) == ('camera_info', '250.00')
    # a malformed one later leaves the valid one in use
    send_camera_info(rig, camera_info(-1.0), 'camera_info_rejected')
    rig.send_until(image_msg(BGR, 'bgr8', 6101, 0, 'c'), 'bendpath/slope')
    values = rig.fresh_status()[2]
    assert (values['intrinsics'], values['focal_px']) == ('camera_info', '250.00')


def test_sigint_exits_zero(rig):
    assert rig.node.interrupt() == 0, rig.node.output()


def test_a_misspelt_start_up_parameter_is_named_in_the_log(rig):
    log = rig.node.output()
    assert "ignored: 'mask_smoothing_tauu' (did you mean 'mask_smoothing_tau'?), " \
        "'pipeline.lines.max_side' (now 'lines.max_side' of the pipeline file that " \
        "pipeline_config names)" in log
