"""Readers of ground-truth data sets (and the writer of the generator's layout).

Layouts (``open_dataset`` detects them; each frame is one sub-directory ``<root>/<id>/``):

``ycor``
    Yamaha-CMU Off-Road (``shared/data/README.md``): ``rgb.jpg`` and ``labels.png`` (palette
    PNG, value = class 0..8).  Path = labels {1 smooth trail, 3 rough trail} (the same
    pixels as ``trail_mask.png``); the *strict* variant is label 1 only (label 3 then counts
    as not path).  Label 0 (void / ego-vehicle hood) is ignored in both.  No side truth.
``trail_mask``
    ``rgb.jpg`` (or ``image.png`` / ``image.jpg``) and ``trail_mask.png`` (255 = path),
    nothing ignored; used when a data set has only the binary mask.
``synth``
    What ``bendpath synth`` writes (:func:`write_synthetic_frame`): ``synth.json`` at the
    root (generator, seed, frame ids), and per frame ``image.png`` (BGR), ``labels.png``
    (8-bit grey, the label ids of ``design.md``), ``side_surface.png`` (8-bit grey, 3 / 4
    on the fence surfaces, see-through parts included) and ``truth.json`` (true slope,
    vanishing points, camera, the scene spec).  Path = {1, 2}, side = {3, 4} (material),
    side surface from ``side_surface.png``; nothing ignored; the strict variant is the same
    as the normal one.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

__all__ = ['Truth', 'Frame', 'Dataset', 'open_dataset', 'read_label_png',
           'write_synthetic_frame', 'write_synthetic_manifest', 'LAYOUTS']

LAYOUTS = ('ycor', 'trail_mask', 'synth')
_IMAGE_NAMES = ('rgb.jpg', 'rgb.png', 'image.png', 'image.jpg')


@dataclass(frozen=True)
class Truth:
    """Ground truth of one frame, at the truth's own resolution.

    Attributes
    ----------
    path : (H, W) bool
    path_strict : (H, W) bool or None
        The strict path variant where the data set defines one.
    side : (H, W) bool or None
        Side structures (labels 3, 4) where the data set has them.
    side_surface : (H, W) bool or None
        The fence surfaces, see-through parts included (generated data).
    ignore : (H, W) bool or None
        Pixels not scored.
    slope_rad : float or None
        True gradient ahead (generated data only).
    """

    path: np.ndarray
    path_strict: np.ndarray | None = None
    side: np.ndarray | None = None
    ignore: np.ndarray | None = None
    slope_rad: float | None = None
    side_surface: np.ndarray | None = None

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` of the truth."""
        return self.path.shape

    def path_variant(self, strict: bool) -> np.ndarray:
        """Return the path mask of the normal or strict variant."""
        if strict and self.path_strict is not None:
            return self.path_strict
        return self.path


@dataclass(frozen=True)
class Frame:
    """One frame of a data set: where its image and truth are; loads on demand."""

    id: str
    layout: str
    image_path: Path
    truth_path: Path

    def load_image(self) -> np.ndarray:
        """Read the image as ``(H, W, 3)`` uint8 BGR (``ValueError`` naming the file)."""
        img = cv2.imread(str(self.image_path), cv2.IMREAD_COLOR)
        if img is None:
            raise ValueError(f'{self.image_path}: cannot be read as an image')
        return img

    def load_truth(self) -> Truth:
        """Read the ground truth of the frame according to its layout."""
        if self.layout == 'ycor':
            labels = read_label_png(self.truth_path)
            return Truth(path=(labels == 1) | (labels == 3), path_strict=labels == 1,
                         ignore=labels == 0)
        if self.layout == 'trail_mask':
            m = cv2.imread(str(self.truth_path), cv2.IMREAD_GRAYSCALE)
            if m is None:
                raise ValueError(f'{self.truth_path}: cannot be read as a mask')
            return Truth(path=m > 127)
        labels = read_label_png(self.truth_path)
        meta_path = self.truth_path.with_name('truth.json')
        slope = None
        if meta_path.is_file():
            slope = json.loads(meta_path.read_text()).get('slope_rad')
        surface_path = self.truth_path.with_name('side_surface.png')
        surface = None
        if surface_path.is_file():
            surface = read_label_png(surface_path) > 0
        return Truth(path=(labels == 1) | (labels == 2), side=(labels == 3) | (labels == 4),
                     side_surface=surface, slope_rad=None if slope is None else float(slope))


@dataclass(frozen=True)
class Dataset:
    """A data set: its layout, frames (sorted by id) and which truths it has."""

    root: Path
    layout: str
    frames: tuple[Frame, ...]

    @property
    def has_strict(self) -> bool:
        """Whether a strict path variant differs from the normal one."""
        return self.layout == 'ycor'

    @property
    def has_side(self) -> bool:
        """Whether side-structure truth exists."""
        return self.layout == 'synth'

    @property
    def has_side_surface(self) -> bool:
        """Whether fence-surface truth exists (generated data)."""
        return self.layout == 'synth' and bool(self.frames) and \
            (self.frames[0].truth_path.parent / 'side_surface.png').is_file()

    @property
    def has_slope(self) -> bool:
        """Whether per-frame true slopes exist."""
        return self.layout == 'synth'


def _palette(data: bytes) -> np.ndarray | None:
    """RGB palette ``(K, 3)`` of a PNG byte string, None when it has none."""
    if data[:8] != b'\x89PNG\r\n\x1a\n':
        return None
    i = 8
    while i + 8 <= len(data):
        n, = struct.unpack('>I', data[i:i + 4])
        kind = data[i + 4:i + 8]
        if kind == b'PLTE':
            return np.frombuffer(data[i + 8:i + 8 + n], np.uint8).reshape(-1, 3)
        if kind == b'IDAT':
            return None
        i += 12 + n
    return None


