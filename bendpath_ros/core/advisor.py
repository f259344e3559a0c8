"""Speed advice from the sloping gradient: Table 3 of the bending paper as a controller.

Table 3 (bending paper, Section 3.6) maps the sloping gradient G(t) of the surface ahead
to a motion: ``G < 0`` down-sloping -> brake, ``G > 0`` up-sloping -> accelerate,
``G -> 0`` horizontal -> maintain.  The end of Section 3.6 adds that speed control is "a
motion function of G(t)", adjusted "step by step", and that a larger ``abs(G)`` "needs
more aggressive motion".  The paper gives no numbers; this module makes the rule a small
rate-limited controller and names every number as a field of :class:`AdvisorConfig`:

- **"G -> 0"** is a dead band with hysteresis: the motion leaves *maintain* only when
  ``|G| > slope_enter_rad`` and returns to it only when ``|G| < slope_exit_rad``
  (``slope_exit_rad <= slope_enter_rad``), so noise around the band edge cannot make the
  advice chatter.  The single-image rule :func:`bendpath_ros.core.slope.motion_for_slope`
  (``bendpath segment --json``) is the same band without hysteresis; both default to
  ``core.types.DEAD_BAND_RAD`` (2.5 degrees).  The sign of G is checked against
  ``slope_enter_rad`` for a direct accelerate <-> brake switch.
- **"more aggressive with larger |G|"**: the commanded acceleration is
  ``a = sign * min(limit, gain * |G|)`` (m/s^2), ``limit`` being ``max_accel`` for
  accelerate and ``max_decel`` for brake.
- **"step by step"**: the speed is integrated, ``v <- clip(v + a * dt, min_speed,
  max_speed)``, with ``dt`` the time between two slope observations, capped at ``max_dt``
  so a gap in the input cannot make a jump.

Two ways to use the speed (modes of the ``advise`` node):

- **advisory**: :meth:`SpeedAdvisor.speed` is the proposed speed, starting at
  ``cruise_speed`` and integrated from the last proposed value; *maintain* keeps it.
- **filter**: :meth:`SpeedAdvisor.filter_speed` adjusts a planner's linear speed by an
  offset ``delta`` integrated the same way (bounded by ``-max_speed`` and
  ``filter_max_boost``); on *maintain* the offset relaxes to 0 at the acceleration limits,
  so on flat ground the planner's own speed comes back.  A planner speed ``<= 0`` (stop or
  reverse) is passed through unchanged: the camera sees only what is ahead, and the filter
  must never move a robot its planner stopped.

Fail-safe (not in the paper; required for a robot): a slope that is NaN/inf/missing, a
confidence below ``min_confidence``, or no slope for longer than ``timeout`` puts the
advisor in fail-safe: motion ``brake``, a reason string, and the speed ramps down at
``max_decel`` to ``safe_speed`` (never up to it).  It leaves fail-safe after
``recover_count`` consecutive valid slopes and continues from the reduced speed.

Time is explicit: every call takes ``t`` (seconds, any monotonic time base, e.g. the
image stamps).  The state changes only in :meth:`SpeedAdvisor.observe` and, when the
timeout has elapsed, in :meth:`SpeedAdvisor.tick`; a tick before the timeout changes
nothing.  So the live node (which also ticks on a timer) and offline bag processing
(which only observes) give the same numbers on the same input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from bendpath_ros.core.types import (
    DEAD_BAND_RAD,
    MOTION_ACCELERATE,
    MOTION_BRAKE,
    MOTION_MAINTAIN,
)


def _meta(description: str, lo: float, hi: float) -> dict:
    return {'description': description, 'range': (lo, hi)}


@dataclass(frozen=True)
class AdvisorConfig:
    """Parameters of :class:`SpeedAdvisor`; units are SI (m/s, m/s^2, s, rad)."""

    cruise_speed: float = field(default=0.5, metadata=_meta(
        'advisory mode: speed proposed before any slope was seen, m/s', 0.0, 10.0))
    min_speed: float = field(default=0.0, metadata=_meta(
        'advisory mode: lowest proposed speed, m/s', 0.0, 10.0))
    max_speed: float = field(default=1.0, metadata=_meta(
        'highest advised (or filtered) speed, m/s', 0.0, 10.0))
    safe_speed: float = field(default=0.2, metadata=_meta(
        'fail-safe: speed to brake to when perception fails, m/s', 0.0, 10.0))
    max_accel: float = field(default=0.5, metadata=_meta(
        'acceleration limit on up-slopes, m/s^2', 0.0, 10.0))
    max_decel: float = field(default=1.0, metadata=_meta(
        'braking limit on down-slopes and in fail-safe, m/s^2', 0.0, 20.0))
    gain: float = field(default=5.0, metadata=_meta(
        'acceleration per radian of slope, a = gain*|G| (m/s^2/rad), Table 3 strength',
        0.0, 100.0))
    slope_enter_rad: float = field(default=DEAD_BAND_RAD, metadata=_meta(
        'dead band: |G| above this leaves maintain (rad, default 2.5 deg as '
        'core.slope.motion_for_slope)', 0.0, 0.5))
    slope_exit_rad: float = field(default=math.radians(1.0), metadata=_meta(
        'hysteresis: |G| below this returns to maintain (rad, <= slope_enter_rad)',
        0.0, 0.5))
    min_confidence: float = field(default=0.7, metadata=_meta(
        'fail-safe: slopes with a lower confidence are not trusted (0..1; the confidence is '
        'the calibrated probability that the motion is right, see docs/slope.md)', 0.0, 1.0))
    timeout: float = field(default=1.0, metadata=_meta(
        'fail-safe: brake when no slope arrived for this long, s', 0.01, 60.0))
    recover_count: int = field(default=2, metadata=_meta(
        'consecutive valid slopes needed to leave fail-safe', 1, 100))
    max_dt: float = field(default=0.5, metadata=_meta(
        'cap on the integration step between two updates, s', 0.001, 10.0))
    filter_max_boost: float = field(default=0.3, metadata=_meta(
        'filter mode: most the planner speed may be raised on up-slopes, m/s', 0.0, 10.0))

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            lo, hi = f.metadata['range']
            if not isinstance(value, (int, float)) or isinstance(value, bool) \
                    or not math.isfinite(value) or not lo <= value <= hi:
                raise ValueError(f'{f.name}={value!r} is outside [{lo}, {hi}]')
        if not self.min_speed <= self.max_speed:
            raise ValueError(f'min_speed={self.min_speed} > max_speed={self.max_speed}')
        if not self.min_speed <= self.cruise_speed <= self.max_speed:
            raise ValueError(f'cruise_speed={self.cruise_speed} is outside '
                             f'[min_speed={self.min_speed}, max_speed={self.max_speed}]')
        if not self.safe_speed <= self.max_speed:
            raise ValueError(f'safe_speed={self.safe_speed} > max_speed={self.max_speed}')
        if self.slope_exit_rad > self.slope_enter_rad:
            raise ValueError(f'slope_exit_rad={self.slope_exit_rad} > '
                             f'slope_enter_rad={self.slope_enter_rad} (no hysteresis)')


@dataclass(frozen=True)
class Advice:
    """The advisor's output after an update.

    Attributes
    ----------
    t : float
        Time of the update, s (caller's time base).
    speed : float
        Advisory mode: proposed linear speed, m/s.
    motion : str
        ``brake`` / ``accelerate`` / ``maintain``; always ``brake`` in fail-safe.
    accel : float
        Acceleration applied in this update, m/s^2 (negative = braking).
    healthy : bool
        False in fail-safe.
    reason : str
        Why: the Table 3 row, or what failed.
    slope_rad : float
        Last slope used (NaN when none).
    confidence : float
        Its confidence.
    """

    t: float
    speed: float
    motion: str
    accel: float
    healthy: bool
    reason: str
    slope_rad: float = math.nan
    confidence: float = 0.0


def table3_motion(slope: float, previous: str, enter: float, exit_: float) -> str:
    """Return the Table 3 motion for slope G with a hysteresis dead band.

    Parameters
    ----------
    slope : float
        Sloping gradient G (rad, positive uphill), finite.
    previous : str
        Motion of the previous update (``maintain`` at start).
    enter, exit_ : float
        Dead band half-widths, ``0 <= exit_ <= enter``: *maintain* is left when
        ``|G| > enter`` and re-entered when ``|G| < exit_``.

    Examples
    --------
    >>> table3_motion(0.03, 'maintain', 0.035, 0.0175)
    'maintain'
    >>> table3_motion(0.03, 'accelerate', 0.035, 0.0175)
    'accelerate'
    >>> table3_motion(-0.05, 'accelerate', 0.035, 0.0175)
    'brake'
    """
    if slope > enter:
        return MOTION_ACCELERATE
    if slope < -enter:
        return MOTION_BRAKE
    if previous == MOTION_ACCELERATE and slope >= exit_:
        return MOTION_ACCELERATE
    if previous == MOTION_BRAKE and slope <= -exit_:
        return MOTION_BRAKE
    return MOTION_MAINTAIN


def _toward(value: float, target: float, step: float) -> float:
    """Move ``value`` toward ``target`` by at most ``step`` (>= 0)."""
    return max(value - step, target) if value > target else min(value + step, target)


class SpeedAdvisor:
    """Stateful Table 3 speed advisor with limits, hysteresis and fail-safe.

    See the module docstring for the policy.  Not thread-safe; one instance per stream.

    Parameters
    ----------
    config : AdvisorConfig
    t0 : float
        Start time; the timeout counts from here until the first slope arrives.
    """

    def __init__(self, config: AdvisorConfig | None = None, t0: float = 0.0) -> None:
        self.config = config or AdvisorConfig()
        self._speed = self.config.cruise_speed
        self._delta = 0.0              # filter mode: offset added to the planner speed
        self._cap: float | None = None  # filter mode: fail-safe ceiling
        self._last_filter_out: float | None = None
        self._last_planner: float | None = None
        self._slope_motion = MOTION_MAINTAIN
        self._last_obs_t = t0
        self._last_t = t0
        self._failsafe = True
        self._good = self.config.recover_count - 1  # first valid slope is enough
        self._advice = Advice(t0, self._speed, MOTION_MAINTAIN, 0.0, False,
                              'no slope received yet')

    @property
    def advice(self) -> Advice:
        """The last advice (also returned by :meth:`observe` and :meth:`tick`)."""
        return self._advice

    @property
    def speed(self) -> float:
        """Advisory mode: proposed linear speed, m/s."""
        return self._speed

    @property
    def in_failsafe(self) -> bool:
        """True while braking because perception failed."""
        return self._failsafe

    def reconfigure(self, config: AdvisorConfig) -> None:
        """Use new parameters from now on; speeds are clipped into the new limits."""
        self.config = config
        self._speed = min(max(self._speed, config.min_speed), config.max_speed)
        self._delta = min(max(self._delta, -config.max_speed), config.filter_max_boost)

    def _step_dt(self, t: float) -> float:
        dt = t - self._last_t
        self._last_t = t
        return min(max(dt, 0.0), self.config.max_dt)

    def observe(self, t: float, slope: float | None, confidence: float = 1.0) -> Advice:
        """Take one slope observation at time ``t`` and return the new advice.

        Parameters
        ----------
        t : float
            Observation time, s (e.g. the image stamp).
        slope : float or None
            Sloping gradient G, rad, positive uphill; None / NaN / inf = no evidence.
        confidence : float
            0..1; below ``min_confidence`` the slope is not trusted.
        """
        cfg = self.config
        dt = self._step_dt(t)
        self._last_obs_t = t
        value = math.nan if slope is None else float(slope)
        conf = float(confidence) if confidence is not None else math.nan
        if not math.isfinite(value):
            return self._brake(t, dt, f'slope is {value} (no evidence)', value, conf)
        if not math.isfinite(conf) or conf < cfg.min_confidence:
            return self._brake(t, dt, f'confidence {conf:.2f} < min_confidence '
                               f'{cfg.min_confidence:.2f}', value, conf)
        if self._failsafe:
            self._good += 1
            if self._good < cfg.recover_count:
                return self._brake(t, dt, f'recovering ({self._good}/{cfg.recover_count} '
                                   'valid slopes)', value, conf, recovering=True)
            self._leave_failsafe()
        self._slope_motion = table3_motion(value, self._slope_motion, cfg.slope_enter_rad,
                                           cfg.slope_exit_rad)
        if self._slope_motion == MOTION_ACCELERATE:
            accel = min(cfg.max_accel, cfg.gain * abs(value))
            reason = f'up-sloping G={value:+.3f} rad: accelerate'
        elif self._slope_motion == MOTION_BRAKE:
            accel = -min(cfg.max_decel, cfg.gain * abs(value))
            reason = f'down-sloping G={value:+.3f} rad: brake'
        else:
            accel = 0.0
            reason = f'horizontal G={value:+.3f} rad: maintain'
        self._speed = min(max(self._speed + accel * dt, cfg.min_speed), cfg.max_speed)
        if self._slope_motion == MOTION_MAINTAIN:
            self._delta = _toward(self._delta, 0.0,
                                  (cfg.max_accel if self._delta < 0 else cfg.max_decel) * dt)
        else:
            self._delta = min(max(self._delta + accel * dt, -cfg.max_speed),
                              cfg.filter_max_boost)
        self._advice = Advice(t, self._speed, self._slope_motion, accel, True, reason,
                              value, conf)
        return self._advice

    def tick(self, t: float) -> Advice:
        """Check the timeout at time ``t`` (same time base as :meth:`observe`).

        Before the timeout nothing changes (so extra ticks do not alter the numbers);
        after it the advisor brakes toward ``safe_speed``.
        """
        age = t - self._last_obs_t
        if age <= self.config.timeout:
            return self._advice
        dt = self._step_dt(t)
        return self._brake(t, dt, f'no slope for {age:.2f} s (timeout '
                           f'{self.config.timeout:.2f} s)', math.nan, 0.0)

    def filter_speed(self, planner_speed: float) -> float:
        """Filter mode: return the planner's linear speed adjusted by the current advice.

        ``clip(planner + delta, 0, max_speed)``, below the fail-safe ceiling while braking;
        a planner speed ``<= 0`` or non-finite is returned unchanged (non-finite as 0).
        """
        cfg = self.config
        if not math.isfinite(planner_speed):
            return 0.0
        self._last_planner = planner_speed
        if planner_speed <= 0.0:
            self._last_filter_out = planner_speed
            return planner_speed
        out = min(max(planner_speed + self._delta, 0.0), cfg.max_speed)
        if self._cap is not None:
            out = min(out, self._cap)
        self._last_filter_out = out
        return out

    def _brake(self, t: float, dt: float, reason: str, slope: float, conf: float,
               recovering: bool = False) -> Advice:
        cfg = self.config
        self._failsafe = True
        if self._cap is None:
            start = self._last_filter_out if self._last_filter_out is not None \
                else cfg.max_speed
            self._cap = max(start, cfg.safe_speed)
        if not recovering:
            self._good = 0
        before = self._speed
        if self._speed > cfg.safe_speed:
            self._speed = max(cfg.safe_speed, self._speed - cfg.max_decel * dt)
        if self._cap is not None and self._cap > cfg.safe_speed:
            self._cap = max(cfg.safe_speed, self._cap - cfg.max_decel * dt)
        self._slope_motion = MOTION_MAINTAIN
        accel = (self._speed - before) / dt if dt > 0 else 0.0
        self._advice = Advice(t, self._speed, MOTION_BRAKE, accel, False,
                              f'fail-safe: {reason}', slope, conf)
        return self._advice

    def _leave_failsafe(self) -> None:
        self._failsafe = False
        self._good = 0
        if self._cap is not None and self._last_planner is not None \
                and self._last_planner > 0:
            self._delta = min(self._delta, self._cap - self._last_planner)
        self._cap = None
