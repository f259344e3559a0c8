"""perceive's mask on demand (``lazy_mask``) as a real process over loopback DDS (domain 66).

A robot that takes only the slope (``advise``) subscribes no mask: the frames then run the
bending method alone, whose slope is auto's (``core.fusion.slope_method``); a mask
subscriber brings auto back.  In the node's own thread and with two worker processes.
"""

from __future__ import annotations

import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from nodes_harness import REPO, NodeProcess, Probe, collect, diagnostics_values, ros_env
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image
from test_nodes_perceive import corridor, image_msg

DOMAIN = 66


@pytest.fixture(scope='module', params=[1, 2], ids=['in-thread', 'two-workers'])
def rig(request, tmp_path_factory):
    tmp = tmp_path_factory.mktemp('lazy')
    env = ros_env(tmp, DOMAIN)
    node = NodeProcess('perceive', ['-r', '__node:=perceive_lazy', '--params-file',
                                    str(REPO / 'config' / 'perceive.yaml'),
                                    '-p', 'diagnostics_period:=0.2',
                                    '-p', f'workers:={request.param}'], env, tmp / 'p.log')
    probe = Probe(DOMAIN)
    pub = probe.node.create_publisher(Image, 'image',
                                      QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    slopes = collect(probe, Vector3Stamped, 'bendpath/slope')
    diag = collect(probe, DiagnosticArray, '/diagnostics')
    probe.spin_until(lambda: pub.get_subscription_count() >= 1, 60, 'perceive to match', node)
    try:
        yield node, probe, pub, slopes, diag
    finally:
        probe.close()
        node.close()


def _frame_method_after(rig, stamp: int, wanted: str) -> None:
    """Publish frames until a slope for one of them arrives and diagnostics say ``wanted``."""
    node, probe, pub, slopes, diag = rig
    img = corridor(240, 320)
    state = {'sec': stamp, 'next': 0.0}

    def done():
        if time.monotonic() > state['next']:
            state['sec'] += 1
            pub.publish(image_msg(img, 'bgr8', state['sec'], 0, 'cam'))
            state['next'] = time.monotonic() + 0.5
        got = {m.header.stamp.sec for m in slopes}
        last = [diagnostics_values(a, 'perception') for a in diag[-3:]]
        return (any(s > stamp for s in got) and last
                and all(v is not None and v[2].get('frame_method') == wanted for v in last))
    probe.spin_until(done, 60, f'frame_method {wanted}', node)


def test_without_a_mask_subscriber_frames_run_only_the_slope_method(rig):
    _frame_method_after(rig, 100, 'bending')
    values = diagnostics_values(rig[4][-1], 'perception')[2]
    assert values['method'] == 'auto'


def test_a_mask_subscriber_brings_the_full_method_back(rig):
    node, probe, pub, slopes, diag = rig
    masks = collect(probe, Image, 'bendpath/mask')
    _frame_method_after(rig, 200, 'auto')
    probe.spin_until(lambda: any(m.header.stamp.sec > 200 for m in masks), 30,
                     'a mask', node)
    assert 'frames now run method auto' in node.output()
    values = diagnostics_values(diag[-1], 'perception')[2]
    assert 0.0 <= float(values['mask_confidence']) <= 1.0
