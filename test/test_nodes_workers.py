"""The perceive node with worker processes (``workers:=2``) over loopback DDS (domain 65).

Known answer: frames sent one at a time give, frame for frame, the slope messages of one
:class:`PerceptionSession` run on the same frames and stamps in this process; frames sent
in a burst come out in stamp order, each counted once (processed, dropped as stale or
malformed); a malformed message is skipped; SIGINT stops the node and its workers; a
worker killed is replaced.
"""

from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from nodes_harness import NodeProcess, Probe, collect, diagnostics_values, ros_env
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Image

from bendpath_ros.core.session import PerceptionSession
from bendpath_ros.core.synthetic import SceneSpec, generate_sequence
from bendpath_ros.messages.image_codec import fill_image
from bendpath_ros.replay.processes import child_pids

DOMAIN = 65
NODE = 'perceive_workers'
START_SEC = 1_700_000_000


@pytest.fixture(scope='module')
def frames():
    """Twelve frames of a generated drive at 320x240."""
    return [s.image for s in generate_sequence(
        12, seed=5, base=SceneSpec(width=320, height=240, seed=5))]


@pytest.fixture(scope='module')
def rig(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('workers')
    env = ros_env(tmp, DOMAIN)
    node = NodeProcess('perceive', ['-r', f'__node:={NODE}', '-p', 'workers:=2',
                                    '-p', 'qos_reliability:=reliable', '-p', 'qos_depth:=20',
                                    '-p', 'diagnostics_period:=0.2'], env, tmp / 'node.log')
    probe = Probe(DOMAIN)
    pub = probe.node.create_publisher(Image, 'image',
                                      QoSProfile(depth=10,
                                                 reliability=ReliabilityPolicy.RELIABLE))
    slopes = collect(probe, Vector3Stamped, 'bendpath/slope')
    diag = collect(probe, DiagnosticArray, '/diagnostics')
    probe.spin_until(lambda: pub.get_subscription_count() >= 1
                     and probe.node.count_publishers('bendpath/slope') >= 1,
                     60, 'perceive to match', node)
    try:
        yield node, probe, pub, slopes, diag
    finally:
        probe.close()
        node.close()


def image_msg(image: np.ndarray, k: int) -> Image:
    msg = fill_image(Image(), image, 'bgr8')
    msg.header.stamp.sec, msg.header.stamp.nanosec = START_SEC + k // 10, (k % 10) * 10**8
    msg.header.frame_id = 'cam'
    return msg


def stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def test_ready_line_names_the_worker_processes(rig):
    node, probe, *_ = rig
    probe.spin_until(lambda: 'ready:' in node.output(), 30, 'the ready line', node)
    assert '2 worker processes' in node.output()


def test_frames_one_at_a_time_give_the_in_process_session_answers(rig, frames):
    node, probe, pub, slopes, _ = rig
    expected = PerceptionSession()
    for k, image in enumerate(frames[:8]):
        msg = image_msg(image, k)
        t = stamp(msg)
        pub.publish(msg)
        probe.spin_until(lambda t=t: any(stamp(m) == t for m in slopes), 60,
                         f'the slope of frame {k}', node)
        got = next(m for m in slopes if stamp(m) == t).vector
        want = expected.process(image, t)
        assert (got.x, got.y, got.z) == pytest.approx(
            (want.slope_rad, want.confidence,
             np.nan if want.scene.slope_rad is None else want.scene.slope_rad), nan_ok=True)


def newest_values(diag) -> dict | None:
    for array in reversed(diag):
        found = diagnostics_values(array, 'perception')
        if found is not None:
            return found[2]
    return None


def test_a_malformed_frame_is_skipped_and_counted(rig):
    node, probe, pub, slopes, diag = rig
    bad = Image(height=240, width=320, encoding='bgr8', step=960, data=b'\x00' * 5)
    bad.header.stamp.sec = START_SEC + 50
    pub.publish(bad)
    probe.spin_until(lambda: (newest_values(diag) or {}).get('frames_malformed') == '1',
                     30, 'the malformed frame counted', node)
    assert node.alive()


def test_a_burst_comes_out_in_stamp_order_each_frame_counted_once(rig, frames):
    node, probe, pub, slopes, diag = rig
    before = len(slopes)
    sent = [image_msg(image, 100 + k) for k, image in enumerate(frames)]
    for msg in sent:
        pub.publish(msg)
    last = stamp(sent[-1])
    probe.spin_until(lambda: any(stamp(m) == last for m in slopes), 60,
                     "the slope of the burst's last frame", node)
    got = [stamp(m) for m in slopes[before:]]
    assert got == sorted(got) and len(set(got)) == len(got)
    assert set(got) <= {stamp(m) for m in sent}

    def counted():
        v = newest_values(diag)
        return v is not None and int(v['frames_processed']) >= 8 + len(got) and (
            int(v['frames_received']) == int(v['frames_processed']) + int(v['frames_dropped'])
            + int(v['frames_malformed']) + int(v['frames_failed']))
    probe.spin_until(counted, 30, 'every frame counted once', node)


def test_sigint_stops_the_node_and_its_workers(rig):
    node, *_ = rig
    assert node.interrupt() == 0


def test_a_worker_killed_is_replaced_and_the_node_goes_on(tmp_path, frames):
    """A worker killed (as the out-of-memory killer would) costs the frames it held.

    The node logs it, starts new workers and answers the next frames.
    """
    env = ros_env(tmp_path, DOMAIN + 1)
    node = NodeProcess('perceive', ['-r', '__node:=perceive_kill', '-p', 'workers:=2',
                                    '-p', 'qos_reliability:=reliable'], env,
                       tmp_path / 'node.log')
    probe = Probe(DOMAIN + 1)
    try:
        pub = probe.node.create_publisher(Image, 'image', QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE))
        slopes = collect(probe, Vector3Stamped, 'bendpath/slope')
        probe.spin_until(lambda: pub.get_subscription_count() >= 1, 60, 'match', node)

        def answered(k):
            msg = image_msg(frames[k], 200 + k)
            pub.publish(msg)
            probe.spin_until(lambda: any(stamp(m) == stamp(msg) for m in slopes), 60,
                             f'the slope of frame {k}', node)
        answered(0)
        workers = [p for p in child_pids(node.proc.pid)
                   if b'spawn_main' in Path(f'/proc/{p}/cmdline').read_bytes()]
        assert len(workers) == 2
        os.kill(workers[0], signal.SIGKILL)
        # the next frames go through new workers (the first may be lost with the old ones)
        for k in (1, 2):
            try:
                answered(k)
            except AssertionError:
                if k == 2:
                    raise
        assert node.alive()
        assert 'worker process died' in node.output()
        assert node.interrupt() == 0
    finally:
        probe.close()
        node.close()


