"""Synthetic plank-path scenes with exact ground truth (for tests, evaluation and the demo).

A pinhole camera looks along a boardwalk of transverse planks (optionally with longitudinal
kerb boards) between two fences (vertical posts plus horizontal rails or sagging ropes), on
grass or soil, with a distant treeline, sky and optionally an overhead leaf canopy.  The
path ahead is a flat section near the
camera followed, from ``slope_start_m`` on, by a section with gradient ``slope_rad``
(positive uphill) and/or a circular bend starting at ``bend_start_m``.  These are the scenes
of the bending-path paper (000, Sec. 1: "ropes, planks and fences"; Table 3 slopes).

Rendering is inverse mapping, fully vectorised: every pixel's ray is intersected
analytically with the two ground planes, the fence planes of the straight section and the
fence cylinders of the bend; the nearest valid hit decides the label and the colour, so the
mask and the image agree pixel for pixel (no anti-aliasing, no blur across labels).

Frames
------
World: X right, Y up, Z forward along the near path, origin on the ground below the camera.
Camera: the paper's frame (x right, y down, z forward), placed at ``(0, camera_height_m, 0)``
and rotated by ``R = Ry(yaw) Rx(pitch) Rz(roll)`` (pitch > 0 looks down, yaw > 0 looks
right, roll > 0 turns the image clockwise).  Pixel ``(row i, column j)`` has its centre at
image coordinates ``(x, y) = (j, i)``; the principal point is the image centre.

Ground truth
------------
``slope_rad`` is the gradient of the surface the robot will drive onto *relative to the
surface it stands on* (the near flat section), i.e. the sign convention of Eq. 33 / Table 3:
positive = up-sloping (accelerate), negative = down-sloping (brake).  It is 0 when the
sloped section starts beyond ``SceneSpec.lookahead_m`` or the scene is flat.

Modelling choices
-----------------
- The ground height depends on the world ``Z`` only (two planes meeting on the line
  ``Z = slope_start_m``), so every intersection stays analytic; on a bend the slope starts
  on that straight line across the ground, not at an arc length.
- Fences are see-through: labels 3 / 4 mark post, rail and rope *material* only, never the
  grass seen between them.
- Label 2 marks the planks "ahead": on the sloped plane and/or on the bend; label 1 the
  near, flat, straight planks.  Plank gaps belong to the path.
- The sign of yaw, roll and the bend are checked by tests on rendered masks.

Cost: about 30-40 ms per 640x480 frame on one core (``bendpath synth`` prints the median);
textures come from a few cached banks shared by all seeds.

Examples
--------
>>> scene = render_scene(SceneSpec(width=160, height=120, focal_px=130.0, slope_rad=0.1))
>>> scene.image.shape, scene.mask.shape, scene.slope_rad
((120, 160, 3), (120, 160), 0.1)
>>> int(scene.mask[110, 80])  # the planks right in front of the camera
1
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, fields, replace

import cv2
import numpy as np

from bendpath_ros.core._config import param
from bendpath_ros.core.types import Label

__all__ = [
    'CameraParams', 'SceneSpec', 'SyntheticScene', 'render_scene', 'random_spec',
    'sequence_specs', 'generate_sequence', 'path_point', 'fence_point', 'ground_height',
    'SEQUENCE_PHASES', 'camera_of',
]

_TEX = 256  # side of the periodic noise textures, texels
_FAR = 1.0e6  # "no hit" ray parameter


@dataclass(frozen=True)
class SceneSpec:
    """The knobs of one synthetic scene (geometry, appearance seed, camera).

    Every field carries ``metadata={'description', 'range'}`` (project convention).  Angles
    in radians, lengths in metres.
    """

    width: int = param(640, 'Image width, pixels.', 16, 8192)
    height: int = param(480, 'Image height, pixels.', 16, 8192)
    focal_px: float = param(520.0, 'Focal length, pixels (square pixels).', 50.0, 20000.0)
    camera_height_m: float = param(1.25, 'Camera height above the near ground.', 0.2, 5.0)
    pitch_rad: float = param(0.10, 'Camera pitch, positive looks down.', -0.6, 0.8)
    roll_rad: float = param(0.0, 'Camera roll, positive turns the image clockwise.', -0.5, 0.5)
    yaw_rad: float = param(0.0, 'Camera yaw relative to the near path, positive right.',
                            -0.5, 0.5)
    path_width_m: float = param(1.6, 'Width of the plank path.', 0.3, 6.0)
    plank_pitch_m: float = param(0.30, 'Distance between plank starts along the path.',
                                  0.05, 2.0)
    plank_gap_m: float = param(0.035, 'Dark gap between consecutive planks.', 0.0, 0.5)
    kerb_width_m: float = param(0.12, 'Longitudinal kerb boards on both edges (0 = none).',
                                 0.0, 1.0)
    plank_end_jitter_m: float = param(0.04, 'Random overhang of plank ends (when no kerb).',
                                       0.0, 0.5)
    fence_offset_m: float = param(0.45, 'Lateral distance of the fences from the path edge.',
                                   0.0, 10.0)
    fence_height_m: float = param(1.0, 'Height of the top rail / rope above the ground.',
                                   0.2, 4.0)
    post_spacing_m: float = param(2.0, 'Distance between fence posts along the fence.',
                                   0.2, 20.0)
    post_width_m: float = param(0.10, 'Width of a fence post.', 0.01, 1.0)
    fence_style: str = param('rails', "'rails' (wooden boards), 'rope' (sagging ropes) or "
                              "'none' (no fences).")
    slope_rad: float = param(0.0, 'Gradient of the section ahead, positive uphill.', -0.4, 0.4)
    slope_start_m: float = param(8.0, 'Forward distance (world Z) where the slope starts.',
                                  0.0, 1000.0)
    bend_curvature: float = param(0.0, 'Curvature of the bend, 1/m, positive bends left.',
                                   -0.5, 0.5)
    bend_start_m: float = param(6.0, 'Forward distance where the bend starts.', 0.0, 1000.0)
    lookahead_m: float = param(40.0, 'A slope starting beyond this distance is not "ahead".',
                                1.0, 1000.0)
    travel_m: float = param(0.0, 'Distance already driven (scrolls planks, posts, texture).',
                             -1e6, 1e6)
    seed: int = param(0, 'Appearance seed: colours, textures, lighting.', 0, 2**31 - 1)
    frame_index: int = param(0, 'Frame number (sensor noise of a sequence).', 0, 2**31 - 1)
    noise_sigma: float = param(3.0, 'Sensor noise standard deviation, grey levels.', 0.0, 50.0)
    shadows: bool = param(True, 'Soft canopy shadows on the ground.')
    canopy_cover: float = param(0.0, 'Fraction of an overhead leaf canopy that is leaves '
                                 '(0 = open sky); canopy is label 5 like the sky.', 0.0, 1.0)
    canopy_height_m: float = param(5.0, 'Height of the canopy above the near ground.', 2.0, 50.0)
    canopy_far_m: float = param(30.0, 'The canopy covers forward distances below this.',
                                 1.0, 1000.0)
    name: str = param('', 'Free-form tag (e.g. the sequence phase).')

    def __post_init__(self):
        for f in fields(self):
            rng = f.metadata.get('range')
            value = getattr(self, f.name)
            if rng is not None and not (rng[0] <= value <= rng[1]):
                raise ValueError(f'SceneSpec.{f.name}={value!r} outside {rng}')
        if self.fence_style not in ('rails', 'rope', 'none'):
            raise ValueError(f'SceneSpec.fence_style={self.fence_style!r} is not one of '
                             "'rails', 'rope', 'none'")
        if self.plank_gap_m >= self.plank_pitch_m:
            raise ValueError('SceneSpec.plank_gap_m must be smaller than plank_pitch_m')


@dataclass(frozen=True)
class CameraParams:
    """Pinhole camera of a synthetic scene (see the module docstring for the frames)."""

    width: int
    height: int
    focal_px: float
    cx: float
    cy: float
    height_m: float
    pitch_rad: float
    roll_rad: float
    yaw_rad: float

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) rotation taking camera "y-up" coordinates ``(x, -y, z)`` to world."""
        return _rotation(self.yaw_rad, self.pitch_rad, self.roll_rad)

    @property
    def K(self) -> np.ndarray:  # noqa: N802 - the usual name of the intrinsic matrix
        """(3, 3) intrinsic matrix."""
        return np.array([[self.focal_px, 0.0, self.cx], [0.0, self.focal_px, self.cy],
                         [0.0, 0.0, 1.0]])

    def world_to_camera(self, points: np.ndarray) -> np.ndarray:
        """World points ``(N, 3)`` to the paper's camera frame (x right, y down, z fwd)."""
        p = (np.asarray(points, float).reshape(-1, 3) - [0.0, self.height_m, 0.0])
        q = p @ self.rotation  # = (R^T p^T)^T
        q[:, 1] *= -1.0
        return q

    def project(self, points: np.ndarray) -> np.ndarray:
        """Project world points ``(N, 3)`` to image points ``(N, 2)`` (nan behind)."""
        q = self.world_to_camera(points)
        with np.errstate(divide='ignore', invalid='ignore'):
            uv = self.focal_px * q[:, :2] / q[:, 2:3] + [self.cx, self.cy]
        uv[q[:, 2] <= 1e-9] = np.nan
        return uv

    def vanishing_point(self, direction: np.ndarray) -> np.ndarray:
        """Homogeneous image point ``(3,)`` of a world direction, unit norm, ``w >= 0``."""
        q = self.world_to_camera(np.asarray(direction, float).reshape(1, 3)
                                 + [0.0, self.height_m, 0.0])[0]
        h = self.K @ q
        h = h / np.linalg.norm(h)
        return -h if h[2] < 0 else h


