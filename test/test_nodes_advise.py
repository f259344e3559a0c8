"""The advise node as a real process over loopback DDS (ROS_DOMAIN_ID 62).

Advisory mode: Table 3 signs, timeout brake and recovery, NaN and low confidence,
run-time parameters; filter mode: the planner's cmd_vel adjusted; SIGINT exits 0.
"""

from __future__ import annotations

import math
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped, Vector3Stamped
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
from std_msgs.msg import String

DOMAIN = 62
RATE = 20.0  # slope messages per second


class Rig:
    """One advise process, the probe, publishers and everything received."""

    def __init__(self, tmp, name: str, extra: list[str], twist=Twist) -> None:
        env = ros_env(tmp, DOMAIN)
        self.name = name
        self.advisory = 'mode:=filter' not in extra
        self.node = NodeProcess('advise', [
            '-r', f'__node:={name}', '-r', f'__ns:=/{name}',
            '--params-file', str(REPO / 'config' / 'advise.yaml'),
            '-p', 'timeout:=2.0', '-p', 'tick_rate:=20.0', '-p', 'diagnostics_period:=0.2',
            *extra], env, tmp / f'{name}.log')
        self.probe = Probe(DOMAIN, f'probe_{name}')
        ns = f'/{name}/'
        self.slope_pub = self.probe.node.create_publisher(Vector3Stamped,
                                                          ns + 'bendpath/slope', 10)
        self.cmd_pub = self.probe.node.create_publisher(twist, ns + 'cmd_vel', 10)
        self.advice = collect(self.probe, twist, ns + 'cmd_vel_advice')
        self.motion = collect(self.probe, String, ns + 'bendpath/motion')
        self.diag = collect(self.probe, DiagnosticArray, '/diagnostics')
        self.t = 100.0
        self.probe.spin_until(
            lambda: self.slope_pub.get_subscription_count() >= 1
            and self.probe.node.count_publishers(ns + 'cmd_vel_advice') >= 1
            and self.probe.node.count_publishers(ns + 'bendpath/motion') >= 1,
            60, 'advise to match', self.node)
        self.full_name = f'{name}/{name}'

    def slopes(self, values, confidence: float = 1.0, resend_s: float | None = None) -> None:
        """Publish slopes (stamps advance by 1/RATE), waiting for the answer to each.

        Advisory mode answers with a TwistStamped carrying the slope's stamp; filter mode
        with a motion.  (After a timeout the node also publishes on its own: the stamp
        tells the answers apart.)  With ``resend_s`` a slope not answered within that many
        seconds is published again (same stamp), for 20 s in all: discovery is matched
        from each side on its own, so the first messages after the probe sees the node's
        publishers can still be lost (volatile QoS) -- the warm-up resends, the tests
        after it do not.
        """
        for g in values:
            self.t += 1.0 / RATE
            msg = Vector3Stamped()
            msg.header.stamp.sec = int(self.t)
            msg.header.stamp.nanosec = int(round((self.t % 1) * 1e9))
            msg.vector.x, msg.vector.y, msg.vector.z = float(g), float(confidence), float(g)
            stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
            count = len(self.motion)
            if self.advisory:
                def answered(s=stamp):
                    return any((a.header.stamp.sec, a.header.stamp.nanosec) == s
                               for a in self.advice[-5:])
            else:
                def answered(c=count):
                    return len(self.motion) > c
            self._publish_until(msg, answered, resend_s, f'answer to the slope of {stamp}')
            self.probe.spin_until(lambda c=count: len(self.motion) > c, 20,
                                  'motion for a slope', self.node)

    def _publish_until(self, msg, answered, resend_s: float | None, what: str) -> None:
        """Publish ``msg`` and spin until ``answered()``, resending every ``resend_s``."""
        deadline = time.monotonic() + 20.0
        while True:
            self.slope_pub.publish(msg)
            wait = 20.0 if resend_s is None else min(resend_s, deadline - time.monotonic())
            try:
                self.probe.spin_until(answered, max(wait, 0.0), what, self.node)
                return
            except AssertionError:
                if resend_s is None or time.monotonic() >= deadline or not self.node.alive():
                    raise

    def warm_up(self) -> None:
        """Send flat slopes until the node is out of its start-up fail-safe."""
        for _ in range(10):
            self.slopes([0.0], resend_s=2.0)
            if self.motion[-1].data == 'maintain':
                return
        raise AssertionError('advise did not leave its start-up fail-safe')

    def wait_motion(self, expected: str) -> None:
        """Wait until the newest motion is ``expected``.

        A motion has no stamp, and after a timeout the node also publishes on its own, so
        the newest motion (not a count) is what the tests check.
        """
        self.probe.spin_until(lambda: self.motion and self.motion[-1].data == expected, 20,
                              f'motion {expected!r}', self.node)

    def answer(self):
        """Return the advice that answered the last slope."""
        if not self.advisory:
            return self.advice[-1]
        for advice in reversed(self.advice):
            t = advice.header.stamp.sec + advice.header.stamp.nanosec * 1e-9
            if abs(t - self.t) < 1e-6:
                return advice
        raise AssertionError('no answer to the last slope')

    def status(self, condition, what: str, timeout: float = 20.0):
        """Wait for a speed-advice diagnostics status that satisfies ``condition``."""
        found = []

        def ok():
            while self.diag:
                status = diagnostics_values(self.diag.pop(0), f'{self.name}: speed advice')
                if status is not None and condition(*status):
                    found.append(status)
                    return True
            return False
        self.probe.spin_until(ok, timeout, what, self.node)
        return found[0]

    def close(self) -> None:
        self.probe.close()
        self.node.close()