def test_the_node_benchmark_gives_perceive_as_many_cpus_as_workers(monkeypatch):
    import bendpath_ros.replay.bench as bench
    monkeypatch.setattr(bench.os, 'sched_getaffinity', lambda pid: {0, 1, 2, 3})
    assert bench.cpu_plan() == ({0}, {1, 2, 3})
    assert bench.cpu_plan(2) == ({0, 1}, {2, 3})
    assert bench.cpu_plan(4) == ({0, 1, 2, 3}, None)      # nothing left: the rest shares
    assert bench.cpu_plan(9) == ({0, 1, 2, 3}, None)


def test_the_memory_of_a_node_counts_its_worker_processes():
    import subprocess
    import sys

    from bendpath_ros.replay.processes import read_rss_kib, read_tree_rss_kib
    parent = subprocess.Popen([sys.executable, '-c', (
        'import subprocess, sys, time\n'
        "code = 'import time; print(1, flush=True); time.sleep(30)'\n"
        "kids = [subprocess.Popen([sys.executable, '-c', code], stdout=subprocess.PIPE)"
        ' for _ in range(2)]\n'
        '[k.stdout.readline() for k in kids]\n'      # both started and settled
        "print('ready', flush=True)\n"
        'time.sleep(30)\n')], stdout=subprocess.PIPE, text=True)
    try:
        assert parent.stdout.readline().strip() == 'ready'
        kids = child_pids(parent.pid)
        assert len(kids) == 2
        own = read_rss_kib(parent.pid)[0]
        total = read_tree_rss_kib(parent.pid)[0]
        assert total == own + sum(read_rss_kib(k)[0] for k in kids)
    finally:
        for pid in child_pids(parent.pid):
            os.kill(pid, signal.SIGKILL)
        parent.kill()
        parent.wait()
