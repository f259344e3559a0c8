"""The ``advise`` node: sloping gradient in, Table 3 speed advice out.

Subscribes ``bendpath/slope`` (geometry_msgs/Vector3Stamped: x = G rad, y = confidence,
as ``perceive`` publishes it) and publishes ``cmd_vel_advice`` (geometry_msgs/Twist, or
TwistStamped with ``twist_stamped``) and ``bendpath/motion`` (std_msgs/String ``brake`` /
``accelerate`` / ``maintain``), plus ``/diagnostics``.  The policy is
:class:`bendpath_ros.core.advisor.SpeedAdvisor`; this node only moves messages.

Modes (``mode``, read-only):

- ``advisory``: every slope message gives one ``cmd_vel_advice`` with ``linear.x`` the
  proposed speed (other components 0).
- ``filter``: subscribes ``cmd_vel`` (same type as the output) from a planner and
  republishes it on ``cmd_vel_advice`` with ``linear.x`` adjusted; angular and the other
  components pass unchanged.

Time: an observation's time is the slope's header stamp (the image stamp), so the numbers
equal offline ``bag process`` on the same bag; a zero stamp falls back to the receipt
time.  A timer at ``tick_rate`` checks the timeout on the same time base, extrapolated
with the monotonic clock since the last slope; when it has elapsed the node brakes to
``safe_speed`` and keeps publishing the braking advice (advisory mode) at ``tick_rate``.
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass, field

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist, TwistStamped, Vector3Stamped
from rclpy.node import Node
from std_msgs.msg import String

from bendpath_ros.core.advisor import AdvisorConfig, SpeedAdvisor
from bendpath_ros.nodes.parameters import ParameterBinding
from bendpath_ros.nodes.runtime import endpoints, run_node


@dataclass(frozen=True)
class AdviseConfig:
    """Node-level parameters of ``advise`` (mode and message types are read-only)."""

    mode: str = field(default='advisory', metadata={
        'description': "'advisory' (propose a speed) or 'filter' (adjust cmd_vel) "
                       '(read-only)'})
    twist_stamped: bool = field(default=False, metadata={
        'description': 'use geometry_msgs/TwistStamped instead of Twist for cmd_vel_advice '
                       'and, in filter mode, cmd_vel (read-only)'})
    base_frame: str = field(default='base_link', metadata={
        'description': 'frame_id of TwistStamped advice (REP 105 base frame)'})
    tick_rate: float = field(default=10.0, metadata={
        'description': 'timeout checks per second; braking advice rate after a timeout, Hz',
        'range': (0.5, 200.0)})
    diagnostics_period: float = field(default=1.0, metadata={
        'description': 'period of /diagnostics, s', 'range': (0.05, 60.0)})

    def __post_init__(self) -> None:
        if self.mode not in ('advisory', 'filter'):
            raise ValueError(f"mode={self.mode!r} is not 'advisory' or 'filter'")


READ_ONLY = ('mode', 'twist_stamped')


def parameter_groups() -> dict:
    """Return the parameter groups of the node: ``{group: (prefix, default config)}``."""
    return {'node': ('', AdviseConfig()), 'advisor': ('', AdvisorConfig())}


def _stamp_seconds(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


class AdviseNode(Node):
    """Turn the dominant slope into brake / accelerate / maintain speed advice."""

    def __init__(self) -> None:
        super().__init__('advise')
        self._lock = threading.Lock()
        self._params = ParameterBinding(self, parameter_groups(), READ_ONLY,
                                        self._on_params)
        cfg = self._params.configs['node']
        self._start = time.monotonic()
        self.advisor = SpeedAdvisor(self._params.configs['advisor'], t0=0.0)
        self._last_obs = (0.0, self._start)  # (observation time, monotonic receipt)
        self._slopes = 0
        self._twist_type = TwistStamped if cfg.twist_stamped else Twist
        self._advice_pub = self.create_publisher(self._twist_type, 'cmd_vel_advice', 10)
        self._motion_pub = self.create_publisher(String, 'bendpath/motion', 10)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._slope_sub = self.create_subscription(Vector3Stamped, 'bendpath/slope',
                                                   self._on_slope, 10)
        if cfg.mode == 'filter':
            self.create_subscription(self._twist_type, 'cmd_vel', self._on_cmd_vel, 10)
        self._tick_timer = self.create_timer(1.0 / cfg.tick_rate, self._on_tick)
        self._diag_timer = self.create_timer(cfg.diagnostics_period, self._diagnose)
        self.get_logger().info(f'ready: {endpoints(self)}; mode {cfg.mode}; input QoS '
                               'reliable, depth 10')

    def _on_params(self, changed: dict) -> None:
        if 'advisor' in changed:
            with self._lock:
                self.advisor.reconfigure(changed['advisor'])
        if 'node' in changed:
            old, new = self._params.configs['node'], changed['node']
            if new.tick_rate != old.tick_rate:
                self.destroy_timer(self._tick_timer)
                self._tick_timer = self.create_timer(1.0 / new.tick_rate, self._on_tick)
            if new.diagnostics_period != old.diagnostics_period:
                self.destroy_timer(self._diag_timer)
                self._diag_timer = self.create_timer(new.diagnostics_period, self._diagnose)

    def _now(self) -> float:
        """Return the current time on the observation time base (module docstring)."""
        t_obs, receipt = self._last_obs
        return t_obs + (time.monotonic() - receipt)

    def _on_slope(self, msg: Vector3Stamped) -> None:
        stamp = _stamp_seconds(msg.header)
        receipt = time.monotonic()
        with self._lock:
            t = stamp if stamp > 0.0 else self._now()
            self._last_obs = (t, receipt)
            self._slopes += 1
            advice = self.advisor.observe(t, msg.vector.x, msg.vector.y)
        self._motion_pub.publish(String(data=advice.motion))
        if self._params.configs['node'].mode == 'advisory':
            self._publish_speed(advice.speed, msg.header.stamp)

    def _on_tick(self) -> None:
        with self._lock:
            before = self.advisor.advice
            advice = self.advisor.tick(self._now())
        if advice is before:
            return  # nothing changed: before the timeout ticks are silent
        self._motion_pub.publish(String(data=advice.motion))
        if self._params.configs['node'].mode == 'advisory':
            self._publish_speed(advice.speed, self.get_clock().now().to_msg())

    def _on_cmd_vel(self, msg) -> None:
        with self._lock:
            self.advisor.tick(self._now())
            twist = msg.twist if isinstance(msg, TwistStamped) else msg
            speed = self.advisor.filter_speed(float(twist.linear.x))
        out = self._twist_type()
        if isinstance(out, TwistStamped):
            out.header = msg.header
            out.twist = msg.twist
            out.twist.linear.x = speed
        else:
            out.linear, out.angular = msg.linear, msg.angular
            out.linear.x = speed
        self._advice_pub.publish(out)

    def _publish_speed(self, speed: float, stamp) -> None:
        twist = Twist()
        twist.linear.x = float(speed)
        if self._twist_type is TwistStamped:
            out = TwistStamped(twist=twist)
            out.header.stamp = stamp
            out.header.frame_id = self._params.configs['node'].base_frame
            self._advice_pub.publish(out)
        else:
            self._advice_pub.publish(twist)

    def _diagnose(self) -> None:
        with self._lock:
            advice = self.advisor.advice
            age = time.monotonic() - self._last_obs[1]
            slopes = self._slopes
        values = {
            'mode': self._params.configs['node'].mode, 'motion': advice.motion,
            'speed': f'{advice.speed:.3f}', 'accel': f'{advice.accel:.3f}',
            'slope_rad': f'{advice.slope_rad:.4f}', 'confidence': f'{advice.confidence:.3f}',
            'slopes_received': str(slopes),
            # publishers the slope subscription itself has matched (can lag behind the
            # graph's view: a slope sent before the match is not received)
            'slope_publishers': str(self._slope_sub.get_publisher_count()),
            'last_slope_age_s': f'{age:.2f}' if slopes else 'inf',
            'fail_safe': str(not advice.healthy).lower(), 'reason': advice.reason,
        }
        level = DiagnosticStatus.OK if advice.healthy else DiagnosticStatus.WARN
        status = DiagnosticStatus(
            level=level, name=f'{self.get_fully_qualified_name()}: speed advice',
            message=advice.reason, hardware_id=self.get_fully_qualified_name(),
            values=[KeyValue(key=k, value=v) for k, v in values.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(array)


def main(args=None) -> int:
    """Run the node (``ros2 run bendpath_ros advise``)."""
    return run_node(AdviseNode, args, name='advise')


if __name__ == '__main__':
    sys.exit(main())

