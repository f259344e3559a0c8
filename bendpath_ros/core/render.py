"""Drawings of a :class:`SceneUnderstanding` (the paper's Fig. 6 and 7 for our output).

- :func:`overlay`: the input with the surfaces filled by kind, the segments, the layout
  vanishing points (and the bending surfaces' Psi), the dominant slope and Table 3 motion.
- :func:`reconstruction_view`: the 3D quads (``Surface.quad_3d``) drawn from a second,
  raised and side-shifted viewpoint with a painter's algorithm, plus the camera.

Only OpenCV drawing primitives are used.  Both return BGR uint8 images.
"""

from __future__ import annotations

import cv2
import numpy as np

from bendpath_ros.core.lines import prepare_grey
from bendpath_ros.core.types import SceneUnderstanding

#: BGR colour of each surface kind (brown floor, turquoise bending, blue/red sides, ...).
KIND_COLOURS = {
    'floor': (40, 90, 150), 'bending': (200, 210, 60), 'left': (200, 80, 40),
    'right': (50, 50, 210), 'overhead': (60, 200, 230), 'road': (40, 160, 90),
}
_VP_COLOURS = ((0, 0, 255), (0, 200, 0), (255, 0, 0))


def _bgr(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[2] == 3 and img.dtype == np.uint8:
        return img.copy()
    if img.ndim == 3 and img.shape[2] == 4 and img.dtype == np.uint8:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    return cv2.cvtColor(prepare_grey(img), cv2.COLOR_GRAY2BGR)


def _text(img, text, org, scale):
    # A dark box behind white text (an outline drawn with a thicker pen would not line up:
    # Hershey glyph advances grow with the thickness).
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    x, y = org
    cv2.rectangle(img, (x - 3, y - th - 4), (x + tw + 3, y + base + 2), (0, 0, 0), -1)
    cv2.putText(img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1,
                cv2.LINE_AA)


def _pt(p, lim):
    # plain min / max: np.clip on two scalars costs more than the drawing call it feeds
    return (int(min(max(round(p[0]), -lim), lim)), int(min(max(round(p[1]), -lim), lim)))


def overlay(image: np.ndarray, result: SceneUnderstanding, alpha: float = 0.45
            ) -> np.ndarray:
    """Overlay ``(H, W, 3)`` BGR of the surfaces, lines, vanishing points, slope, motion.

    With a path-outline verdict in ``result.details['outline_slope']`` its tracked edges
    are drawn too (:func:`_draw_outline`), the fence posts of
    ``result.details['post_slope']`` when that stage ran (:func:`_draw_posts`), and the
    skyline of ``result.details['skyline_slope']`` (:func:`_draw_skyline`).
    """
    img = _bgr(image)
    h, w = img.shape[:2]
    if h == 0 or w == 0:
        return img
    lim = 8 * max(h, w)
    fill = img.copy()
    for s in result.surfaces:
        poly = np.asarray(s.polygon, dtype=np.float64)
        if poly.shape[0] >= 3 and np.all(np.isfinite(poly)):
            pts = np.clip(np.round(poly), -lim, lim).astype(np.int32)
            cv2.fillPoly(fill, [pts], KIND_COLOURS.get(s.kind, (128, 128, 128)))
    out = cv2.addWeighted(fill, alpha, img, 1 - alpha, 0)
    for s in result.surfaces:
        if s.kind == 'bending':
            pts = np.clip(np.round(s.polygon), -lim, lim).astype(np.int32)
            cv2.polylines(out, [pts], True, (255, 255, 255), 1, cv2.LINE_AA)
    seg = np.asarray(result.segments).reshape(-1, 4)
    van = result.vanishing
    lab = van.segment_vp if van is not None and van.segment_vp.shape[0] == seg.shape[0] \
        else np.full(seg.shape[0], -1)
    finite = np.all(np.isfinite(seg), axis=1)
    ends = np.clip(np.round(seg[finite]), -lim, lim).astype(np.int64).tolist()
    for (x1, y1, x2, y2), k in zip(ends, lab[finite].tolist(), strict=True):
        col = _VP_COLOURS[k] if 0 <= k < 3 else (0, 230, 230)
        cv2.line(out, (x1, y1), (x2, y2), col, 1, cv2.LINE_AA)
    if van is not None:
        for k, v in enumerate((van.mvp, van.vp2, van.vp3)):
            if abs(v[2]) > 1e-9:
                p = v[:2] / v[2]
                if -w < p[0] < 2 * w and -h < p[1] < 2 * h:
                    cv2.drawMarker(out, _pt(p, lim), _VP_COLOURS[k], cv2.MARKER_CROSS, 18, 2)
    _draw_stages(out, result.details or {})
    scale = max(0.4, min(w, h) / 700.0)
    g_txt = 'n/a' if result.slope_rad is None else f'{np.rad2deg(result.slope_rad):+.1f} deg'
    d = result.slope_decision
    src = '' if d is None else f'  [{d.source}{" abstained" if d.abstained else ""}]'
    _text(out, f'{result.method}: slope {g_txt}  motion {result.motion}  '
               f'conf {result.slope_confidence:.2f}{src}', (8, int(22 * scale / 0.6)), scale)
    return out


def _draw_stages(out: np.ndarray, details) -> None:
    """Draw the slope stages' drawings of ``details`` (candidates, outline, posts, skyline).

    They are in the pixels the stages ran at: a frame processed at a working size
    (``details['work_scale']``, :mod:`bendpath_ros.core.working_size`) has them drawn on a
    layer of that size, scaled up to the image and laid over it.
    """
    h, w = out.shape[:2]
    sx, sy = details.get('work_scale', (1.0, 1.0))
    scaled = (sx, sy) != (1.0, 1.0)
    size = (max(int(round(w * sx)), 1), max(int(round(h * sy)), 1))
    layer = np.zeros((size[1], size[0], 3), np.uint8) if scaled else out
    lim = 8 * max(layer.shape[:2])
    cand = details.get('slope_candidates')
    if cand is not None and len(cand.psi):
        for p, src in zip(cand.psi[:40], cand.source[:40], strict=True):
            if abs(p[2]) > 1e-9 and src == 0:
                cv2.drawMarker(layer, _pt(p[:2] / p[2], lim), (255, 0, 255),
                               cv2.MARKER_DIAMOND, 10, 1)
    _draw_outline(layer, details.get('outline_slope'), lim)
    _draw_posts(layer, details.get('post_slope'), lim)
    _draw_skyline(layer, details.get('skyline_slope'))
    if scaled:
        big = cv2.resize(layer, (w, h), interpolation=cv2.INTER_NEAREST)
        drawn = big.any(axis=2)
        out[drawn] = big[drawn]


def _draw_outline(out: np.ndarray, outline, lim: int) -> None:
    """Draw the tracked path edges of ``core.path_outline`` (orange; the fitted rows thicker).

    The near and far vanishing rows of the width profile are short white / magenta ticks
    at the image's left border, the break row a grey tick.
    """
    track = getattr(outline, 'track', None)
    if track is None or track.rows.size < 2:
        return
    used = (outline.profile.used if outline.profile is not None
            else np.zeros(track.rows.size, bool))
    for side in (track.left, track.right):
        pts = np.stack([side, track.rows], axis=1)
        cv2.polylines(out, [np.clip(np.round(pts), -lim, lim).astype(np.int32)], False,
                      (0, 140, 255), 1, cv2.LINE_AA)
        for p in pts[used][::3]:
            cv2.circle(out, _pt(p, lim), 1, (0, 140, 255), -1)
    prof = outline.profile
    if prof is not None:
        for row, col in ((prof.near_row, (255, 255, 255)), (prof.far_row, (255, 0, 255)),
                         (prof.break_row, (160, 160, 160))):
            if np.isfinite(row) and 0 <= row < out.shape[0]:
                cv2.line(out, (0, int(row)), (14, int(row)), col, 2)


def _draw_posts(out: np.ndarray, post_slope, lim: int) -> None:
    """Draw the fence posts of ``core.fence_posts`` (vertical bars from foot to top).

    Green before the slope start, magenta beyond it (thicker when the stage decided), grey
    the candidates the fit did not use.
    """
    posts = getattr(post_slope, 'posts', None)
    role = getattr(post_slope, 'role', None)
    if posts is None or role is None:
        return
    pen = 2 if post_slope.decides else 1
    colours = {0: (150, 150, 150), 1: (0, 220, 0), 2: (255, 0, 255)}
    for x, foot, top, r in zip(posts.x, posts.foot, posts.top, role, strict=True):
        cv2.line(out, _pt((x, foot), lim), _pt((x, top), lim), colours[int(r)],
                 1 if r == 0 else pen, cv2.LINE_AA)


def _draw_skyline(out: np.ndarray, sky) -> None:
    """Draw the skyline of ``core.skyline`` across the image and the near horizon it met.

    The near horizon is a dashed white line (yellow for a rise); the skyline cyan when
    level, red for a crest, and a rise's far edge yellow.  Thicker when the stage decided.
    """
    if sky is None or not np.isfinite(sky.horizon_row) or not np.isfinite(sky.vp_col):
        return
    h, w = out.shape[:2]
    pen = 2 if sky.decides else 1
    hor = (0, 230, 255) if sky.kind == 'rise' else (255, 255, 255)
    y = int(round(sky.horizon_row))
    if 0 <= y < h:
        for x0 in range(0, w, 16):
            cv2.line(out, (x0, y), (min(x0 + 8, w - 1), y), hor, pen)
    line = sky.line
    if line is None or not np.isfinite(line.row):
        return
    col = {'crest': (0, 0, 255), 'rise': (0, 230, 255)}.get(sky.kind, (255, 255, 0))
    ends = [(x, line.row + line.tilt * (x - sky.vp_col)) for x in (0.0, w - 1.0)]
    lim = 8 * max(h, w)
    cv2.line(out, _pt(ends[0], lim), _pt(ends[1], lim), col, pen, cv2.LINE_AA)


def _look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    fwd = target - eye
    fwd /= np.linalg.norm(fwd)
    down = np.array([0.0, 1.0, 0.0])
    right = np.cross(down, fwd)
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    return np.stack([right, down, fwd])


def reconstruction_view(result: SceneUnderstanding, size: tuple[int, int] = (480, 640),
                        azimuth_deg: float = 35.0, elevation_deg: float = 25.0
                        ) -> np.ndarray:
    """Draw the 3D quads from a second viewpoint ``(H, W, 3)`` BGR (Fig. 6 style).

    The viewer ("eye") orbits the scene centre by ``azimuth_deg`` to the side and
    ``elevation_deg`` up, looking at the centre ("view"); the original camera is drawn as
    a small pyramid at the origin.
    """
    h, w = size
    out = np.full((h, w, 3), 245, np.uint8)
    quads = [(s.kind, np.asarray(s.quad_3d, float)) for s in result.surfaces
             if s.quad_3d is not None and np.all(np.isfinite(s.quad_3d))]
    pts = np.concatenate([q for _, q in quads] + [np.zeros((1, 3))], axis=0)
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    radius = max(float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0))), 0.5)
    az, el = np.deg2rad(azimuth_deg), np.deg2rad(elevation_deg)
    eye = centre + 1.6 * radius * np.array([np.sin(az) * np.cos(el), -np.sin(el),
                                            -np.cos(az) * np.cos(el)])
    rot = _look_at(eye, centre)
    f = 0.9 * w

    def project(p):
        q = (np.asarray(p, float).reshape(-1, 3) - eye) @ rot.T
        z = np.maximum(q[:, 2], 1e-3)
        return np.stack([f * q[:, 0] / z + w / 2, f * q[:, 1] / z + h / 2], axis=1), q[:, 2]

    order = sorted(quads, key=lambda kq: -float(project(kq[1])[1].mean()))
    for kind, q in order:
        uv, _ = project(q)
        poly = np.clip(np.round(uv), -4 * w, 4 * w).astype(np.int32)
        cv2.fillConvexPoly(out, cv2.convexHull(poly), KIND_COLOURS.get(kind, (128, 128, 128)),
                           cv2.LINE_AA)
        cv2.polylines(out, [poly], True, (30, 30, 30), 1, cv2.LINE_AA)
    cam = np.array([[0, 0, 0], [-.05, -.04, .1], [.05, -.04, .1], [.05, .04, .1],
                    [-.05, .04, .1]]) * radius
    uv, _ = project(cam)
    for k in range(1, 5):
        cv2.line(out, _pt(uv[0], 4 * w), _pt(uv[k], 4 * w), (0, 0, 0), 1, cv2.LINE_AA)
        cv2.line(out, _pt(uv[k], 4 * w), _pt(uv[1 + k % 4], 4 * w), (0, 0, 0), 1, cv2.LINE_AA)
    _text(out, f'reconstruction: eye az {azimuth_deg:.0f} el {elevation_deg:.0f} deg, '
               f'{len(quads)} surfaces', (8, 20), 0.5)
    return out