def read_label_png(path: Path | str) -> np.ndarray:
    """Read a label PNG as ``(H, W)`` uint8 class ids (grey or palette PNG).

    OpenCV expands palette PNGs to colours; the palette (PLTE chunk) is read here and every
    colour mapped back to its index (the first index of a repeated colour).

    Raises
    ------
    ValueError
        When the file cannot be decoded, or has a colour that is not in its palette.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ValueError(f'{path}: cannot be read ({exc})') from exc
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ValueError(f'{path}: cannot be decoded as PNG')
    if img.ndim == 2:
        return img.astype(np.uint8)
    pal = _palette(data)
    if pal is None:
        raise ValueError(f'{path}: colour label image without a palette')
    keys = (pal[:, 0].astype(np.int64) << 16) | (pal[:, 1].astype(np.int64) << 8) | pal[:, 2]
    uniq, first = np.unique(keys, return_index=True)
    bgr = img[..., :3].astype(np.int64)
    k = (bgr[..., 2] << 16) | (bgr[..., 1] << 8) | bgr[..., 0]
    pos = np.clip(np.searchsorted(uniq, k), 0, uniq.size - 1)
    if not np.array_equal(uniq[pos], k):
        raise ValueError(f'{path}: pixel colours outside the palette')
    return first[pos].astype(np.uint8)


def _first(folder: Path, names) -> Path | None:
    for n in names:
        p = folder / n
        if p.is_file():
            return p
    return None


def _frame_of(folder: Path, layout: str | None) -> Frame | None:
    image = _first(folder, _IMAGE_NAMES)
    if image is None:
        return None
    labels, trail = folder / 'labels.png', folder / 'trail_mask.png'
    synth = (folder / 'truth.json').is_file() and labels.is_file()
    if layout in (None, 'synth') and synth:
        return Frame(folder.name, 'synth', image, labels)
    if layout in (None, 'ycor') and labels.is_file() and not synth:
        return Frame(folder.name, 'ycor', image, labels)
    if layout in (None, 'trail_mask') and trail.is_file():
        return Frame(folder.name, 'trail_mask', image, trail)
    return None


def open_dataset(root: Path | str, layout: str = 'auto', limit: int | None = None
                 ) -> Dataset:
    """Find the frames of a data set directory.

    Parameters
    ----------
    root : path
        The data set directory (one sub-directory per frame).
    layout : ``'auto'`` or one of :data:`LAYOUTS`
        ``'auto'`` uses ``synth`` when ``synth.json`` exists, else the layout of the
        majority of the frames (``ycor`` when ``labels.png`` is there).
    limit : int, optional
        Keep only the first ``limit`` frames (sorted by id).

    Raises
    ------
    ValueError
        When the directory does not exist or holds no frame of the layout.
    """
    root = Path(root)
    if not root.is_dir():
        raise ValueError(f'{root}: not a directory')
    if layout != 'auto' and layout not in LAYOUTS:
        raise ValueError(f'unknown layout {layout!r}; one of {LAYOUTS} or auto')
    want = None if layout == 'auto' else layout
    if want is None and (root / 'synth.json').is_file():
        want = 'synth'
    frames = [f for f in (_frame_of(d, want) for d in sorted(root.iterdir()) if d.is_dir())
              if f is not None]
    if not frames:
        raise ValueError(f'{root}: no frames of layout {layout!r} (expected <id>/rgb.jpg with '
                         'labels.png or trail_mask.png, or a bendpath synth directory)')
    if want is None:
        kinds = [f.layout for f in frames]
        want = max(set(kinds), key=kinds.count)
        frames = [f for f in frames if f.layout == want]
    if limit is not None:
        if limit < 1:
            raise ValueError(f'limit must be >= 1, got {limit}')
        frames = frames[:limit]
    return Dataset(root=root, layout=want, frames=tuple(frames))


def write_synthetic_frame(out_dir: Path | str, frame_id: str, scene) -> Path:
    """Write one generated scene in the ``synth`` layout; return its directory.

    Parameters
    ----------
    out_dir : path
    frame_id : str
        Sub-directory name (e.g. ``f000012``).
    scene : bendpath_ros.core.synthetic.SyntheticScene
    """
    d = Path(out_dir) / frame_id
    d.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(d / 'image.png'), scene.image):
        raise ValueError(f'{d / "image.png"}: cannot be written')
    if not cv2.imwrite(str(d / 'labels.png'), scene.mask):
        raise ValueError(f'{d / "labels.png"}: cannot be written')
    surface = getattr(scene, 'side_surface', None)
    if surface is not None and not cv2.imwrite(str(d / 'side_surface.png'), surface):
        raise ValueError(f'{d / "side_surface.png"}: cannot be written')
    (d / 'truth.json').write_text(json.dumps(scene.truth_dict(), indent=1, sort_keys=True))
    return d


def write_synthetic_manifest(out_dir: Path | str, frame_ids, **info) -> Path:
    """Write ``synth.json`` (generator, frame ids and ``info``) at the data set root."""
    p = Path(out_dir) / 'synth.json'
    p.write_text(json.dumps({'generator': 'bendpath_ros.core.synthetic',
                             'layout': 'synth', 'frames': list(frame_ids), **info},
                            indent=1, sort_keys=True))
    return p
