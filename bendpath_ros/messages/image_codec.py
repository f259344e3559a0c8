"""Convert sensor_msgs/Image and CompressedImage to numpy and back, without cv_bridge.

cv_bridge is not available here and breaks under numpy 2 (vision_opencv#535), so images
are converted with numpy directly.  The functions are duck-typed on the message fields
(``height``, ``width``, ``encoding``, ``is_bigendian``, ``step``, ``data`` and, for
CompressedImage, ``format``, ``data``): they work for rclpy messages, whose ``data`` is an
``array.array``, and for rosbags messages, whose ``data`` is a 1-D ``np.uint8`` array.

Decoding is zero-copy where it can be: ``np.frombuffer`` gives a view of the message
buffer and row padding (``step > width * bytes_per_pixel``) is removed with a strided
view.  A copy happens only for a byte swap (``mono16`` with the other endianness) and for
the colour conversion to BGR.

Every malformed message raises :class:`ImageDecodeError` with the reason, never an
``IndexError`` or a numpy error from inside.

Encodings (REP 104 / sensor_msgs ``image_encodings``)
-----------------------------------------------------
``rgb8``, ``bgr8``, ``rgba8``, ``bgra8``, ``mono8``, ``mono16``, their 16-bit colour
versions ``rgb16``, ``bgr16``, ``rgba16``, ``bgra16``; the raw colour of machine-vision
cameras, Bayer mosaics ``bayer_rggb8``, ``bayer_bggr8``, ``bayer_gbrg8``, ``bayer_grbg8``
and their 16-bit versions (the letters are the colours of the top-left 2x2 block, as
image_encodings defines them), demosaiced by OpenCV's bilinear interpolation; and the YUV
4:2:2 of USB cameras (``usb_cam``, ``v4l2_camera``), ``uyvy`` (bytes U Y0 V Y1; the
deprecated name ``yuv422``) and ``yuyv`` (Y0 U Y1 V; deprecated ``yuv422_yuy2``), whose
width must be even.  The OpenCV type names ``8UC1`` (= mono8), ``8UC3`` (= bgr8, the
cv_bridge convention), ``8UC4`` (= bgra8) and ``16UC1`` (= mono16) are accepted as
aliases.  The 4:2:0 / 4:4:4 layouts ``nv21`` and ``nv24`` are not (their row layout is not
described by ``step``); such a message is refused with the list of supported encodings.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import cv2
import numpy as np

#: Default cap on width * height of a decoded image (about 33 Mpx, 8K UHD = 7680x4320).
DEFAULT_MAX_PIXELS = 7680 * 4320
#: Default cap on the byte size of a CompressedImage payload (64 MiB).
DEFAULT_MAX_COMPRESSED_BYTES = 64 * 1024 * 1024


class ImageDecodeError(ValueError):
    """A message could not be turned into an image; ``str(error)`` says why."""


@dataclass(frozen=True)
class _Encoding:
    """Layout of one raw encoding: numpy item type, channels and conversion to BGR."""

    dtype: np.dtype
    channels: int
    to_bgr: int | None  # cv2 colour conversion code, None = already grey or BGR


_U8, _U16 = np.dtype(np.uint8), np.dtype(np.uint16)


def _bayer_code(pattern: str) -> int:
    """OpenCV's demosaicing code for an image_encodings Bayer pattern (top-left 2x2 block).

    OpenCV >= 4.5.4 names the codes by that block (``COLOR_BayerRGGB2BGR``); older builds
    only by the second row's two middle pixels (RGGB -> ``COLOR_BayerBG2BGR``), the same
    values.
    """
    legacy = {'RGGB': 'BG', 'BGGR': 'RG', 'GBRG': 'GR', 'GRBG': 'GB'}[pattern]
    return getattr(cv2, f'COLOR_Bayer{pattern}2BGR', None) or \
        getattr(cv2, f'COLOR_Bayer{legacy}2BGR')


_ENCODINGS: dict[str, _Encoding] = {
    'rgb8': _Encoding(_U8, 3, cv2.COLOR_RGB2BGR),
    'bgr8': _Encoding(_U8, 3, None),
    'rgba8': _Encoding(_U8, 4, cv2.COLOR_RGBA2BGR),
    'bgra8': _Encoding(_U8, 4, cv2.COLOR_BGRA2BGR),
    'mono8': _Encoding(_U8, 1, None),
    'mono16': _Encoding(_U16, 1, None),
    'rgb16': _Encoding(_U16, 3, cv2.COLOR_RGB2BGR),
    'bgr16': _Encoding(_U16, 3, None),
    'rgba16': _Encoding(_U16, 4, cv2.COLOR_RGBA2BGR),
    'bgra16': _Encoding(_U16, 4, cv2.COLOR_BGRA2BGR),
    'uyvy': _Encoding(_U8, 2, cv2.COLOR_YUV2BGR_UYVY),
    'yuyv': _Encoding(_U8, 2, cv2.COLOR_YUV2BGR_YUY2),
    **{f'bayer_{p.lower()}{bits}': _Encoding(dtype, 1, _bayer_code(p))
       for p in ('RGGB', 'BGGR', 'GBRG', 'GRBG') for bits, dtype in ((8, _U8), (16, _U16))},
}
_ALIASES = {'8UC1': 'mono8', '8UC3': 'bgr8', '8UC4': 'bgra8', '16UC1': 'mono16',
            'yuv422': 'uyvy', 'yuv422_yuy2': 'yuyv'}
#: Encodings of two pixels per 4-byte group (their width must be even).
_PAIRED = ('uyvy', 'yuyv')
#: Encodings that are a colour mosaic of one channel (demosaiced, at least 2x2 pixels).
_MOSAIC = tuple(name for name in _ENCODINGS if name.startswith('bayer_'))

#: Encodings :func:`decode_image` accepts (canonical names and aliases).
SUPPORTED_ENCODINGS = tuple(_ENCODINGS) + tuple(_ALIASES)


def canonical_encoding(encoding: str) -> str:
    """Return the canonical name of a supported encoding (``'8UC3'`` -> ``'bgr8'``).

    Raises
    ------
    ImageDecodeError
        When the encoding is not supported.
    """
    name = _ALIASES.get(encoding, encoding)
    if name not in _ENCODINGS:
        raise ImageDecodeError(
            f'unknown encoding {encoding!r} (supported: {", ".join(SUPPORTED_ENCODINGS)})')
    return name


def _buffer(data) -> np.ndarray:
    """Return the message payload as a 1-D uint8 array, a view when possible."""
    if isinstance(data, np.ndarray):
        return data.reshape(-1).view(np.uint8) if data.dtype.itemsize == 1 else \
            np.frombuffer(data.tobytes(), np.uint8)
    try:
        return np.frombuffer(data, np.uint8)
    except TypeError:  # a list of ints, as some hand-made messages carry
        try:
            return np.asarray(data, dtype=np.uint8).reshape(-1)
        except (TypeError, ValueError, OverflowError) as exc:
            raise ImageDecodeError(f'data is not a byte sequence: {exc}') from None


def decode_image(msg, max_pixels: int = DEFAULT_MAX_PIXELS) -> tuple[np.ndarray, str]:
    """Return the pixels of a sensor_msgs/Image as an array in the message's channel order.

    Parameters
    ----------
    msg : sensor_msgs/Image-like
        Any object with the Image fields.
    max_pixels : int
        Largest accepted ``width * height``; larger images are refused before any
        allocation (a corrupt header must not make the node allocate gigabytes).

    Returns
    -------
    pixels : (H, W) or (H, W, C) array
        uint8 or native-endian uint16; a read-only view of ``msg.data`` unless a byte
        swap was needed.
    encoding : str
        The canonical encoding name.

    Raises
    ------
    ImageDecodeError
        Unknown encoding, zero or too large dimensions, ``step`` smaller than one row,
        or ``data`` shorter than ``height * step``.
    """
    encoding = canonical_encoding(str(msg.encoding))
    layout = _ENCODINGS[encoding]
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    if height <= 0 or width <= 0:
        raise ImageDecodeError(f'empty image: {width}x{height}')
    if height * width > max_pixels:
        raise ImageDecodeError(
            f'image {width}x{height} has more than max_pixels={max_pixels} pixels')
    if encoding in _PAIRED and width % 2:
        raise ImageDecodeError(f'{encoding} needs an even width, got {width}')
    if encoding in _MOSAIC and (width < 2 or height < 2):
        raise ImageDecodeError(f'a {encoding} mosaic needs 2x2 pixels, got {width}x{height}')
    row_bytes = width * layout.channels * layout.dtype.itemsize
    if step < row_bytes:
        raise ImageDecodeError(
            f'step {step} is smaller than width*bytes_per_pixel = {row_bytes} ({encoding})')
    buf = _buffer(msg.data)
    if buf.size < height * step:
        raise ImageDecodeError(
            f'data has {buf.size} bytes, height*step needs {height * step}')
    rows = buf[:height * step].reshape(height, step)[:, :row_bytes]  # strided view
    if layout.dtype.itemsize > 1:
        order = '>' if int(msg.is_bigendian) else '<'
        rows = rows.view(layout.dtype.newbyteorder(order))
        if not rows.dtype.isnative:
            rows = rows.astype(layout.dtype)  # the byte swap: the only copy
    shape = (height, width) if layout.channels == 1 else (height, width, layout.channels)
    return rows.reshape(shape), encoding


def to_pipeline_image(pixels: np.ndarray, encoding: str) -> np.ndarray:
    """Convert decoded pixels to what the core pipeline takes: grey (H, W) or BGR (H, W, 3).

    The result is C-contiguous; grey and ``bgr8`` input without row padding is returned
    without a copy.  Bayer mosaics and YUV 4:2:2 become BGR (uint8, or uint16 for the
    16-bit mosaics and colours).
    """
    layout = _ENCODINGS[canonical_encoding(encoding)]
    if layout.to_bgr is not None:
        return cv2.cvtColor(np.ascontiguousarray(pixels), layout.to_bgr)
    return np.ascontiguousarray(pixels)


def image_msg_to_bgr(msg, max_pixels: int = DEFAULT_MAX_PIXELS) -> np.ndarray:
    """Decode a sensor_msgs/Image to a pipeline image (grey or BGR); see :func:`decode_image`."""
    pixels, encoding = decode_image(msg, max_pixels)
    return to_pipeline_image(pixels, encoding)


def _peek_size(data: np.ndarray) -> tuple[int, int] | None:
    """Return ``(width, height)`` from a PNG or JPEG header without decoding, or None.

    Used to refuse a decompression bomb before ``cv2.imdecode`` allocates it.  JPEG: walk
    the marker segments (not the pixels) up to the first SOFn marker.
    """
    raw = data[:65536].tobytes()
    if raw[:8] == b'\x89PNG\r\n\x1a\n' and len(raw) >= 24:
        return int.from_bytes(raw[16:20], 'big'), int.from_bytes(raw[20:24], 'big')
    if raw[:2] != b'\xff\xd8':
        return None
    pos = 2
    while pos + 9 <= len(raw):
        if raw[pos] != 0xFF:
            return None
        marker = raw[pos + 1]
        if marker in (0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD,
                      0xCE, 0xCF):
            return int.from_bytes(raw[pos + 7:pos + 9], 'big'), \
                int.from_bytes(raw[pos + 5:pos + 7], 'big')
        pos += 2 + int.from_bytes(raw[pos + 2:pos + 4], 'big')
    return None


def decode_compressed(msg, max_pixels: int = DEFAULT_MAX_PIXELS,
                      max_bytes: int = DEFAULT_MAX_COMPRESSED_BYTES) -> np.ndarray:
    """Decode a sensor_msgs/CompressedImage (JPEG, PNG, ...) to grey (H, W) or BGR (H, W, 3).

    ``format`` is informational only (``'jpeg'``, ``'png'``, ``'bgr8; jpeg compressed
    bgr8'`` ...); the payload's own magic bytes decide, as ``cv2.imdecode`` does.  A 16-bit
    PNG stays uint16; colour with alpha drops the alpha.

    Raises
    ------
    ImageDecodeError
        Empty or too large payload, header dimensions above ``max_pixels``, or a payload
        OpenCV cannot decode (corrupt or truncated JPEG, unknown format).
    """
    buf = _buffer(msg.data)
    if buf.size == 0:
        raise ImageDecodeError('compressed image has no data')
    if buf.size > max_bytes:
        raise ImageDecodeError(f'compressed image of {buf.size} bytes > max_bytes={max_bytes}')
    size = _peek_size(buf)
    if size is not None and size[0] * size[1] > max_pixels:
        raise ImageDecodeError(
            f'compressed image {size[0]}x{size[1]} has more than max_pixels={max_pixels}')
    try:
        image = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    except cv2.error as exc:
        raise ImageDecodeError(f'cannot decode {msg.format!r} payload: {exc}') from None
    if image is None or image.size == 0:
        raise ImageDecodeError(
            f'cannot decode {str(msg.format)!r} payload of {buf.size} bytes (corrupt?)')
    if image.shape[0] * image.shape[1] > max_pixels:
        raise ImageDecodeError(
            f'decoded image {image.shape[1]}x{image.shape[0]} exceeds max_pixels')
    if image.ndim == 3 and image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    elif image.ndim == 3 and image.shape[2] == 1:
        image = image[:, :, 0]
    return image


def encoding_for(array: np.ndarray) -> str:
    """Return the natural encoding of an array: mono8/mono16 for (H, W), bgr8/bgra8 else."""
    channels = 1 if array.ndim == 2 else array.shape[2]
    kinds = {(np.uint8, 1): 'mono8', (np.uint16, 1): 'mono16',
             (np.uint8, 3): 'bgr8', (np.uint8, 4): 'bgra8'}
    try:
        return kinds[(array.dtype.type, channels)]
    except KeyError:
        raise ValueError(
            f'no image encoding for a {array.dtype} array of shape {array.shape}') from None


def image_fields(array: np.ndarray, encoding: str | None = None) -> dict:
    """Return the sensor_msgs/Image fields (except ``header``) for an array.

    ``data`` is ``bytes`` (``array.tobytes()``): assigning bytes to an rclpy message costs
    about 1 ms for 640x480x3, assigning the ndarray about 60 ms.  rosbags messages want a
    1-D uint8 array instead: ``np.frombuffer(fields['data'], np.uint8)``.

    Parameters
    ----------
    array : (H, W) or (H, W, C) uint8 / uint16 array
    encoding : str, optional
        Defaults to :func:`encoding_for`; must agree with the array's dtype and channels.
    """
    if array.ndim not in (2, 3) or array.shape[0] == 0 or array.shape[1] == 0:
        raise ValueError(f'cannot make an image of shape {array.shape}')
    encoding = canonical_encoding(encoding) if encoding else encoding_for(array)
    layout = _ENCODINGS[encoding]
    channels = 1 if array.ndim == 2 else array.shape[2]
    if channels != layout.channels or array.dtype != layout.dtype:
        raise ValueError(f'a {array.dtype} array with {channels} channels is not {encoding}')
    array = np.ascontiguousarray(array)
    return {
        'height': int(array.shape[0]),
        'width': int(array.shape[1]),
        'encoding': encoding,
        'is_bigendian': int(sys.byteorder == 'big' and array.dtype.itemsize > 1),
        'step': int(array.shape[1] * channels * array.dtype.itemsize),
        'data': array.tobytes(),
    }


def fill_image(msg, array: np.ndarray, encoding: str | None = None):
    """Set the Image fields of ``msg`` (an rclpy Image) from ``array`` and return ``msg``."""
    for name, value in image_fields(array, encoding).items():
        setattr(msg, name, value)
    return msg
