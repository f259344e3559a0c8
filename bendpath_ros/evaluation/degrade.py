"""What a field camera does to a frame: blur, softness, compression, noise, exposure, roll.

Slope sets (:mod:`.slope_sets`) are rendered or recorded under good conditions; a robot's
camera also gives frames blurred by a bumpy ride, compressed by its driver, noisy at dusk,
too dark or too bright, or more pixels than its optics resolve (``soft``: the frame
upsampled by 2, the only degradation that changes the size), and many robots' cameras are
monochrome (``grey``: the luminance alone, one channel).  ``resave`` (JPEG at
quality 95 once more) is the control: a change of the pixels no one would notice, which
shows how much of a set's figures depends on the exact pixels of its files.
:func:`degraded_frames` makes such copies of a slope set's frames, written as files, so
that every consumer reads them the same way: the scorer
(``bendpath eval-slope --degrade``), the calibration fit
(``python -m bendpath_ros.evaluation.slope_calibration --degrade``) and a baseline
checkout that knows nothing of this module.

Each degradation is deterministic: its noise is seeded by the frame's key, so the same
frame always becomes the same image.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Callable, Sequence
from pathlib import Path

import cv2
import numpy as np

__all__ = ['DEGRADATIONS', 'degrade', 'degraded_frames', 'parse_degradations']


def _motion_blur(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Blur 9 pixels horizontally (a turn or a jolt during the exposure)."""
    kernel = np.zeros((9, 9), np.float32)
    kernel[4, :] = 1.0 / 9.0
    return cv2.filter2D(image, -1, kernel, borderType=cv2.BORDER_REFLECT)


def _noise(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Add Gaussian sensor noise, sigma 12 grey levels."""
    return np.clip(image + rng.normal(0.0, 12.0, image.shape), 0, 255).astype(np.uint8)


def _jpeg_at(image: np.ndarray, quality: int) -> np.ndarray:
    """Encode as JPEG at ``quality`` and decode again."""
    ok, data = cv2.imencode('.jpg', image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    return cv2.imdecode(data, cv2.IMREAD_UNCHANGED)


def _jpeg(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Compress to JPEG at quality 15 (a starved compressed stream)."""
    return _jpeg_at(image, 15)


def _resaved(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Save once more as JPEG at quality 95: a change no one sees (the control of the others).

    A recorder or a driver's compressed stream at high quality moves some pixel values by
    a grey level or a few; the figures of a set move with it as far as they depend on the
    exact pixels the rules were tuned on, so a rule must gain more than this moves.
    """
    return _jpeg_at(image, 95)


def _dark(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Under-expose: 0.35 of the light, plus the noise that comes with it (sigma 4)."""
    return np.clip(image * 0.35 + rng.normal(0.0, 4.0, image.shape), 0, 255).astype(np.uint8)


def _bright(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Over-expose: 1.8 times the light plus 30, clipped."""
    return np.clip(image * 1.8 + 30.0, 0, 255).astype(np.uint8)


def _rolled(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Roll the camera by 6 degrees (counter-clockwise), zoomed so that no corner is empty.

    A robot on uneven ground rolls; the zoom (1.13 at 4:3) also narrows the view, so
    ``zoom`` is the control that separates the two.
    """
    return _rotate_zoom(image, 6.0)


def _zoomed(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Zoom by the factor of ``roll`` without rolling (its control)."""
    return _rotate_zoom(image, 6.0, rotate=False)


def _soft(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Upsample by 2 (bilinear): twice the pixels, no more detail (a soft camera)."""
    h, w = image.shape[:2]
    return cv2.resize(image, (2 * w, 2 * h), interpolation=cv2.INTER_LINEAR)


def _grey(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Keep the luminance alone, one channel (H, W): a monochrome camera."""
    return image if image.ndim == 2 else cv2.cvtColor(image[:, :, :3], cv2.COLOR_BGR2GRAY)


def _rotate_zoom(image: np.ndarray, degrees: float, rotate: bool = True) -> np.ndarray:
    h, w = image.shape[:2]
    a = np.radians(abs(degrees))
    scale = np.cos(a) + max(h / w, w / h) * np.sin(a)      # the rotated frame fills the image
    m = cv2.getRotationMatrix2D(((w - 1) / 2.0, (h - 1) / 2.0), degrees if rotate else 0.0,
                                scale)
    return cv2.warpAffine(image, m, (w, h), flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_REPLICATE)


#: Name -> function ``(uint8 image, rng) -> uint8 image`` of the same shape (``soft``: twice
#: the height and width; ``grey``: one channel).
DEGRADATIONS: dict[str, Callable[[np.ndarray, np.random.Generator], np.ndarray]] = {
    'blur': _motion_blur, 'noise': _noise, 'jpeg': _jpeg, 'dark': _dark, 'bright': _bright,
    'roll': _rolled, 'zoom': _zoomed, 'resave': _resaved, 'soft': _soft, 'grey': _grey,
}


def parse_degradations(text: str) -> tuple[str, ...]:
    """Return the names of a comma-separated list; raise ValueError for an unknown one."""
    names = tuple(n.strip() for n in str(text).split(',') if n.strip())
    unknown = [n for n in names if n not in DEGRADATIONS]
    if unknown or not names:
        raise ValueError(f'unknown degradation {", ".join(unknown) or repr(text)}; known: '
                         f'{", ".join(DEGRADATIONS)}')
    return names


def degrade(image: np.ndarray, name: str, key: str = '') -> np.ndarray:
    """Return ``image`` (grey or BGR uint8) degraded by ``name``, seeded by ``key``."""
    if name not in DEGRADATIONS:
        raise ValueError(f'unknown degradation {name!r}; known: {", ".join(DEGRADATIONS)}')
    img = np.asarray(image)
    if img.dtype != np.uint8:
        raise ValueError(f'degrade needs a uint8 image, got {img.dtype}')
    seed = int.from_bytes(hashlib.sha256(f'{name}/{key}'.encode()).digest()[:8], 'little')
    return DEGRADATIONS[name](img, np.random.default_rng(seed))


def degraded_frames(frames: Sequence, name: str, folder: Path) -> list:
    """Write ``name``-degraded copies of slope-set frames to ``folder`` (PNG, lossless).

    Returns :class:`~.slope_sets.SlopeFrame` copies that read those files: the set name
    gets ``+name``, key, truth and split stay (a held-out split stays held out).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for frame in frames:
        path = folder / f'{frame.set_name.replace("/", "_").replace(":", "_")}_{frame.key}.png'
        image = degrade(frame.load(), name, f'{frame.set_name}/{frame.key}')
        if not cv2.imwrite(str(path), image):
            raise OSError(f'cannot write {path}')
        out.append(dataclasses.replace(frame, set_name=f'{frame.set_name}+{name}',
                                       image_path=str(path), gen_seed=-1))
    return out