@dataclass(frozen=True)
class SyntheticScene:
    """One rendered frame and its exact ground truth.

    Attributes
    ----------
    image : (H, W, 3) uint8
        BGR image.
    mask : (H, W) uint8
        Label ids of ``design.md``: 1 planks of the near flat straight section, 2 planks of
        the sloped and/or bending section, 3 left fence, 4 right fence, 5 sky, 0 the rest
        (grass, soil, treeline).
    slope_rad : float
        True gradient of the surface ahead relative to the near one (positive uphill).
    surface_slopes : mapping of str to float
        ``{'near': 0.0, 'ahead': spec.slope_rad}``: gradient of each ground surface
        relative to the near surface (world: the near surface is horizontal).
    focal_px : float
    vp_path : (3,) float
        Homogeneous vanishing point of the near path direction (world ``+Z``).
    vp_ahead : (3,) float
        Vanishing point of the sloped section's direction ``(0, sin G, cos G)``
        (equal to ``vp_path`` when flat).
    camera : CameraParams
    spec : SceneSpec
    side_surface : (H, W) uint8
        The fence *surfaces* (3 left, 4 right): every pixel whose ray crosses a fence between
        the ground and the top rail before anything else, the grass seen through the fence
        included -- the vertical side planes a geometric method estimates.  ``mask`` keeps
        only the material (posts, rails, ropes).
    """

    image: np.ndarray
    mask: np.ndarray
    slope_rad: float
    surface_slopes: Mapping[str, float]
    focal_px: float
    vp_path: np.ndarray
    vp_ahead: np.ndarray
    camera: CameraParams
    spec: SceneSpec
    side_surface: np.ndarray | None = None

    def truth_dict(self) -> dict:
        """JSON-serialisable ground truth (what ``bendpath synth`` writes)."""
        s = self.spec
        return {
            'name': s.name, 'slope_rad': self.slope_rad,
            'surface_slopes': dict(self.surface_slopes), 'focal_px': self.focal_px,
            'principal_point': [self.camera.cx, self.camera.cy],
            'vp_path': self.vp_path.tolist(), 'vp_ahead': self.vp_ahead.tolist(),
            'camera': {'height_m': s.camera_height_m, 'pitch_rad': s.pitch_rad,
                       'roll_rad': s.roll_rad, 'yaw_rad': s.yaw_rad},
            'bend_curvature': s.bend_curvature, 'bend_start_m': s.bend_start_m,
            'slope_start_m': s.slope_start_m,
            'spec': {f.name: getattr(s, f.name) for f in fields(s)},
        }


def _rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    cy_, sy = math.cos(yaw), math.sin(yaw)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cr, sr = math.cos(roll), math.sin(roll)
    ry = np.array([[cy_, 0, sy], [0, 1, 0], [-sy, 0, cy_]])
    rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    # roll > 0 turns the image content clockwise: the camera turns counter-clockwise
    # about its forward axis as seen from behind (checked by test_synth_scene)
    rz = np.array([[cr, -sr, 0], [sr, cr, 0], [0, 0, 1]])
    return ry @ rx @ rz


def camera_of(spec: SceneSpec) -> CameraParams:
    """Return the :class:`CameraParams` of ``spec``."""
    return CameraParams(width=spec.width, height=spec.height, focal_px=spec.focal_px,
                        cx=(spec.width - 1) / 2.0, cy=(spec.height - 1) / 2.0,
                        height_m=spec.camera_height_m, pitch_rad=spec.pitch_rad,
                        roll_rad=spec.roll_rad, yaw_rad=spec.yaw_rad)


