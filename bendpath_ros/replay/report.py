"""Per-frame join of a replay with its truth; statistics, contact sheet and slope plot.

A frame is keyed by its image header stamp everywhere: the player's publication time, the
``perceive`` outputs (header copied), ``cmd_vel_advice`` (TwistStamped, header stamp =
the slope's = the image's) and the truth CSV.  ``bendpath/motion`` (std_msgs/String) has
no header; the ``advise`` node publishes one motion and then one ``cmd_vel_advice`` per
event, both reliable, so the k-th motion belongs to the k-th advice.

"Clear" frames, on which the chosen motion is judged against the truth: the true slope is
exactly 0 (flat) or at least ``clear_rad`` in magnitude, and the true motion has not
changed during the last ``settle_s`` seconds (the session smooths the slope, time
constant ``SessionConfig.smoothing_tau``, and the advisor has a hysteresis: the advice may
lag a change of the truth for a moment; that lag is shown in the plot, not counted as an
error).

Images are drawn with OpenCV only (no matplotlib in the package).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import cv2
import numpy as np

from bendpath_ros.core.types import MOTION_ACCELERATE, MOTION_BRAKE, MOTION_MAINTAIN

#: BGR colour of each motion (plots, strips).
MOTION_COLOURS = {MOTION_ACCELERATE: (80, 170, 60), MOTION_MAINTAIN: (150, 150, 150),
                  MOTION_BRAKE: (60, 60, 210), None: (235, 235, 235)}


@dataclass
class FrameRecord:
    """Everything known about one input frame after a run (NaN / None = not available)."""

    index: int
    stamp_ns: int
    true_slope: float = math.nan
    true_motion: str | None = None
    segment: str = ''
    processed: bool = False
    slope: float = math.nan
    confidence: float = math.nan
    raw_slope: float = math.nan
    motion: str | None = None
    speed: float = math.nan
    latency_ms: float = math.nan
    clear: bool = False


@dataclass
class Summary:
    """Statistics of a run (see :func:`summarize`)."""

    frames_in: int
    processed: int
    dropped: int
    latency_ms: list[float] = field(default_factory=list)
    confusion: Counter = field(default_factory=Counter)
    clear_frames: int = 0
    clear_agree: int = 0
    slope_mae_deg: float = math.nan

    @property
    def latency_median(self) -> float:
        """Median latency image -> cmd_vel_advice, ms."""
        return float(np.median(self.latency_ms)) if self.latency_ms else math.nan

    @property
    def latency_p95(self) -> float:
        """95th percentile latency image -> cmd_vel_advice, ms."""
        return float(np.percentile(self.latency_ms, 95)) if self.latency_ms else math.nan


def frame_records(bag_path, truth: dict | None) -> list[FrameRecord]:
    """One record per image message of the bag, with its truth when known."""
    from bendpath_ros.bags.reader import ImageBag, cdr_header_stamp_ns
    records = []
    for message in ImageBag(bag_path):
        stamp = cdr_header_stamp_ns(message.rawdata)
        record = FrameRecord(message.index, stamp)
        row = (truth or {}).get(stamp)
        if row is not None:
            record.true_slope = math.nan if row.slope_rad is None else row.slope_rad
            record.true_motion, record.segment = row.motion, row.segment
        records.append(record)
    return records


def mark_clear(records: list[FrameRecord], clear_rad: float, settle_s: float) -> None:
    """Set ``record.clear`` (module docstring) from the truth."""
    last_change = None
    previous = None
    for record in records:
        if record.true_motion != previous:
            last_change, previous = record.stamp_ns, record.true_motion
        settled = last_change is not None and \
            (record.stamp_ns - last_change) * 1e-9 >= settle_s
        slope = record.true_slope
        record.clear = bool(record.true_motion and math.isfinite(slope) and settled
                            and (slope == 0.0 or abs(slope) >= clear_rad))


def join_live(records: list[FrameRecord], run) -> dict:
    """Fill ``records`` from a :class:`~bendpath_ros.replay.live.LiveRun`; return extras.

    Returns ``{'overlays': {stamp: bgr image}, 'masks': {stamp: (H, W) uint8},
    'headers': {topic: [(stamp, frame_id)]}}`` for checks and pictures.
    """
    from rclpy.serialization import deserialize_message

    from bendpath_ros.replay.player import message_class
    by_stamp = {r.stamp_ns: r for r in records}
    overlays: dict = {}
    masks: dict = {}
    headers: dict = {}
    advice: list = []
    motions: list = []
    for received in run.received:
        msg = deserialize_message(received.rawdata, message_class(received.msgtype))
        topic = received.topic.rsplit('bendpath/', 1)[-1].lstrip('/')
        if hasattr(msg, 'header'):
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            headers.setdefault(topic, []).append((stamp, msg.header.frame_id))
        else:
            stamp = None
        if topic == 'motion':
            motions.append((received.recv_ns, msg.data))
        elif topic == 'cmd_vel_advice':
            advice.append((stamp, received.recv_ns, msg))
        elif stamp in by_stamp:
            record = by_stamp[stamp]
            if topic == 'slope':
                record.processed = True
                record.slope, record.confidence, record.raw_slope = \
                    msg.vector.x, msg.vector.y, msg.vector.z
            elif topic == 'overlay':
                overlays[stamp] = np.frombuffer(msg.data, np.uint8).reshape(
                    msg.height, msg.step)[:, :msg.width * 3].reshape(msg.height, msg.width, 3)
            elif topic == 'mask':
                masks[stamp] = np.frombuffer(msg.data, np.uint8).reshape(
                    msg.height, msg.step)[:, :msg.width]
    paired = _pair_motions(motions, [recv_ns for _, recv_ns, _ in advice])
    for k, (stamp, recv_ns, msg) in enumerate(advice):
        record = by_stamp.get(stamp)
        if record is None:
            continue  # a timer advice (fail-safe tick), not a frame's
        twist = msg.twist if hasattr(msg, 'twist') else msg
        record.speed = twist.linear.x
        record.motion = paired[k]
        published = run.publish_ns.get(stamp)
        if published is not None:
            record.latency_ms = (recv_ns - published) * 1e-6
    return {'overlays': overlays, 'masks': masks, 'headers': headers}


def _pair_motions(motions: list[tuple[int, str]], advice_ns: list[int],
                  window_ns: int = 50_000_000) -> list[str | None]:
    """Return the motion of each advice: the k-th motion when the counts agree.

    advise publishes one motion and then one advice per event, so the k-th of each belong
    together.  Where the recording lost one of them (the counts differ), each advice takes
    the motion received nearest to it, within ``window_ns``, each motion at most once, so
    that one lost message does not shift every later pairing.
    """
    if len(motions) == len(advice_ns):
        return [m for _, m in motions]
    times = np.array([t for t, _ in motions], dtype=np.int64)
    out: list[str | None] = []
    for t in advice_ns:
        gap = np.abs(times - t)
        k = int(np.argmin(gap)) if gap.size else -1
        if k < 0 or gap[k] > window_ns:
            out.append(None)
            continue
        times[k] = np.iinfo(np.int64).max // 2        # each motion pairs at most once
        out.append(motions[k][1])
    return out


def join_offline(records: list[FrameRecord], csv_path) -> None:
    """Fill ``records`` from the per-frame CSV of ``bag process``."""
    import csv
    by_stamp = {r.stamp_ns: r for r in records}
    with open(csv_path, newline='') as stream:
        for row in csv.DictReader(stream):
            record = by_stamp.get(int(row['stamp_ns'])) if row['stamp_ns'] else None
            if record is None or row.get('error'):
                continue
            record.processed = True
            record.slope = float(row['slope_rad']) if row['slope_rad'] else math.nan
            record.confidence = float(row['confidence'])
            record.raw_slope = float(row['raw_slope_rad']) if row['raw_slope_rad'] \
                else math.nan
            record.motion = row['motion'] or None
            record.speed = float(row['advised_speed'])


def write_records_csv(records: list[FrameRecord], path) -> None:
    """Write one CSV row per frame with every field of :class:`FrameRecord`."""
    import csv
    from dataclasses import asdict, fields
    names = [f.name for f in fields(FrameRecord)]
    with open(path, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(names)
        for record in records:
            values = asdict(record)
            writer.writerow(['' if isinstance(values[n], float) and math.isnan(values[n])
                             else values[n] if values[n] is not None else '' for n in names])


def summarize(records: list[FrameRecord], published: int | None = None) -> Summary:
    """Return the counts, latency, motion confusion (true -> chosen) and slope error."""
    processed = sum(r.processed for r in records)
    frames_in = len(records) if published is None else published
    summary = Summary(frames_in, processed, frames_in - processed)
    summary.latency_ms = [r.latency_ms for r in records if math.isfinite(r.latency_ms)]
    errors = []
    for r in records:
        if r.processed and r.true_motion:
            summary.confusion[(r.true_motion, r.motion)] += 1
        if r.processed and r.clear:
            summary.clear_frames += 1
            summary.clear_agree += r.motion == r.true_motion
        if r.processed and math.isfinite(r.slope) and math.isfinite(r.true_slope):
            errors.append(abs(r.slope - r.true_slope))
    summary.slope_mae_deg = math.degrees(float(np.mean(errors))) if errors else math.nan
    return summary


def _fmt_ms(value: float) -> str:
    return f'{value:.1f} ms' if math.isfinite(value) else 'n/a (no stamped advice)'


def format_summary(summary: Summary, title: str, counters: dict | None = None) -> str:
    """Return the terminal report of a run.

    ``counters`` are perceive's own diagnostics counters (``frames_received`` ...): with
    them "processed" and "dropped" are the node's numbers, and frames whose outputs did
    not reach the recorder are reported separately.
    """
    counters = counters or {}
    if 'frames_processed' in counters and 'frames_received' in counters:
        node_processed = counters['frames_processed']
        lost = summary.frames_in - counters['frames_received']
        lines = [title,
                 f'  frames in {summary.frames_in}, processed {node_processed}, dropped '
                 f'{summary.frames_in - node_processed} (stale, skipped by perceive: '
                 f'{counters.get("frames_dropped", 0)}; lost before perceive: {lost}; '
                 f'malformed: {counters.get("frames_malformed", 0)})']
        if summary.processed != node_processed:
            lines.append(f'  outputs recorded for {summary.processed} of the '
                         f'{node_processed} processed frames')
    else:
        lines = [title,
                 f'  frames in {summary.frames_in}, processed {summary.processed}, '
                 f'dropped {summary.dropped}']
    if summary.latency_ms:
        lines.append(f'  latency image -> cmd_vel_advice: median '
                     f'{_fmt_ms(summary.latency_median)}, p95 {_fmt_ms(summary.latency_p95)}'
                     f' ({len(summary.latency_ms)} frames)')
    if summary.confusion:
        motions = (MOTION_ACCELERATE, MOTION_MAINTAIN, MOTION_BRAKE)
        lines.append('  motions chosen (columns) against the truth (rows):')
        lines.append('    ' + ' ' * 11 + ''.join(f'{m:>11}' for m in motions)
                     + f'{"none":>8}')
        for truth in motions:
            cells = ''.join(f'{summary.confusion[(truth, m)]:>11}' for m in motions)
            lines.append(f'    {truth:>11}{cells}{summary.confusion[(truth, None)]:>8}')
        if summary.clear_frames:
            share = 100.0 * summary.clear_agree / summary.clear_frames
            lines.append(f'  on frames where the slope is clear: {summary.clear_agree}/'
                         f'{summary.clear_frames} agree ({share:.0f}%)')
        if math.isfinite(summary.slope_mae_deg):
            lines.append(f'  slope error |G - G_true|: mean {summary.slope_mae_deg:.2f} deg')
    return '\n'.join(lines)


# -- pictures ------------------------------------------------------------------------------
def _text(image, text, org, scale=0.45, colour=(20, 20, 20), thickness=1) -> None:
    cv2.putText(image, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, thickness,
                cv2.LINE_AA)


def contact_sheet(tiles: list[tuple[np.ndarray, list[str]]], columns: int = 4,
                  tile_width: int = 320) -> np.ndarray:
    """Tile images with caption lines under each; return a BGR image.

    Parameters
    ----------
    tiles : list of ((H, W, 3) uint8, list of str)
    columns : int
    tile_width : int
        Each image is resized to this width (aspect kept).
    """
    if not tiles:
        raise ValueError('contact sheet needs at least one image')
    first = tiles[0][0]
    tile_height = int(round(first.shape[0] * tile_width / first.shape[1]))
    caption = 18 * max(len(lines) for _, lines in tiles) + 6
    rows = math.ceil(len(tiles) / columns)
    sheet = np.full((rows * (tile_height + caption), columns * tile_width, 3), 255, np.uint8)
    for k, (image, lines) in enumerate(tiles):
        r, c = divmod(k, columns)
        y, x = r * (tile_height + caption), c * tile_width
        if image.ndim == 2:
            image = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
        sheet[y:y + tile_height, x:x + tile_width] = cv2.resize(
            image, (tile_width, tile_height), interpolation=cv2.INTER_AREA)
        for i, line in enumerate(lines):
            _text(sheet, line, (x + 6, y + tile_height + 16 + 18 * i))
        cv2.rectangle(sheet, (x, y), (x + tile_width - 1, y + tile_height + caption - 1),
                      (200, 200, 200), 1)
    return sheet


def slope_plot(records: list[FrameRecord], enter_rad: float, exit_rad: float,
               title: str = '', width: int = 1200, height: int = 560) -> np.ndarray:
    """Estimated vs true slope over time with Table 3 motion bands; return BGR image.

    The plot area has three horizontal bands: accelerate (G > ``enter_rad``), maintain
    (|G| <= ``enter_rad``, the hysteresis edge ``exit_rad`` dashed) and brake.  Below it
    two strips show, per frame, the true motion and the motion the advisor chose.
    """
    if not records:
        raise ValueError('slope plot needs at least one frame')
    left, right, top, strip = 70, 20, 52, 22
    bottom = 2 * strip + 60
    plot_h = height - top - bottom
    plot_w = width - left - right
    image = np.full((height, width, 3), 255, np.uint8)
    t0 = records[0].stamp_ns
    times = np.array([(r.stamp_ns - t0) * 1e-9 for r in records])
    t_max = max(float(times[-1]), 1e-6)
    values = [v for r in records for v in (r.true_slope, r.slope) if math.isfinite(v)]
    limit = max([abs(v) for v in values] + [2.0 * enter_rad])
    g_max = math.radians(math.ceil(math.degrees(limit * 1.15)))

    def px(t: float) -> int:
        return int(round(left + t / t_max * plot_w))

    def py(g: float) -> int:
        return int(round(top + (g_max - g) / (2 * g_max) * plot_h))

    bands = ((g_max, enter_rad, (225, 245, 220), MOTION_ACCELERATE),
             (enter_rad, -enter_rad, (240, 240, 240), MOTION_MAINTAIN),
             (-enter_rad, -g_max, (225, 225, 250), MOTION_BRAKE))
    for hi, lo, colour, name in bands:
        cv2.rectangle(image, (left, py(hi)), (left + plot_w, py(lo)), colour, -1)
        _text(image, name, (left + 6, py(hi) + 16), 0.45, (90, 90, 90))
    for g in (exit_rad, -exit_rad):
        for x in range(left, left + plot_w, 12):
            cv2.line(image, (x, py(g)), (min(x + 6, left + plot_w), py(g)), (170, 170, 170))
    step = max(1, int(round(math.degrees(g_max) / 4)))
    for deg in range(-int(math.degrees(g_max)), int(math.degrees(g_max)) + 1, step):
        y = py(math.radians(deg))
        cv2.line(image, (left - 4, y), (left, y), (0, 0, 0))
        _text(image, f'{deg:+d}', (left - 40, y + 5))
    _text(image, 'G (deg)', (4, top - 22))
    t_step = max(1, int(round(t_max / 10)))
    for t in range(0, int(t_max) + 1, t_step):
        x = px(t)
        cv2.line(image, (x, top + plot_h), (x, top + plot_h + 4), (0, 0, 0))
        _text(image, f'{t}', (x - 5, height - 8))
    _text(image, 'time (s)', (width - 90, height - 8))
    cv2.rectangle(image, (left, top), (left + plot_w, top + plot_h), (0, 0, 0), 1)

    def polyline(vals, colour, thickness):
        run: list = []
        for t, v in zip(times, vals, strict=True):
            if math.isfinite(v):
                run.append((px(t), py(max(-g_max, min(g_max, v)))))
            elif run:
                cv2.polylines(image, [np.array(run, np.int32)], False, colour, thickness,
                              cv2.LINE_AA)
                run = []
        if run:
            cv2.polylines(image, [np.array(run, np.int32)], False, colour, thickness,
                          cv2.LINE_AA)

    polyline([r.true_slope for r in records], (0, 0, 0), 2)
    polyline([r.slope for r in records], (200, 90, 20), 2)
    for t, r in zip(times, records, strict=True):
        if r.processed and math.isfinite(r.slope):
            cv2.circle(image, (px(t), py(max(-g_max, min(g_max, r.slope)))), 2,
                       (200, 90, 20), -1, cv2.LINE_AA)
    ys = top + plot_h + 8
    for row, (label, attr) in enumerate((('truth', 'true_motion'), ('advice', 'motion'))):
        y = ys + row * (strip + 4)
        edges = np.concatenate([[0.0], (times[1:] + times[:-1]) / 2, [t_max]])
        for k, r in enumerate(records):
            name = getattr(r, attr) if (attr == 'true_motion' or r.processed) else None
            cv2.rectangle(image, (px(edges[k]), y), (px(edges[k + 1]), y + strip),
                          MOTION_COLOURS.get(name, MOTION_COLOURS[None]), -1)
        _text(image, label, (6, y + 16))
    legend = ((0, 0, 0), 'true slope'), ((200, 90, 20), 'estimated slope (bendpath/slope)')
    x = left
    for colour, text in legend:
        cv2.line(image, (x, 38), (x + 30, 38), colour, 2)
        _text(image, text, (x + 36, 43))
        x += 320
    if title:
        _text(image, title, (left, 18), 0.5)
    return image
