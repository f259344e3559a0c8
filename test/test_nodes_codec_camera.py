"""Camera encodings: Bayer mosaics, YUV 4:2:2 and 16-bit colour decode to the scene's colours.

Each message is built from its definition (sensor_msgs ``image_encodings``: a Bayer
pattern names the colours of the top-left 2x2 block; ``uyvy`` is U Y0 V Y1 per pixel pair,
``yuyv`` Y0 U Y1 V; YUV in BT.601 studio range), not by the code under test, and must
come back as the colours it was made from.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_nodes_codec import raw_msg

from bendpath_ros.messages.image_codec import ImageDecodeError, image_msg_to_bgr

#: Flat colour patches (B, G, R), 12x12 pixels each, side by side.
PATCHES = [(40, 60, 200), (200, 80, 30), (50, 170, 60), (128, 128, 128)]
PATCH = 12


def scene(dtype=np.uint8, scale: int = 1) -> np.ndarray:
    image = np.zeros((PATCH, PATCH * len(PATCHES), 3), dtype)
    for i, colour in enumerate(PATCHES):
        image[:, i * PATCH:(i + 1) * PATCH] = np.array(colour) * scale
    return image


def interiors(image: np.ndarray, margin: int = 3):
    """Return the pixels of each patch at least ``margin`` from its border."""
    return [image[margin:-margin, i * PATCH + margin:(i + 1) * PATCH - margin]
            for i in range(len(PATCHES))]


def mosaic(bgr: np.ndarray, pattern: str) -> np.ndarray:
    """One channel per pixel: the colour the pattern's 2x2 block puts at (y % 2, x % 2)."""
    channel = {'B': 0, 'G': 1, 'R': 2}
    h, w = bgr.shape[:2]
    out = np.empty((h, w), bgr.dtype)
    for k, letter in enumerate(pattern):
        dy, dx = divmod(k, 2)
        out[dy::2, dx::2] = bgr[dy::2, dx::2, channel[letter]]
    return out


@pytest.mark.parametrize('pattern', ['RGGB', 'BGGR', 'GBRG', 'GRBG'])
@pytest.mark.parametrize('bits', [8, 16])
def test_bayer_mosaics_come_back_as_their_colours(pattern, bits):
    scale = 257 if bits == 16 else 1
    dtype = np.uint16 if bits == 16 else np.uint8
    original = scene(dtype, scale)
    image = image_msg_to_bgr(raw_msg(mosaic(original, pattern),
                                     f'bayer_{pattern.lower()}{bits}', pad=4))
    assert image.shape == original.shape and image.dtype == dtype
    for got, colour in zip(interiors(image), PATCHES, strict=True):
        np.testing.assert_allclose(got.reshape(-1, 3).astype(float),
                                   np.broadcast_to(np.array(colour, float) * scale,
                                                   (got.shape[0] * got.shape[1], 3)),
                                   atol=1.0 * scale)


def studio_yuv(bgr: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """BT.601 studio-range Y, Cb, Cr of each pixel (floats)."""
    b, g, r = (bgr[..., i].astype(float) / 255.0 for i in range(3))
    y = 16 + 65.481 * r + 128.553 * g + 24.966 * b
    cb = 128 - 37.797 * r - 74.203 * g + 112.0 * b
    cr = 128 + 112.0 * r - 93.786 * g - 18.214 * b
    return y, cb, cr


def packed_422(bgr: np.ndarray, order: str) -> np.ndarray:
    """(H, W, 2) bytes of a 4:2:2 image: each pixel pair shares the pair's mean U and V."""
    y, u, v = studio_yuv(bgr)
    u = np.repeat(0.5 * (u[:, 0::2] + u[:, 1::2]), 2, axis=1)
    v = np.repeat(0.5 * (v[:, 0::2] + v[:, 1::2]), 2, axis=1)
    chroma = np.where(np.arange(bgr.shape[1]) % 2 == 0, u, v)   # U on even, V on odd pixels
    first, second = (chroma, y) if order == 'uyvy' else (y, chroma)
    return np.round(np.dstack([first, second])).clip(0, 255).astype(np.uint8)


@pytest.mark.parametrize('encoding', ['uyvy', 'yuv422', 'yuyv', 'yuv422_yuy2'])
def test_yuv422_comes_back_as_its_colours(encoding):
    order = 'uyvy' if encoding in ('uyvy', 'yuv422') else 'yuyv'
    original = scene()
    image = image_msg_to_bgr(raw_msg(packed_422(original, order), encoding, pad=2))
    assert image.shape == original.shape and image.dtype == np.uint8
    for got, colour in zip(interiors(image), PATCHES, strict=True):
        assert np.abs(got.astype(int) - np.array(colour)).max() <= 4, (encoding, colour)


def test_the_two_yuv_byte_orders_are_not_confused():
    """Read in the other byte order, a coloured patch does not keep its colour."""
    original = scene()
    image = image_msg_to_bgr(raw_msg(packed_422(original, 'uyvy'), 'yuyv'))
    assert np.abs(interiors(image)[0].astype(int) - np.array(PATCHES[0])).max() > 40


@pytest.mark.parametrize('encoding', ['rgb16', 'bgr16', 'rgba16', 'bgra16'])
def test_16_bit_colour_keeps_its_values(encoding):
    bgr = scene(np.uint16, 257)
    bgr[0, 0] = (1000, 2000, 3000)
    pixels = bgr[..., ::-1] if encoding.startswith('rgb') else bgr
    if encoding.endswith('a16'):
        pixels = np.dstack([pixels, np.full(bgr.shape[:2], 7, np.uint16)])
    for bigendian in (False, True):
        image = image_msg_to_bgr(raw_msg(pixels, encoding, pad=6, bigendian=bigendian))
        assert image.dtype == np.uint16
        np.testing.assert_array_equal(image, bgr)
        assert tuple(image[0, 0]) == (1000, 2000, 3000)


def test_a_yuv_message_of_odd_width_is_refused():
    msg = raw_msg(np.zeros((4, 5, 2), np.uint8), 'uyvy')
    with pytest.raises(ImageDecodeError, match='even width'):
        image_msg_to_bgr(msg)