# --------------------------------------------------------------------------- geometry


def ground_height(spec: SceneSpec, z: np.ndarray) -> np.ndarray:
    """Ground height ``Y`` at forward distance ``z`` (world): 0, then the slope."""
    z = np.asarray(z)
    if spec.slope_rad == 0.0:
        return np.zeros_like(z, dtype=z.dtype if z.dtype.kind == 'f' else float)
    g = (z - np.float32(spec.slope_start_m)) * np.float32(math.tan(spec.slope_rad))
    return np.maximum(g, 0.0) if spec.slope_rad > 0 else np.minimum(g, 0.0)


def _bend_xz(spec: SceneSpec, s: np.ndarray, d: np.ndarray):
    """Ground ``(X, Z)`` of path coordinates (arc length ``s``, lateral ``d``, right +)."""
    s = np.asarray(s, float)
    d = np.asarray(d, float)
    k = spec.bend_curvature
    if k == 0.0:
        return d + 0.0 * s, s + 0.0 * d
    r0 = 1.0 / abs(k)
    sg = 1.0 if k > 0 else -1.0
    phi = np.clip((s - spec.bend_start_m) / r0, 0.0, None)
    r = r0 + sg * d
    cxn = -sg * r0
    x = np.where(s < spec.bend_start_m, d, cxn + sg * r * np.cos(phi))
    z = np.where(s < spec.bend_start_m, s, spec.bend_start_m + r * np.sin(phi))
    return x, z


def path_point(spec: SceneSpec, s: float | np.ndarray, d: float | np.ndarray = 0.0):
    """World point(s) ``(..., 3)`` on the ground at path arc length ``s``, lateral ``d``."""
    x, z = _bend_xz(spec, s, d)
    return np.stack([x, ground_height(spec, z), z], axis=-1)


def fence_point(spec: SceneSpec, side: str, s, height_m):
    """World point(s) on the ``'left'``/``'right'`` fence at height ``height_m``.

    ``s`` is the arc length measured *along that fence* (posts stand at multiples of
    ``post_spacing_m`` of it, minus ``travel_m``); on the bend it differs from the centre
    line's arc length by the ratio of the radii.
    """
    half = spec.path_width_m / 2.0 + spec.fence_offset_m
    d = -half if side == 'left' else half
    s = np.asarray(s, float)
    k = spec.bend_curvature
    if k != 0.0:
        r0 = 1.0 / abs(k)
        rf = r0 + math.copysign(1.0, k) * d
        s = np.where(s > spec.bend_start_m,
                     spec.bend_start_m + (s - spec.bend_start_m) * r0 / rf, s)
    p = path_point(spec, s, d)
    return p + np.stack([0.0 * p[..., 0], np.asarray(height_m, float) + 0.0 * p[..., 0],
                         0.0 * p[..., 0]], axis=-1)


# --------------------------------------------------------------------------- appearance


def _periodic_noise(rng: np.random.Generator, exponent: float, aniso=(1.0, 1.0),
                    low_cut: float = 1.0) -> np.ndarray:
    """Tileable ``(_TEX, _TEX)`` float32 noise in [0, 1], spectrum ``1/f**exponent``."""
    fy = np.fft.fftfreq(_TEX)[:, None] * _TEX * aniso[0]
    fx = np.fft.rfftfreq(_TEX)[None, :] * _TEX * aniso[1]
    fr = np.sqrt(fx * fx + fy * fy)
    amp = np.where(fr >= low_cut, 1.0 / np.maximum(fr, 1e-6) ** exponent, 0.0)
    spec = amp * np.exp(2j * np.pi * rng.random(amp.shape))
    n = np.fft.irfft2(spec, s=(_TEX, _TEX))
    n = (n - n.min()) / max(np.ptp(n), 1e-12)
    return n.astype(np.float32)


@dataclass(frozen=True)
class _Look:
    grass: np.ndarray
    wood: np.ndarray
    clouds: np.ndarray
    shade: np.ndarray
    tree: np.ndarray
    shade_sorted: np.ndarray
    offset: np.ndarray
    grass_rgb: np.ndarray
    soil_rgb: np.ndarray
    wood_rgb: np.ndarray
    kerb_rgb: np.ndarray
    fence_rgb: np.ndarray
    rope_rgb: np.ndarray
    sky_top: np.ndarray
    sky_hor: np.ndarray
    tree_rgb: np.ndarray
    plank_tint: np.ndarray
    plank_tint_t: np.ndarray
    plank_ext: np.ndarray
    sun: np.ndarray
    ambient: float
    gain: float
    gamma: float
    overcast: float


def _look_f32(**kw) -> _Look:
    kw['plank_tint_t'] = np.ascontiguousarray(kw['plank_tint'].T)
    return _Look(**{k: v.astype(np.float32) if isinstance(v, np.ndarray) else v
                    for k, v in kw.items()})


_TEXTURE_BANKS = 8


@functools.lru_cache(maxsize=_TEXTURE_BANKS)
def _textures(bank: int) -> dict:
    """Draw the five periodic textures of one bank (about 15 ms; cached).

    Seeds share ``seed % _TEXTURE_BANKS`` banks, each seed shifting the ground textures by
    its own offset, so a data set of many seeds does not pay the FFTs per frame.
    """
    rng = np.random.default_rng([bank, 78])
    return dict(grass=_periodic_noise(rng, 1.1, low_cut=2.0),
                wood=_periodic_noise(rng, 1.4, aniso=(1.0, 12.0)),
                clouds=_periodic_noise(rng, 1.6, low_cut=1.0),
                shade=_periodic_noise(rng, 2.0, low_cut=1.0),
                tree=_periodic_noise(rng, 1.5, low_cut=1.0))


def _look_textures(bank: int) -> dict:
    tex = dict(_textures(bank))
    tex['shade_sorted'] = _sorted_texture(bank)
    return tex


@functools.lru_cache(maxsize=_TEXTURE_BANKS)
def _sorted_texture(bank: int) -> np.ndarray:
    """Sorted values of a bank's ``shade`` texture (its quantiles set the canopy cover)."""
    return np.sort(_textures(bank)['shade'].ravel())


