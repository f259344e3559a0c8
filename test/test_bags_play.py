"""``bendpath bag play``: real rclpy publication of a bag, only after a subscriber matched.

The player runs as its own process (ROS_DOMAIN_ID 68, loopback only); the subscriber is
created only after the player said it is waiting, so a player that did not wait would
lose the first frames.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CompressedImage, Image

from bendpath_ros.bags.make import SourceFrame, make_bag, stamp_ns
from bendpath_ros.messages.image_codec import decode_compressed, image_msg_to_bgr

DOMAIN_ID = 68
START = 1_600_000_000 * 10**9


def frames(n):
    rng = np.random.default_rng(7)
    return [SourceFrame(rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)) for _ in range(n)]


def play_and_receive(tmp_path, bag, msg_type, topic, rate):
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               ROS_LOG_DIR=str(tmp_path / 'log'), PYTHONUNBUFFERED='1')
    player = subprocess.Popen(
        [sys.executable, '-m', 'bendpath_ros.cli.main', 'bag', 'play', str(bag), '--rate',
         str(rate), '--wait-timeout', '60'], env=env, stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True)
    first_line = player.stdout.readline()
    assert 'waiting for 1 subscriber' in first_line, first_line
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    got = []
    try:
        node = rclpy.create_node('bag_play_test', context=context)
        node.create_subscription(msg_type, topic, lambda m: got.append((time.monotonic(), m)),
                                 QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        stop = threading.Event()

        def spin():
            while not stop.is_set():
                executor.spin_once(timeout_sec=0.05)
        thread = threading.Thread(target=spin)
        thread.start()
        output, _ = player.communicate(timeout=60)
        deadline = time.monotonic() + 10
        while len(got) < 8 and time.monotonic() < deadline:
            time.sleep(0.05)
        stop.set()
        thread.join()
    finally:
        rclpy.try_shutdown(context=context)
    assert player.returncode == 0, first_line + output
    assert 'published 8 messages' in output
    return got


def test_play_waits_for_the_subscriber_and_keeps_stamps_and_timing(tmp_path):
    make_bag(frames(8), tmp_path / 'bag', rate_hz=10.0, start_ns=START)
    got = play_and_receive(tmp_path, tmp_path / 'bag', Image, 'image', rate=2.0)
    assert len(got) == 8
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in got]
    assert stamps == [stamp_ns(i, 10.0, START) for i in range(8)]
    assert all(image_msg_to_bgr(m).shape == (48, 64, 3) for _, m in got)
    # 10 Hz bag at x2: 7 gaps of 50 ms = 0.35 s on the player's absolute schedule. Receipt
    # times carry the delivery jitter of a loaded 2-core machine (a late first message
    # shortens the span), so the bounds only separate "paced" from "as fast as possible"
    # (8 small messages in a few ms) and from "not scaled by the rate factor" (0.7 s).
    span = got[-1][0] - got[0][0]
    assert 0.1 < span < 0.65, span


def test_play_compressed_on_image_compressed(tmp_path):
    make_bag(frames(8), tmp_path / 'bag', rate_hz=20.0, compressed='png')
    got = play_and_receive(tmp_path, tmp_path / 'bag', CompressedImage, 'image/compressed',
                           rate=0.0)
    assert len(got) == 8
    assert all(decode_compressed(m).shape == (48, 64, 3) for _, m in got)
