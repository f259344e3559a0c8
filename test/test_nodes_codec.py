"""Image codec: every encoding, row padding, endianness, zero-copy and malformed input."""

from __future__ import annotations

import sys
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import CompressedImage, Image

from bendpath_ros.messages.image_codec import (
    ImageDecodeError,
    decode_compressed,
    decode_image,
    fill_image,
    image_fields,
    image_msg_to_bgr,
)

RNG = np.random.default_rng(6)
BGR = RNG.integers(0, 256, (5, 7, 3), dtype=np.uint8)
BGR[0, 0] = (10, 20, 30)  # B, G, R of a known pixel
GREY16 = RNG.integers(0, 65536, (5, 7), dtype=np.uint16)
GREY16[0, 0] = 0x1234


def raw_msg(pixels: np.ndarray, encoding: str, pad: int = 0, bigendian: bool = False,
            cls=Image):
    """Make an Image with ``pad`` garbage bytes after every row."""
    h, w = pixels.shape[:2]
    dtype = pixels.dtype.newbyteorder('>' if bigendian else '<')
    rows = pixels.astype(dtype).reshape(h, -1).view(np.uint8)
    padded = np.concatenate([rows, np.full((h, pad), 0xAB, np.uint8)], axis=1)
    msg = cls()
    msg.height, msg.width, msg.encoding = h, w, encoding
    msg.is_bigendian, msg.step = int(bigendian), padded.shape[1]
    msg.data = padded.tobytes()
    return msg


CASES = [
    ('bgr8', BGR, BGR),
    ('8UC3', BGR, BGR),
    ('rgb8', BGR[:, :, ::-1], BGR),
    ('bgra8', np.dstack([BGR, np.full(BGR.shape[:2], 255, np.uint8)]), BGR),
    ('rgba8', np.dstack([BGR[:, :, ::-1], np.full(BGR.shape[:2], 9, np.uint8)]), BGR),
    ('mono8', BGR[:, :, 1], BGR[:, :, 1]),
    ('8UC1', BGR[:, :, 2], BGR[:, :, 2]),
    ('mono16', GREY16, GREY16),
    ('16UC1', GREY16, GREY16),
]


@pytest.mark.parametrize('pad', [0, 5])
@pytest.mark.parametrize(('encoding', 'pixels', 'expected'), CASES,
                         ids=[c[0] for c in CASES])
def test_every_encoding_decodes_to_grey_or_bgr(encoding, pixels, expected, pad):
    image = image_msg_to_bgr(raw_msg(pixels, encoding, pad))
    assert image.dtype == expected.dtype
    np.testing.assert_array_equal(image, expected)
    if expected.ndim == 3:
        assert tuple(image[0, 0]) == (10, 20, 30)


@pytest.mark.parametrize('bigendian', [False, True])
def test_mono16_honours_is_bigendian(bigendian):
    pixels, _ = decode_image(raw_msg(GREY16, 'mono16', 3, bigendian))
    assert pixels.dtype.isnative
    assert pixels[0, 0] == 0x1234
    np.testing.assert_array_equal(pixels, GREY16)


def test_wrong_endianness_flag_changes_values():
    msg = raw_msg(GREY16, 'mono16', bigendian=False)
    msg.is_bigendian = 1
    pixels, _ = decode_image(msg)
    assert pixels[0, 0] == 0x3412


def test_decoding_is_zero_copy_with_padding():
    msg = raw_msg(BGR, 'bgr8', pad=4)
    pixels, _ = decode_image(msg)
    assert np.shares_memory(pixels, np.frombuffer(msg.data, np.uint8))
    np.testing.assert_array_equal(pixels, BGR)


def test_rosbags_message_with_numpy_data_decodes():
    store = get_typestore(Stores.ROS2_JAZZY)
    rb_image = store.types['sensor_msgs/msg/Image']
    rb_header = store.types['std_msgs/msg/Header']
    rb_time = store.types['builtin_interfaces/msg/Time']
    fields = image_fields(BGR[:, :, ::-1].copy(), 'rgb8')
    msg = rb_image(header=rb_header(stamp=rb_time(sec=1, nanosec=2), frame_id='cam'),
                  height=fields['height'], width=fields['width'], encoding='rgb8',
                  is_bigendian=0, step=fields['step'],
                  data=np.frombuffer(fields['data'], np.uint8))
    np.testing.assert_array_equal(image_msg_to_bgr(msg), BGR)