@functools.lru_cache(maxsize=16)
def _look(seed: int) -> _Look:
    """Appearance of a seed: textures, colours, lighting (cached, read-only arrays)."""
    rng = np.random.default_rng([seed, 77])
    overcast = float(rng.uniform(0.0, 1.0))
    el = rng.uniform(0.35, 1.2)
    az = rng.uniform(-math.pi, math.pi)
    sun = np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])
    dry = rng.uniform(0, 1)
    grass = np.array([0.22, 0.42, 0.18]) * (1 - dry) + np.array([0.45, 0.42, 0.22]) * dry
    weather = rng.uniform(0, 1)
    wood = np.array([0.55, 0.38, 0.22]) * (1 - weather) + np.array([0.55, 0.52, 0.48]) * weather
    return _look_f32(
        **_look_textures(seed % _TEXTURE_BANKS),
        offset=rng.uniform(0.0, _TEX, 2),
        grass_rgb=grass * rng.uniform(0.8, 1.2, 3),
        soil_rgb=np.array([0.40, 0.32, 0.24]) * rng.uniform(0.8, 1.2, 3),
        wood_rgb=wood * rng.uniform(0.8, 1.2) * rng.uniform(0.95, 1.05, 3),
        kerb_rgb=wood * rng.uniform(0.6, 0.8),
        fence_rgb=wood * rng.uniform(0.6, 1.1) * rng.uniform(0.9, 1.1, 3),
        rope_rgb=np.array([0.75, 0.68, 0.50]) * rng.uniform(0.6, 1.1),
        sky_top=np.array([0.30, 0.50, 0.85]) * (1 - overcast) + 0.75 * overcast,
        sky_hor=np.array([0.70, 0.78, 0.90]) * (1 - overcast) + 0.80 * overcast,
        tree_rgb=np.array([0.12, 0.22, 0.10]) * rng.uniform(0.7, 1.3, 3),
        plank_tint=rng.uniform(0.8, 1.2, (512, 1)) * rng.uniform(0.97, 1.03, (512, 3)),
        plank_ext=rng.uniform(-1.0, 1.0, (512, 2)),
        sun=sun, ambient=float(rng.uniform(0.45, 0.65) + 0.25 * overcast),
        gain=float(rng.uniform(0.75, 1.1)), gamma=float(rng.uniform(0.85, 1.15)),
        overcast=overcast)


