"""Every output message of one frame, as rclpy messages, without a node.

:func:`build_outputs` is what the ``perceive`` node publishes and what ``bendpath bag
process`` writes, so both give identical messages.  The messages serialise with
``rclpy.serialization.serialize_message``.  Message content is decided in
:mod:`bendpath_ros.messages.builders`; this module only fills rclpy classes.

Topics (relative names, see ``design.md``):

=====================  =================================  ======================================
topic                  type                               content
=====================  =================================  ======================================
``bendpath/mask``      sensor_msgs/Image ``mono8``        label ids 0-5, input size
``bendpath/surfaces``  visualization_msgs/MarkerArray     see ``messages.builders``
``bendpath/slope``     geometry_msgs/Vector3Stamped       x = G rad, y = confidence, z = raw G
``bendpath/overlay``   sensor_msgs/Image ``bgr8``         labels over the image (when enabled)
=====================  =================================  ======================================

Every message carries a copy of the input image's header (stamp and frame_id).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point, Vector3Stamped
from sensor_msgs.msg import Image
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from bendpath_ros.core.session import FrameResult
from bendpath_ros.core.types import SceneUnderstanding
from bendpath_ros.messages.builders import (
    MarkerContent,
    label_overlay,
    slope_vector,
    surface_markers,
)
from bendpath_ros.messages.image_codec import fill_image

TOPIC_MASK = 'bendpath/mask'
TOPIC_SURFACES = 'bendpath/surfaces'
TOPIC_SLOPE = 'bendpath/slope'
TOPIC_OVERLAY = 'bendpath/overlay'
#: The outputs of a method's mask stage, not of its slope (``perceive``'s ``lazy_mask``,
#: ``bendpath bag process --no-mask``).
MASK_TOPICS = (TOPIC_MASK, TOPIC_SURFACES, TOPIC_OVERLAY)


@dataclass(frozen=True)
class OutputConfig:
    """What :func:`build_outputs` produces."""

    publish_overlay: bool = field(default=True, metadata={
        'description': 'publish bendpath/overlay (bgr8 labels over the image)'})
    overlay_alpha: float = field(default=0.45, metadata={
        'description': 'overlay: weight of the label colours', 'range': (0.0, 1.0)})
    marker_line_width: float = field(default=0.02, metadata={
        'description': 'surfaces: outline width, units of the depth D', 'range': (0.0, 1.0)})
    marker_text_height: float = field(default=0.08, metadata={
        'description': 'surfaces: label text height, units of the depth D',
        'range': (0.0, 1.0)})


def copy_header(header) -> Header:
    """Return a new rclpy Header with the stamp and frame_id of ``header`` (any Header-like)."""
    return Header(stamp=Time(sec=int(header.stamp.sec), nanosec=int(header.stamp.nanosec)),
                  frame_id=str(header.frame_id))


def _marker(content: MarkerContent, header: Header) -> Marker:
    marker = Marker(header=header, ns=content.ns, id=content.id, type=content.type,
                    action=content.action, text=content.text, lifetime=Duration())
    marker.pose.orientation.w = 1.0
    marker.pose.position.x, marker.pose.position.y, marker.pose.position.z = \
        content.position
    marker.scale.x, marker.scale.y, marker.scale.z = content.scale
    marker.color = ColorRGBA(r=float(content.color[0]), g=float(content.color[1]),
                             b=float(content.color[2]), a=float(content.color[3]))
    marker.points = [Point(x=x, y=y, z=z) for x, y, z in content.points.tolist()]
    return marker


def surfaces_message(scene: SceneUnderstanding, header, config: OutputConfig) -> MarkerArray:
    """Return the ``bendpath/surfaces`` MarkerArray of one frame."""
    head = copy_header(header)
    return MarkerArray(markers=[
        _marker(c, head) for c in surface_markers(scene, config.marker_line_width,
                                                  config.marker_text_height)])


def build_outputs(result: FrameResult | SceneUnderstanding, header,
                  config: OutputConfig | None = None,
                  image: np.ndarray | None = None) -> dict:
    """Return ``{topic: rclpy message}`` of every output of one frame.

    Parameters
    ----------
    result : FrameResult or SceneUnderstanding
        A session result (smoothed slope) or a bare pipeline result (its own slope).
    header : std_msgs/Header-like
        The input image's header; every message gets a copy.
    config : OutputConfig
    image : (H, W) or (H, W, 3) array, optional
        The input image (grey or BGR) for the overlay; no overlay without it.
    """
    config = config or OutputConfig()
    if isinstance(result, FrameResult):
        scene, slope, confidence = result.scene, result.slope_rad, result.confidence
    else:
        scene, slope, confidence = result, result.slope_rad, result.confidence
    out: dict = {}
    out[TOPIC_MASK] = fill_image(Image(header=copy_header(header)),
                                 np.ascontiguousarray(scene.mask, dtype=np.uint8), 'mono8')
    out[TOPIC_SURFACES] = surfaces_message(scene, header, config)
    x, y, z = slope_vector(slope, confidence, scene.slope_rad)
    vec = Vector3Stamped(header=copy_header(header))
    vec.vector.x, vec.vector.y, vec.vector.z = x, y, z
    out[TOPIC_SLOPE] = vec
    if config.publish_overlay and image is not None:
        out[TOPIC_OVERLAY] = fill_image(Image(header=copy_header(header)),
                                        render_overlay(image, scene, config), 'bgr8')
    return out


def render_overlay(image: np.ndarray, scene: SceneUnderstanding,
                   config: OutputConfig) -> np.ndarray:
    """Return the overlay (H, W, 3) uint8 BGR: ``core.render.overlay`` when present."""
    try:
        from bendpath_ros.core.render import overlay
    except ImportError:  # the renderer is optional: plain label colours then
        return label_overlay(image, scene.mask, config.overlay_alpha)
    return np.ascontiguousarray(overlay(image, scene, alpha=config.overlay_alpha),
                                dtype=np.uint8)