def test_fill_image_round_trip_and_fields():
    msg = fill_image(Image(), GREY16)
    assert (msg.encoding, msg.step, msg.height, msg.width) == ('mono16', 14, 5, 7)
    assert msg.is_bigendian == int(sys.byteorder == 'big')
    np.testing.assert_array_equal(image_msg_to_bgr(msg), GREY16)
    with pytest.raises(ValueError, match='not mono8'):
        image_fields(BGR, 'mono8')


def malformed(**changes):
    msg = raw_msg(BGR, 'bgr8')
    for key, value in changes.items():
        setattr(msg, key, value)
    return msg


@pytest.mark.parametrize(('msg', 'reason'), [
    (malformed(encoding='nv21'), 'unknown encoding'),
    (malformed(encoding='yuyv'), 'yuyv needs an even width'),
    (malformed(encoding='bayer_rggb8', height=1, width=21, step=21), 'needs 2x2 pixels'),
    (malformed(encoding=''), 'unknown encoding'),
    (malformed(height=0), 'empty image'),
    (malformed(width=0, step=0), 'empty image'),
    (malformed(height=6), 'data has 105 bytes'),
    (malformed(data=b''), 'data has 0 bytes'),
    (malformed(step=20), 'step 20 is smaller'),
    (SimpleNamespace(height=100000, width=100000, encoding='mono8', is_bigendian=0,
                     step=100000, data=b''), 'max_pixels'),
])
def test_malformed_raw_images_raise_with_reason(msg, reason):
    with pytest.raises(ImageDecodeError, match=reason):
        image_msg_to_bgr(msg)


def test_pixel_cap_is_configurable():
    msg = raw_msg(BGR, 'bgr8')
    assert image_msg_to_bgr(msg, max_pixels=35).shape == (5, 7, 3)
    with pytest.raises(ImageDecodeError, match='max_pixels=34'):
        image_msg_to_bgr(msg, max_pixels=34)


def compressed(data: bytes, fmt: str = 'jpeg') -> CompressedImage:
    msg = CompressedImage(format=fmt)
    msg.data = data
    return msg


def test_compressed_png_is_lossless_and_jpeg_close():
    big = cv2.resize(BGR, (70, 50), interpolation=cv2.INTER_NEAREST)
    png = cv2.imencode('.png', big)[1].tobytes()
    np.testing.assert_array_equal(decode_compressed(compressed(png, 'png')), big)
    smooth = cv2.GaussianBlur(big, (9, 9), 3)
    jpg = cv2.imencode('.jpg', smooth, [cv2.IMWRITE_JPEG_QUALITY, 95])[1].tobytes()
    out = decode_compressed(compressed(jpg))
    assert out.shape == smooth.shape
    assert np.abs(out.astype(int) - smooth).mean() < 3
    grey = decode_compressed(compressed(cv2.imencode('.png', GREY16)[1].tobytes(), 'png'))
    np.testing.assert_array_equal(grey, GREY16)


def test_corrupt_and_oversized_compressed_images_raise():
    jpg = cv2.imencode('.jpg', BGR)[1].tobytes()
    with pytest.raises(ImageDecodeError, match='cannot decode'):
        decode_compressed(compressed(jpg[:2] + bytes(RNG.integers(0, 256, 300, np.uint8))))
    with pytest.raises(ImageDecodeError, match='cannot decode'):
        decode_compressed(compressed(b'not an image at all'))
    with pytest.raises(ImageDecodeError, match='no data'):
        decode_compressed(compressed(b''))
    png = bytearray(cv2.imencode('.png', BGR)[1].tobytes())
    png[16:24] = (60000).to_bytes(4, 'big') + (60000).to_bytes(4, 'big')  # a bomb header
    with pytest.raises(ImageDecodeError, match='60000x60000'):
        decode_compressed(compressed(bytes(png), 'png'))
    with pytest.raises(ImageDecodeError, match='max_pixels'):
        decode_compressed(compressed(jpg), max_pixels=20)