def _sample(tex: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Bilinear lookup of a periodic texture at texel coordinates ``u, v`` (1-D, wraps)."""
    n = u.shape[0]
    if n == 0:
        return np.zeros(0, np.float32)
    cols = 1024
    rows = -(-n // cols)
    mu = np.zeros(rows * cols, np.float32)
    mv = np.zeros(rows * cols, np.float32)
    # wrap into [0, _TEX] in float32 (remap's BORDER_WRAP then handles the last texel and
    # an exact _TEX); much faster than np.mod, and keeps remap's fixed-point maps in range
    inv, side = np.float32(1.0 / _TEX), np.float32(_TEX)
    u = np.asarray(u, np.float32)
    v = np.asarray(v, np.float32)
    mu[:n] = u - np.floor(u * inv) * side
    mv[:n] = v - np.floor(v * inv) * side
    out = cv2.remap(tex, mu.reshape(rows, cols), mv.reshape(rows, cols), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_WRAP)
    return out.reshape(-1)[:n]


# --------------------------------------------------------------------------- rendering


_NOISE_SLACK = 1 << 15


@functools.lru_cache(maxsize=4)
def _noise_bank(size: int) -> np.ndarray:
    """Draw (once, cached) standard normal samples ``(size + _NOISE_SLACK,)`` float32."""
    rng = np.random.default_rng([size, 991])
    return rng.standard_normal(size + _NOISE_SLACK, np.float32)


def _noise_field(seed: int, frame_index: int, height: int, width: int) -> np.ndarray:
    """Sensor noise ``(H, W, 3)`` of one frame: a frame-dependent contiguous window.

    Cutting a window at a (seed, frame)-dependent offset out of one cached bank per image
    size keeps every frame deterministic and avoids drawing ~10^6 normals per frame (about
    10 ms).
    """
    size = height * width * 3
    offset = int(np.random.default_rng([seed, frame_index, 17]).integers(0, _NOISE_SLACK))
    return _noise_bank(size)[offset:offset + size].reshape(height, width, 3)


def _atan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``atan2(y, x)`` in [0, 2 pi) for 1-D float arrays (OpenCV, ~10x numpy's speed).

    Accurate to about 2e-4 rad; negative angles come out in (pi, 2 pi).
    """
    if y.size == 0:
        return np.zeros(0, np.float32)
    return cv2.phase(np.ascontiguousarray(x, np.float32),
                     np.ascontiguousarray(y, np.float32)).reshape(-1)


def _fence_hits(spec: SceneSpec, oy: float, dx, dy, dz, t_limit):
    """Nearest *material* fence hit of rays ``(N,)`` from ``(0, oy, 0)``, both fences.

    A fence is the vertical surface ``d = -/+ (path_width/2 + fence_offset)`` of path
    coordinates: the plane ``X = d`` on the straight section (``Z < bend_start``) and a
    vertical cylinder about the bend centre on the bend (half a turn at most).  A ray hits
    a fence only on a post (``post_width_m`` wide every ``post_spacing_m`` along the fence,
    up to ``fence_height_m + 0.1``) or on a rail / rope (two, at the top and at half
    height); in between the fence is see-through.  Candidates (planes, both cylinder
    roots, both sides) are gathered, tested for material, and the nearest per ray kept.

    Returns
    -------
    t : (N,) float32
        Ray parameter of the hit, ``_FAR`` where there is none before ``t_limit``.
    side : (N,) uint8
        ``Label.LEFT_SIDE`` / ``Label.RIGHT_SIDE`` of the hit, 0 where none.
    s : (N,) float32
        Arc length along the fence (travel included) at the hit.
    h : (N,) float32
        Height of the hit above the ground; encoded ``-1 - h`` on posts.
    surface_side : (N,) uint8
        Side of the nearest fence *surface* crossed between the ground and the top rail
        (material or not), or of the material hit (post tops); 0 where none.
    """
    n = dx.shape[0]
    half = spec.path_width_m / 2.0 + spec.fence_offset_m
    top = spec.fence_height_m
    k = spec.bend_curvature
    zb = spec.bend_start_m if k != 0.0 else np.inf
    c_idx, c_t, c_z, c_s, c_side = [], [], [], [], []

    def add(idx, t, z, s_f, side):
        h = oy + t * dy[idx] - ground_height(spec, z)
        keep = (h >= 0.0) & (h <= top + 0.1)
        c_idx.append(idx[keep])
        c_t.append(t[keep])
        c_z.append(h[keep])
        c_s.append(s_f[keep])
        c_side.append(np.full(int(keep.sum()), side, np.uint8))

    with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
        # straight section: a ray with dx < 0 can only meet the left plane, dx > 0 the right
        t = np.float32(half) / np.abs(dx)
        idx = np.flatnonzero(t < t_limit)
        t = t[idx]
        z = t * dz[idx]
        keep = (z < zb) & (z > -2.0)
        idx, t, z = idx[keep], t[keep], z[keep]
        right = dx[idx] > 0
        for side, sel in ((Label.LEFT_SIDE, ~right), (Label.RIGHT_SIDE, right)):
            add(idx[sel], t[sel], z[sel], z[sel], side)
        if k != 0.0:
            r0 = 1.0 / abs(k)
            sg = 1.0 if k > 0 else -1.0
            cxn = -sg * r0
            px, pz = np.float32(-cxn), np.float32(-zb)
            # only rays that get beyond the bend start before the ground stops them
            reach = np.flatnonzero(t_limit * dz >= zb)
            rdx, rdz = dx[reach], dz[reach]
            a = rdx * rdx + rdz * rdz
            b = px * rdx + pz * rdz
            b2 = b * b
            for side, d_side in ((Label.LEFT_SIDE, -half), (Label.RIGHT_SIDE, half)):
                rf = r0 + sg * d_side
                disc = b2 - a * np.float32(px * px + pz * pz - rf * rf)
                sel0 = np.flatnonzero(disc >= 0)
                ok = reach[sel0]
                sq = np.sqrt(disc[sel0])
                aa, bb = a[sel0], b[sel0]
                for root in ((-bb - sq) / aa, (-bb + sq) / aa):
                    sel = (root > 1e-3) & (root < t_limit[ok])
                    ii, rt = ok[sel], root[sel]
                    zh = rt * dz[ii]
                    near = zh >= zb
                    ii, rt, zh = ii[near], rt[near], zh[near]
                    phi = _atan2(zh - zb, sg * (rt * dx[ii] - cxn))
                    keep = phi <= math.pi  # _atan2 is in [0, 2 pi): negative angles drop
                    add(ii[keep], rt[keep], zh[keep], zb + rf * phi[keep], side)
    idx = np.concatenate(c_idx)
    t = np.concatenate(c_t)
    h = np.concatenate(c_z)
    s_t = np.concatenate(c_s) + np.float32(spec.travel_m)
    side = np.concatenate(c_side)
    u = s_t * np.float32(1.0 / spec.post_spacing_m)
    u -= np.floor(u)
    post = u * spec.post_spacing_m < spec.post_width_m
    if spec.fence_style == 'rails':
        hw = 0.045
        rail = (np.abs(h - (top - hw)) < hw) | (np.abs(h - 0.5 * top) < hw)
    else:
        sag = 0.06 * (1.0 - (2.0 * u - 1.0) ** 2)
        hw = 0.0175
        rail = (np.abs(h - (top - hw - sag)) < hw) | (np.abs(h - (0.5 * top - sag)) < hw)
    material = post | (rail & (h <= top))
    out_t = np.full(n, _FAR, np.float32)
    out_side = np.zeros(n, np.uint8)
    out_s = np.zeros(n, np.float32)
    out_h = np.zeros(n, np.float32)
    enc_h = np.where(post, -1.0 - h, h)
    # groups (plane, each cylinder root of each side) have unique rays each: assigning them
    # in turn where nearer than what is there keeps the nearest material hit per ray
    start = 0
    for g in c_idx:
        stop = start + g.size
        sel = start + np.flatnonzero(material[start:stop])
        j = idx[sel]
        better = t[sel] < out_t[j]
        sel, j = sel[better], j[better]
        out_t[j] = t[sel]
        out_side[j] = side[sel]
        out_s[j] = s_t[sel]
        out_h[j] = enc_h[sel]
        start = stop
    # the fence *surface* (ground to top rail, see-through parts included), nearest per ray
    surf_t = np.full(n, _FAR, np.float32)
    surf_side = np.zeros(n, np.uint8)
    start = 0
    for g in c_idx:
        stop = start + g.size
        sel = start + np.flatnonzero(h[start:stop] <= top)
        j = idx[sel]
        better = t[sel] < surf_t[j]
        sel, j = sel[better], j[better]
        surf_t[j] = t[sel]
        surf_side[j] = side[sel]
        start = stop
    surf_side = np.where(surf_side > 0, surf_side, out_side)  # plus the post tops
    return out_t, out_side, out_s, out_h, surf_side


def _ground_coords(spec: SceneSpec, x: np.ndarray, z: np.ndarray):
    """Path coordinates ``(s, d)`` of ground points ``(X, Z)`` and where they are defined.

    On the bend (``Z >= bend_start``) ``s`` is the arc length of the centre line and ``d``
    the signed distance from it (right positive), measured radially from the bend centre;
    points more than half a turn round the bend are not on any path.
    """
    k = spec.bend_curvature
    if k == 0.0:
        return z, x, np.ones(x.shape, bool)
    r0 = 1.0 / abs(k)
    sg = 1.0 if k > 0 else -1.0
    cxn = -sg * r0
    zb = spec.bend_start_m
    vx, vz = sg * (x - cxn), z - zb
    phi = _atan2(vz, vx)
    r = np.sqrt(vx * vx + vz * vz)
    on_arc = z >= zb
    s = np.where(on_arc, zb + r0 * phi, z)
    d = np.where(on_arc, sg * (r - r0), x)
    return s, d, ~on_arc | (phi <= math.pi)


def _put(dst: np.ndarray, idx: np.ndarray, src: np.ndarray) -> None:
    """``dst[:, idx] = src`` for ``(3, N)`` arrays, channel by channel (~5x faster)."""
    for ch in range(dst.shape[0]):
        dst[ch][idx] = src[ch]


def _put_hazy(dst: np.ndarray, idx: np.ndarray, rgb: np.ndarray, scale, dist: np.ndarray,
              look: _Look) -> None:
    """``dst[:, idx] = rgb * scale`` blended towards the horizon sky with distance.

    The haze weight is ``1 - exp(-dist / 180 m)``; the work is done per channel on 1-D
    arrays (no ``(3, N)`` temporaries).
    """
    haze = 1.0 - np.exp(np.minimum(dist, 1e4) * np.float32(-1.0 / 180.0))
    keep = (1.0 - haze) * scale
    for ch in range(3):
        dst[ch][idx] = rgb[ch] * keep + look.sky_hor[ch] * haze


@functools.lru_cache(maxsize=4)
def _rays(cam: CameraParams):
    """Compute unit world ray directions ``3 x (H*W,)`` and vignetting ``(1, H*W)``."""
    f = np.float32(cam.focal_px)
    jj = (np.arange(cam.width, dtype=np.float32) - np.float32(cam.cx)) / f
    ii = (np.arange(cam.height, dtype=np.float32) - np.float32(cam.cy)) / f
    rot = cam.rotation.astype(np.float32)
    # world ray direction of pixel (i, j): R @ (x, -y, 1)
    d = [(rot[r, 0] * jj[None, :] - rot[r, 1] * ii[:, None] + rot[r, 2]).ravel()
         for r in range(3)]
    inv = 1.0 / np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    # vignetting: 25 % darker at a radius of max(W, H) pixels from the centre
    vig = 1.0 - 0.25 * ((jj[None, :] ** 2 + ii[:, None] ** 2) *
                        np.float32((cam.focal_px / max(cam.width, cam.height)) ** 2))
    out = (d[0] * inv, d[1] * inv, d[2] * inv, vig.reshape(1, -1))
    for a in out:
        a.flags.writeable = False
    return out


def render_scene(spec: SceneSpec) -> SyntheticScene:
    """Render one scene and its ground truth (deterministic function of ``spec``).

    Parameters
    ----------
    spec : SceneSpec

    Returns
    -------
    SyntheticScene
        Image ``(H, W, 3)`` uint8 BGR, mask ``(H, W)`` uint8 and the truth.

    Notes
    -----
    Every pixel gets exactly one sample at its centre: the label of a pixel is the label of
    the surface its central ray hits first, and its colour is that surface's colour there.
    """
    if not isinstance(spec, SceneSpec):
        raise ValueError(f'render_scene needs a SceneSpec, got {type(spec).__name__}')
    cam = camera_of(spec)
    look = _look(spec.seed)
    h_img, w_img = spec.height, spec.width
    n = h_img * w_img
    dx, dy, dz, vig = _rays(cam)
    oy = np.float32(spec.camera_height_m)

    # ground: near plane Y = 0 (Z <= z0), far plane Y = (Z - z0) tan G (Z > z0)
    z0 = spec.slope_start_m
    tg = math.tan(spec.slope_rad)
    sloped = spec.slope_rad != 0.0
    with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
        t_ground = np.where(dy < 0, -oy / dy, np.float32(_FAR)).astype(np.float32)
        if sloped:
            ok1 = t_ground * dz <= z0
            t2 = -np.float32(oy + z0 * tg) / (dy - dz * np.float32(tg))
            ok2 = (t2 > 0) & (t2 * dz > z0) & ~ok1
            t_ground = np.where(ok1 & (dy < 0), t_ground, np.where(ok2, t2, _FAR))
            t_ground = t_ground.astype(np.float32)

    # fences (see-through between posts and rails)
    half_fence = spec.path_width_m / 2.0 + spec.fence_offset_m
    t_f = np.full(n, _FAR, np.float32)
    side_f = np.zeros(n, np.uint8)
    s_fence, h_fence = np.zeros(n, np.float32), np.zeros(n, np.float32)
    surface = np.zeros(n, np.uint8)
    if spec.fence_style != 'none':
        # a ray that meets the ground between the fences on the straight section never
        # crosses a fence surface on its way there: skip those rays
        zb = spec.bend_start_m if spec.bend_curvature != 0.0 else np.inf
        inside = (np.abs(t_ground * dx) < half_fence) & (t_ground * dz < zb)
        if oy > spec.fence_height_m + 0.1:
            # nor does a ray that starts above the fence band and rises at least as fast as
            # the ground (gradient max(tan G, 0)): it never enters the band
            inside |= dy >= np.float32(max(tg, 0.0)) * np.sqrt(np.maximum(1.0 - dy * dy, 0.0))
        c = np.flatnonzero(~inside)
        t_f[c], side_f[c], s_fence[c], h_fence[c], surface[c] = _fence_hits(
            spec, oy, dx[c], dy[c], dz[c], t_ground[c])
    # overhead canopy: leaves on the plane Y = canopy_height where a smooth texture is
    # above the quantile giving (about) the requested cover, nearer than ground and fences
    canopy = np.zeros(n, bool)
    t_canopy = np.zeros(0, np.float32)
    if spec.canopy_cover > 0.0 and spec.canopy_height_m > spec.camera_height_m:
        up = np.flatnonzero(dy > 1e-3)
        tc = np.float32(spec.canopy_height_m - spec.camera_height_m) / dy[up]
        zc = tc * dz[up]
        near = np.flatnonzero((zc < spec.canopy_far_m) & (tc < t_ground[up]) & (tc < t_f[up]))
        up, tc, zc = up[near], tc[near], zc[near]
        xc, zt = tc * dx[up], zc + np.float32(spec.travel_m)
        # smooth crowns (the same pattern as the ground shadows) with ragged leafy edges
        leaf = _sample(look.shade, xc * 14.0 + look.offset[1], zt * 14.0 + look.offset[0]) + \
            0.12 * (_sample(look.grass, xc * 80.0, zt * 80.0) - 0.5)
        sorted_tex = look.shade_sorted
        thr = sorted_tex[min(int((1.0 - spec.canopy_cover) * sorted_tex.size),
                             sorted_tex.size - 1)]
        keep = leaf > thr
        canopy[up[keep]] = True
        t_canopy = np.zeros(n, np.float32)
        t_canopy[up[keep]] = tc[keep]
    hit_left = (side_f == Label.LEFT_SIDE) & ~canopy
    hit_right = (side_f == Label.RIGHT_SIDE) & ~canopy
    idx_g = np.flatnonzero((t_ground < _FAR) & ~hit_left & ~hit_right & ~canopy)
    idx_c = np.flatnonzero(canopy)
    idx_l = np.flatnonzero(hit_left)
    idx_r = np.flatnonzero(hit_right)
    idx_n = np.flatnonzero((t_ground >= _FAR) & ~hit_left & ~hit_right & ~canopy)

    # path on the ground (compact arrays over the ground pixels)
    tgd = t_ground[idx_g]
    gx, gz = tgd * dx[idx_g], tgd * dz[idx_g]
    far_plane = gz > z0 if sloped else np.zeros(gz.shape, bool)
    s, d, valid = _ground_coords(spec, gx, gz)
    s_t = s + np.float32(spec.travel_m)
    plank_f = s_t / np.float32(spec.plank_pitch_m)
    plank_idx = np.floor(plank_f).astype(np.int32) & (look.plank_ext.shape[0] - 1)
    half_w = spec.path_width_m / 2.0
    if spec.kerb_width_m > 0:
        on_path = valid & (s > -2.0) & (np.abs(d) < half_w)
    else:
        ext = look.plank_ext[plank_idx] * spec.plank_end_jitter_m
        on_path = valid & (s > -2.0) & (d > -half_w - ext[:, 0]) & (d < half_w + ext[:, 1])
    ahead = far_plane.copy()
    if spec.bend_curvature != 0:
        ahead |= gz >= spec.bend_start_m

    # sky / treeline for rays that hit nothing
    ndy = dy[idx_n]
    elev = ndy  # sine of the elevation; the sky only needs a monotonic coordinate
    azim = _atan2(dx[idx_n], dz[idx_n])
    azim = np.where(azim > math.pi, azim - np.float32(2 * math.pi), azim)  # (-pi, pi]
    tree_top = 0.015 + 0.045 * _sample(look.tree, azim * (_TEX / (2 * math.pi)),
                                       np.zeros_like(azim))
    treeline = elev < tree_top

    mask = np.zeros(n, np.uint8)
    mask[idx_g[on_path]] = np.where(ahead[on_path], Label.BENDING_SURFACE, Label.PATH_FLOOR)
    mask[idx_l] = Label.LEFT_SIDE
    mask[idx_r] = Label.RIGHT_SIDE
    mask[idx_n[~treeline]] = Label.OVERHEAD
    mask[idx_c] = Label.OVERHEAD
    surface[canopy] = 0

    # colours are built channel-first, (3, N) RGB float32: broadcasting over a long inner
    # axis is several times faster than over (N, 3)
    img = np.empty((3, n), np.float32)

    # ground colour: grass / soil texture in world XZ (about 40 texels per metre)
    gu = gx * 36.0 + look.offset[0]
    gv = (gz + np.float32(spec.travel_m)) * 40.0 + look.offset[1]
    n1 = _sample(look.grass, gu, gv)
    soil = np.clip((_sample(look.grass, gu * 0.11 + 17.0, gv * 0.11 + 5.0) - 0.45) * 4.0,
                   0.0, 1.0)
    col = (look.grass_rgb[:, None] + (look.soil_rgb - look.grass_rgb)[:, None] * soil) * \
        (0.6 + 0.8 * n1)
    # planks: per-plank tint, grain across the path, dark gaps fading below one pixel
    p = np.flatnonzero(on_path)
    ps, pd, pidx = s_t[p], d[p], plank_idx[p]
    grain = _sample(look.wood, (pd + pidx * 0.37) * 30.0, ps * 120.0)
    shade = 0.75 + 0.5 * grain
    if spec.plank_gap_m > 0:
        frac = plank_f[p] - np.floor(plank_f[p])
        footprint = np.maximum(tgd[p] ** 2 / (spec.focal_px * spec.camera_height_m), 1e-4)
        gap_vis = np.clip(spec.plank_gap_m / footprint, 0.0, 1.0)
        shade *= np.where(frac > 1.0 - spec.plank_gap_m / spec.plank_pitch_m,
                          1.0 - 0.8 * gap_vis, 1.0)
    tint = look.plank_tint_t  # (3, 512)
    wood = np.stack([tint[ch][pidx] * (look.wood_rgb[ch] * shade) for ch in range(3)])
    if spec.kerb_width_m > 0:
        kerb = np.flatnonzero(np.abs(pd) > half_w - spec.kerb_width_m)
        kgrain = _sample(look.wood, ps[kerb] * 4.0, pd[kerb] * 200.0)
        _put(wood, kerb, look.kerb_rgb[:, None] * (0.8 + 0.4 * kgrain))
    _put(col, p, wood)
    # sun on the ground planes (normal (0, 1, -tan G) on the far plane), canopy shadows
    n_far = np.array([0.0, 1.0, -tg]) / math.hypot(1.0, tg)
    sun_k = (1.0 - look.overcast) * 0.7
    light = np.where(far_plane, look.ambient + sun_k * max(float(n_far @ look.sun), 0.0),
                     look.ambient + sun_k * max(float(look.sun[1]), 0.0)).astype(np.float32)
    if spec.shadows:
        sh = _sample(look.shade, gx * 6.0 + look.offset[1],
                     (gz + np.float32(spec.travel_m)) * 6.0 + look.offset[0])
        light *= 1.0 - (1.0 - look.overcast) * 0.45 * np.clip((sh - 0.5) * 5.0, 0.0, 1.0)
    _put_hazy(img, idx_g, col, light, tgd, look)

    # fences: posts with vertical grain, rails / ropes with grain along the fence
    base = look.fence_rgb if spec.fence_style == 'rails' else look.rope_rgb
    for idx, side in ((idx_l, -1.0), (idx_r, 1.0)):
        if idx.size == 0:
            continue
        hh, sf = h_fence[idx], s_fence[idx]
        is_post = hh < 0
        height = np.where(is_post, -1.0 - hh, hh)
        fg = _sample(look.wood, np.where(is_post, height * 40.0, sf * 6.0),
                     np.where(is_post, sf * 300.0, height * 300.0))
        face = look.ambient + sun_k * abs(float(look.sun[0])) * 0.9 + 0.05 * side
        c = np.where(is_post, 0.8, 0.0) * look.fence_rgb[:, None] + \
            np.where(is_post, 0.0, 1.0) * base[:, None]
        _put_hazy(img, idx, c, (0.75 + 0.5 * fg) * face, t_f[idx], look)

    # sky gradient with clouds, treeline
    hor = np.clip(elev / 0.6, 0.0, 1.0)
    cl = _sample(look.clouds, azim * 80.0, 3.0 / np.clip(elev, 0.02, None))
    sky_rgb = look.sky_hor[:, None] + (look.sky_top - look.sky_hor)[:, None] * hor + \
        0.35 * np.clip((cl - 0.45) * 3.0, 0.0, 1.0)
    tcol = look.tree_rgb[:, None] * (0.6 + 0.8 * _sample(look.tree, azim * 400.0,
                                                          elev * 400.0))
    _put(img, idx_n, np.where(treeline, tcol, sky_rgb))
    if idx_c.size:
        # leaves: dark green, speckled, a little lighter where the sun comes through
        tcd = t_canopy[idx_c]
        speck = _sample(look.grass, tcd * dx[idx_c] * 90.0, tcd * dz[idx_c] * 90.0)
        leaves = look.tree_rgb[:, None] * (0.3 + 1.8 * speck * speck) * \
            (look.ambient + 0.4 * (1.0 - look.overcast))
        _put_hazy(img, idx_c, leaves, 1.0, tcd, look)

    # the camera: gain, vignetting, noise, gamma
    img *= vig * np.float32(look.gain * 255.0)
    rgb = cv2.merge([img[2].reshape(h_img, w_img), img[1].reshape(h_img, w_img),
                     img[0].reshape(h_img, w_img)])  # BGR
    if spec.noise_sigma > 0:
        rgb = cv2.scaleAdd(_noise_field(spec.seed, spec.frame_index, h_img, w_img),
                           float(spec.noise_sigma), rgb)
    lut = np.clip(255.0 * (np.arange(256) / 255.0) ** look.gamma + 0.5, 0, 255)
    # convertScaleAbs rounds and saturates at 255; noise can push a near-black pixel below
    # 0, which it folds back (|v|): a negligible bias on the darkest pixels only
    image = cv2.LUT(cv2.convertScaleAbs(rgb), lut.astype(np.uint8))

    slope_ahead = spec.slope_rad if spec.slope_start_m <= spec.lookahead_m else 0.0
    vp_path = cam.vanishing_point(np.array([0.0, 0.0, 1.0]))
    vp_ahead = cam.vanishing_point(np.array([0.0, math.sin(spec.slope_rad),
                                             math.cos(spec.slope_rad)]))
    return SyntheticScene(
        image=image, mask=mask.reshape(h_img, w_img), slope_rad=float(slope_ahead),
        surface_slopes={'near': 0.0, 'ahead': float(spec.slope_rad)},
        focal_px=float(spec.focal_px), vp_path=vp_path, vp_ahead=vp_ahead, camera=cam,
        spec=spec, side_surface=surface.reshape(h_img, w_img))


# --------------------------------------------------------------------------- datasets


def random_spec(seed: int, **overrides) -> SceneSpec:
    """Draw a varied :class:`SceneSpec` from ``seed`` (geometry and appearance).

    Slopes are drawn uniformly in [-12, 12] degrees with a 25 % chance of an exactly
    flat scene, bends in 40 % of the scenes, an overhead canopy in 35 %; ``overrides``
    replace drawn fields.
    """
    rng = np.random.default_rng([seed, 12345])
    flat = rng.random() < 0.25
    bend = rng.random() < 0.4
    kerb = rng.random() < 0.6
    values = dict(
        focal_px=float(rng.uniform(420, 700)),
        camera_height_m=float(rng.uniform(1.0, 1.5)),
        pitch_rad=float(rng.uniform(0.04, 0.18)),
        roll_rad=float(rng.normal(0.0, 0.015)),
        yaw_rad=float(rng.normal(0.0, 0.03)),
        path_width_m=float(rng.uniform(1.2, 2.2)),
        plank_pitch_m=float(rng.uniform(0.2, 0.4)),
        plank_gap_m=float(rng.uniform(0.02, 0.05)),
        kerb_width_m=float(rng.uniform(0.08, 0.16)) if kerb else 0.0,
        fence_offset_m=float(rng.uniform(0.2, 0.9)),
        fence_height_m=float(rng.uniform(0.8, 1.2)),
        post_spacing_m=float(rng.uniform(1.5, 3.0)),
        fence_style=str(rng.choice(['rails', 'rope'])),
        slope_rad=0.0 if flat else float(np.deg2rad(rng.uniform(-12.0, 12.0))),
        slope_start_m=float(rng.uniform(4.0, 14.0)),
        bend_curvature=float(rng.choice([-1, 1]) * rng.uniform(0.03, 0.12)) if bend else 0.0,
        bend_start_m=float(rng.uniform(5.0, 15.0)),
        travel_m=float(rng.uniform(0, 100)),
        seed=int(seed), name=f'random_{seed}')
    if rng.random() < 0.35:
        values.update(canopy_cover=float(rng.uniform(0.3, 0.8)),
                      canopy_height_m=float(rng.uniform(3.5, 8.0)))
    values.update(overrides)
    return SceneSpec(**values)


#: Phases of :func:`sequence_specs` with their weight (fraction of the frames).
SEQUENCE_PHASES = (('flat', 1.0), ('up', 1.5), ('flat', 1.0), ('down', 1.5),
                   ('bend_left', 1.0), ('bend_right', 1.0))


def sequence_specs(n_frames: int, seed: int = 0, slope_deg: float = 8.0,
                   speed_m: float = 0.4, base: SceneSpec | None = None) -> list[SceneSpec]:
    """Per-frame specs of a drive: flat -> up -> flat -> down -> bend left -> bend right.

    In an ``up`` / ``down`` phase a section of gradient +/- ``slope_deg`` approaches from
    14 m to 3 m ahead (the truth of every such frame is that gradient: it is the surface
    the robot will drive onto); ``flat`` phases have no slope; bend phases bring a bend of
    radius 12 m from 12 m to 4 m ahead on flat ground.  ``travel_m`` grows by ``speed_m``
    per frame so planks and posts scroll; the appearance seed stays ``seed``.
    """
    if n_frames < 1:
        raise ValueError(f'n_frames must be >= 1, got {n_frames}')
    base = base if base is not None else SceneSpec(seed=seed)
    weights = np.array([w for _, w in SEQUENCE_PHASES])
    bounds = np.round(np.cumsum(weights) / weights.sum() * n_frames).astype(int)
    starts = np.concatenate([[0], bounds[:-1]])
    specs = []
    for idx in range(n_frames):
        ph = int(np.searchsorted(bounds, idx, side='right'))
        ph = min(ph, len(SEQUENCE_PHASES) - 1)
        name = SEQUENCE_PHASES[ph][0]
        n_ph = max(bounds[ph] - starts[ph], 1)
        u = (idx - starts[ph]) / max(n_ph - 1, 1)
        kw = dict(seed=seed, frame_index=idx, travel_m=idx * speed_m, name=name,
                  slope_rad=0.0, bend_curvature=0.0)
        if name in ('up', 'down'):
            kw['slope_rad'] = math.radians(slope_deg) * (1 if name == 'up' else -1)
            kw['slope_start_m'] = 14.0 - 11.0 * u
        elif name.startswith('bend'):
            kw['bend_curvature'] = (1.0 if name == 'bend_left' else -1.0) / 12.0
            kw['bend_start_m'] = 12.0 - 8.0 * u
        specs.append(replace(base, **kw))
    return specs


def generate_sequence(n_frames: int, seed: int = 0, **kwargs) -> Iterator[SyntheticScene]:
    """Render the frames of :func:`sequence_specs` lazily (same arguments)."""
    for spec in sequence_specs(n_frames, seed, **kwargs):
        yield render_scene(spec)