@pytest.fixture(scope='module')
def advisory(tmp_path_factory):
    rig = Rig(tmp_path_factory.mktemp('advise'), 'advisory',
              ['-p', 'mode:=advisory', '-p', 'twist_stamped:=true'], twist=TwistStamped)
    try:
        rig.warm_up()
        yield rig
    finally:
        rig.close()


def speed(msg) -> float:
    return msg.twist.linear.x if isinstance(msg, TwistStamped) else msg.linear.x


def test_table3_in_the_live_node(advisory):
    # Until the first slopes arrive the node may already have timed out (fail-safe at
    # start-up, see warm_up), so the speed starts between safe_speed and cruise_speed.
    v0 = speed(advisory.answer())
    assert advisory.answer().header.frame_id == 'base_link'
    assert 0.2 - 1e-9 <= v0 <= 0.5 + 1e-9  # between safe_speed and cruise_speed
    advisory.slopes([0.1] * 5)
    advisory.wait_motion('accelerate')
    up = speed(advisory.answer())
    assert up == pytest.approx(v0 + 5 * 0.5 / RATE)  # gain*G = 0.5 m/s^2 for 5 steps
    advisory.slopes([-0.1] * 5)
    advisory.wait_motion('brake')
    assert speed(advisory.answer()) == pytest.approx(up - 5 * 0.5 / RATE)
    advisory.slopes([0.01] * 3)  # inside the dead band
    advisory.wait_motion('maintain')
    assert speed(advisory.answer()) == pytest.approx(v0)


def test_timeout_brakes_and_slopes_recover(advisory):
    advisory.slopes([0.3] * 35)  # 0.5 m/s^2 for 1.75 s from >= 0.2 m/s: capped at 1.0
    assert speed(advisory.answer()) == pytest.approx(1.0)
    n = len(advisory.advice)
    level, message, values = advisory.status(
        lambda lvl, m, v: 'no slope for' in m, 'timeout in diagnostics')
    assert level == 1 and values['fail_safe'] == 'true'
    assert values['slope_publishers'] == '1'  # the probe's, matched by the subscription
    advisory.probe.spin_until(lambda: speed(advisory.advice[-1]) <= 0.2 + 1e-9, 20,
                              'braking to safe_speed', advisory.node)
    braking = [speed(m) for m in advisory.advice[n:]]
    assert all(b <= a + 1e-9 for a, b in zip(braking[:-1], braking[1:], strict=True))
    assert braking[-1] == pytest.approx(0.2)  # safe_speed, not below
    advisory.wait_motion('brake')
    advisory.slopes([0.1])  # recover_count = 2: still braking (recovering 1/2)
    assert speed(advisory.answer()) == pytest.approx(0.2)
    advisory.status(lambda lvl, m, v: 'recovering (1/2' in m, 'recovering in diagnostics')
    advisory.slopes([0.1])
    advisory.wait_motion('accelerate')
    assert speed(advisory.answer()) == pytest.approx(0.2 + 0.5 / RATE)
    advisory.status(lambda lvl, m, v: lvl == 0, 'healthy again')


