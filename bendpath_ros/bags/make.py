"""Make an image bag from a folder of images, a video file or the synthetic drive.

Every frame becomes one ``sensor_msgs/msg/Image`` (raw, ``bgr8`` / ``mono8`` /
``mono16``) or ``sensor_msgs/msg/CompressedImage`` (JPEG or PNG) message at a fixed rate:
frame ``i`` has header stamp and log time ``start_ns + round(i * 1e9 / rate_hz)``, so the
bag is reproducible bit for bit.  When the source knows the truth (the synthetic drive),
it is written beside the bag (:mod:`bendpath_ros.bags.truth`).
"""

from __future__ import annotations

import shutil
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from bendpath_ros.bags.reader import COMPRESSED_TYPE, IMAGE_TYPE, BagError, typestore
from bendpath_ros.bags.truth import TruthRow, write_truth
from bendpath_ros.bags.writer import BagWriter
from bendpath_ros.messages.image_codec import image_fields

#: File name suffixes read from an images folder (case-insensitive).
IMAGE_SUFFIXES = ('.png', '.jpg', '.jpeg', '.bmp', '.tif', '.tiff', '.ppm', '.pgm')
#: Default first stamp: a fixed instant (2023-11-14T22:13:20Z) so bags are reproducible.
DEFAULT_START_NS = 1_700_000_000 * 1_000_000_000


@dataclass(frozen=True)
class SourceFrame:
    """One frame of a source: the image and, when known, its truth.

    ``image`` is (H, W) grey or (H, W, 3) BGR, uint8 or uint16; ``slope_rad`` / ``motion``
    / ``segment`` are the truth (None / '' when unknown); ``name`` identifies the frame in
    messages (file name, video frame number).
    """

    image: np.ndarray
    name: str = ''
    slope_rad: float | None = None
    motion: str | None = None
    segment: str = ''
    known: bool = False


@dataclass(frozen=True)
class MakeSummary:
    """What :func:`make_bag` wrote."""

    bag: Path
    topic: str
    msgtype: str
    frames: int
    rate_hz: float
    size: tuple[int, int]
    truth: Path | None


def frames_from_folder(folder: str | Path) -> Iterator[SourceFrame]:
    """Yield the images of ``folder`` in file-name order.

    Raises
    ------
    BagError
        No image file in the folder, or a file OpenCV cannot read (named).
    """
    folder = Path(folder)
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise BagError(f'{folder}: no image files ({", ".join(IMAGE_SUFFIXES)})')
    for path in files:
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is None:
            raise BagError(f'{path}: cannot read image')
        yield SourceFrame(_normalise(image, path), path.name)


def video_rate(path: str | Path) -> float | None:
    """Frame rate a video file declares, or None when it declares none."""
    capture = cv2.VideoCapture(str(path))
    try:
        fps = capture.get(cv2.CAP_PROP_FPS) if capture.isOpened() else 0.0
    finally:
        capture.release()
    return float(fps) if fps and np.isfinite(fps) and fps > 0 else None


def frames_from_video(path: str | Path) -> Iterator[SourceFrame]:
    """Yield the frames of a video file (``cv2.VideoCapture``), BGR uint8.

    Raises
    ------
    BagError
        The file cannot be opened as a video.
    """
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise BagError(f'{path}: cannot open as a video')
    try:
        index = 0
        while True:
            ok, image = capture.read()
            if not ok:
                break
            yield SourceFrame(_normalise(image, path), f'{Path(path).name}#{index}')
            index += 1
    finally:
        capture.release()
    if index == 0:
        raise BagError(f'{path}: video has no readable frame')


def _render(spec):
    from bendpath_ros.core.synthetic import render_scene
    scene = render_scene(spec)
    return scene.image, float(scene.slope_rad), scene.spec.name


def frames_from_synthetic(frames: int = 120, width: int = 640, height: int = 480,
                          seed: int = 0, slope_deg: float = 8.0,
                          workers: int = 1) -> Iterator[SourceFrame]:
    """Yield the synthetic drive of :func:`bendpath_ros.core.synthetic.sequence_specs`.

    The drive goes flat, up, flat, down, bend left, bend right
    (:data:`~bendpath_ros.core.synthetic.SEQUENCE_PHASES`).  Every frame carries its exact
    true slope G and the Table 3 motion of that slope; the motion uses the advisor's
    default dead band ``AdvisorConfig.slope_enter_rad`` without hysteresis (the truth has
    no history), so the truth and the advice are judged by the same threshold.
    ``workers`` > 1 renders frames in that many processes (same frames, same order).
    """
    from bendpath_ros.core.advisor import AdvisorConfig, table3_motion
    from bendpath_ros.core.synthetic import SceneSpec, sequence_specs

    band = AdvisorConfig().slope_enter_rad
    specs = sequence_specs(frames, seed=seed, slope_deg=slope_deg,
                           base=SceneSpec(width=width, height=height, seed=seed))
    if workers > 1:
        import multiprocessing
        with multiprocessing.get_context('spawn').Pool(workers) as pool:
            rendered = list(pool.imap(_render, specs, chunksize=4))
    else:
        rendered = map(_render, specs)
    for index, (image, slope, phase) in enumerate(rendered):
        yield SourceFrame(image, f'synthetic#{index}', slope,
                          table3_motion(slope, 'maintain', band, band), phase, known=True)