def test_nan_and_low_confidence_brake(advisory):
    advisory.slopes([0.0] * 2)
    advisory.slopes([math.nan])
    advisory.wait_motion('brake')
    advisory.status(lambda lvl, m, v: 'slope is nan' in m, 'NaN reason')
    advisory.slopes([0.0] * 2)
    advisory.slopes([0.2], confidence=0.05)
    advisory.wait_motion('brake')
    advisory.status(lambda lvl, m, v: 'confidence 0.05' in m, 'confidence reason')


def test_parameters_change_at_run_time(advisory):
    refused = set_parameters(advisory.probe, advisory.full_name,
                             {'slope_exit_rad': 0.2, 'slope_enter_rad': 0.1})
    assert not refused[0].successful and 'slope_exit_rad' in refused[0].reason
    refused = set_parameters(advisory.probe, advisory.full_name, {'mode': 'filter'})
    assert not refused[0].successful and 'read-only' in refused[0].reason
    refused = set_parameters(advisory.probe, advisory.full_name, {'max_speed': 50.0})
    assert not refused[0].successful
    kept = get_parameters(advisory.probe, advisory.full_name,
                          ['slope_exit_rad', 'mode', 'max_speed'])
    assert kept == [math.radians(1.0), 'advisory', 1.0]
    refused = set_parameters(advisory.probe, advisory.full_name, {'max_speed': 0.3})
    assert not refused[0].successful and 'cruise_speed=0.5 is outside' in refused[0].reason
    ok = set_parameters(advisory.probe, advisory.full_name,
                        {'cruise_speed': 0.25, 'max_speed': 0.3})
    assert all(r.successful for r in ok), [r.reason for r in ok]
    advisory.slopes([0.0, 0.0] + [0.3] * 15)
    assert speed(advisory.answer()) == pytest.approx(0.3)  # the new limit holds


def test_sigint_exits_zero(advisory):
    assert advisory.node.interrupt() == 0, advisory.node.output()


def test_filter_mode_adjusts_the_planner_speed(tmp_path):
    rig = Rig(tmp_path, 'filter', ['-p', 'mode:=filter'])
    try:
        rig.probe.spin_until(lambda: rig.cmd_pub.get_subscription_count() >= 1, 30,
                             'cmd_vel match', rig.node)

        def command(v: float) -> Twist:
            cmd = Twist()
            cmd.linear.x, cmd.angular.z = v, 0.25
            count = len(rig.advice)
            rig.cmd_pub.publish(cmd)
            rig.probe.spin_until(lambda: len(rig.advice) > count, 20, 'filtered cmd_vel',
                                 rig.node)
            return rig.advice[-1]
        rig.warm_up()
        flat = command(0.6)
        assert speed(flat) == pytest.approx(0.6) and flat.angular.z == 0.25
        rig.slopes([-0.2] * 4)  # 4 steps at max_decel 1.0 m/s^2
        assert speed(command(0.6)) == pytest.approx(0.6 - 4 * 1.0 / RATE)
        rig.slopes([0.2] * 20)
        assert speed(command(0.6)) == pytest.approx(0.9)  # filter_max_boost 0.3
        assert speed(command(0.0)) == 0.0  # a stopped planner is never moved
        assert rig.node.interrupt() == 0, rig.node.output()
    finally:
        rig.close()