def _normalise(image: np.ndarray, source) -> np.ndarray:
    """Grey / BGR / BGRA uint8 or uint16 -> grey or BGR the bag can carry."""
    if image.dtype not in (np.uint8, np.uint16):
        raise BagError(f'{source}: unsupported pixel type {image.dtype}')
    if image.ndim == 3 and image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    if image.ndim == 3 and image.dtype == np.uint16:
        image = (image >> 8).astype(np.uint8)  # no 16-bit colour encoding in the codec
    return image


def stamp_ns(index: int, rate_hz: float, start_ns: int = DEFAULT_START_NS) -> int:
    """Stamp of frame ``index`` at ``rate_hz`` from ``start_ns`` (nanoseconds)."""
    return int(start_ns) + int(round(index * 1e9 / rate_hz))


def image_message(image: np.ndarray, stamp: int, frame_id: str, compressed: str | None):
    """Build a ``rosbags`` Image (``compressed`` None) or CompressedImage message.

    ``compressed`` is ``'jpeg'`` or ``'png'``; ``format`` follows image_transport's
    convention (``'bgr8; jpeg compressed bgr8'``) so ROS tools recognise it.
    """
    store = typestore()
    header = store.types['std_msgs/msg/Header'](
        stamp=store.types['builtin_interfaces/msg/Time'](
            sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000),
        frame_id=frame_id)
    if compressed is None:
        fields = image_fields(image)
        fields['data'] = np.frombuffer(fields['data'], np.uint8)
        return store.types[IMAGE_TYPE](header=header, **fields)
    if compressed not in ('jpeg', 'png'):
        raise BagError(f'unknown compression {compressed!r}; choose jpeg or png')
    ok, payload = cv2.imencode('.jpg' if compressed == 'jpeg' else '.png', image)
    if not ok:
        raise BagError(f'cannot encode a {image.dtype} {image.shape} image as {compressed}')
    encoding = 'mono8' if image.ndim == 2 and image.dtype == np.uint8 else \
        'mono16' if image.ndim == 2 else 'bgr8'
    return store.types[COMPRESSED_TYPE](
        header=header, format=f'{encoding}; {compressed} compressed {encoding}',
        data=payload.reshape(-1))


def make_bag(frames: Iterable[SourceFrame], out: str | Path, rate_hz: float = 10.0,
             topic: str = '/image', frame_id: str = 'camera_optical_frame',
             compressed: str | None = None, storage: str = 'mcap',
             start_ns: int = DEFAULT_START_NS, max_frames: int | None = None,
             overwrite: bool = False) -> MakeSummary:
    """Write ``frames`` as an image bag at ``out``; write the truth beside it when known.

    Parameters
    ----------
    frames : iterable of SourceFrame
    out : path
        Bag directory to create.
    rate_hz : float
        Frame rate of the stamps (> 0).
    topic, frame_id : str
        Image topic and ``header.frame_id`` (REP 103 camera optical frame by default).
    compressed : {None, 'jpeg', 'png'}
        None writes sensor_msgs/Image; otherwise CompressedImage.
    storage : {'mcap', 'sqlite3'}
    start_ns : int
        Stamp of the first frame.
    max_frames : int, optional
        Stop after this many frames.
    overwrite : bool
        Replace an existing bag at ``out``.

    Raises
    ------
    ValueError
        ``rate_hz`` not a positive finite number.
    BagError
        From the source or the writer; a bag that got no frame is removed.
    """
    if not (np.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f'rate must be a positive number of Hz, got {rate_hz}')
    out = Path(out)
    msgtype = IMAGE_TYPE if compressed is None else COMPRESSED_TYPE
    truth: list[TruthRow] = []
    count, size, known = 0, (0, 0), False
    with BagWriter(out, storage=storage, overwrite=overwrite) as writer:
        for frame in frames:
            if max_frames is not None and count >= max_frames:
                break
            stamp = stamp_ns(count, rate_hz, start_ns)
            writer.write_rosbags(topic, stamp, image_message(frame.image, stamp, frame_id,
                                                             compressed))
            truth.append(TruthRow(count, stamp, frame.slope_rad, frame.motion,
                                  frame.segment))
            known = known or frame.known
            size = (int(frame.image.shape[1]), int(frame.image.shape[0]))
            count += 1
    if count == 0:
        shutil.rmtree(out, ignore_errors=True)
        raise BagError(f'{out}: the source gave no frame')
    truth_file = write_truth(out, truth) if known else None
    return MakeSummary(out, topic, msgtype, count, float(rate_hz), size, truth_file)
