"""Output messages of one frame (no DDS), parameter generation and the config files."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from nodes_harness import REPO
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from std_msgs.msg import Header

from bendpath_ros.core.mask_calibration import surface_probability
from bendpath_ros.core.session import FrameResult
from bendpath_ros.core.types import Label, SceneUnderstanding, Surface
from bendpath_ros.messages.builders import surface_markers
from bendpath_ros.nodes import config_files
from bendpath_ros.nodes.outputs import OutputConfig, build_outputs
from bendpath_ros.nodes.parameters import flatten, rebuild
from bendpath_ros.nodes.perceive import PerceiveConfig

QUAD = np.array([[-1.0, 1.0, 2.0], [1.0, 1.0, 2.0], [1.0, 0.8, 5.0], [-1.0, 0.8, 5.0]])
POLY = np.array([[0.0, 47.0], [63.0, 47.0], [40.0, 30.0], [20.0, 30.0]])


def scene() -> SceneUnderstanding:
    mask = np.zeros((48, 64), np.uint8)
    mask[30:] = Label.BENDING_SURFACE
    mask[:10] = Label.OVERHEAD
    surfaces = (
        Surface('bending', Label.BENDING_SURFACE, POLY, 0.05, QUAD, 120.0, 0.8),
        Surface('left', Label.LEFT_SIDE, np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 30.0]])),
        Surface('right', Label.RIGHT_SIDE, np.array([[np.nan, 0.0], [1.0, 1.0]])),
    )
    return SceneUnderstanding('bending', (48, 64), mask, surfaces, 0.05, 'accelerate', 0.8)


def header() -> Header:
    head = Header(frame_id='front_camera_optical')
    head.stamp.sec, head.stamp.nanosec = 1700000000, 999999999
    return head


def test_every_output_copies_the_header_and_has_the_image_size():
    image = np.full((48, 64, 3), 100, np.uint8)
    out = build_outputs(FrameResult(1.7e9, scene(), 0.04, 0.7, 12.0), header(),
                        OutputConfig(), image)
    assert sorted(out) == ['bendpath/mask', 'bendpath/overlay', 'bendpath/slope',
                           'bendpath/surfaces']
    heads = [out[t].header for t in ('bendpath/mask', 'bendpath/overlay', 'bendpath/slope')]
    heads += [m.header for m in out['bendpath/surfaces'].markers]
    assert all((h.stamp.sec, h.stamp.nanosec, h.frame_id)
               == (1700000000, 999999999, 'front_camera_optical') for h in heads)
    mask = out['bendpath/mask']
    assert (mask.height, mask.width, mask.encoding, mask.step) == (48, 64, 'mono8', 64)
    np.testing.assert_array_equal(np.frombuffer(mask.data, np.uint8).reshape(48, 64),
                                  scene().mask)
    overlay = out['bendpath/overlay']
    assert (overlay.height, overlay.width, overlay.encoding) == (48, 64, 'bgr8')
    slope = out['bendpath/slope'].vector
    assert (slope.x, slope.y, slope.z) == (0.04, 0.7, 0.05)  # smoothed, conf, raw


def test_no_overlay_when_disabled_and_nan_slope_without_evidence():
    bare = SceneUnderstanding('bending', (4, 4), np.zeros((4, 4), np.uint8))
    out = build_outputs(bare, header(), OutputConfig(publish_overlay=False),
                        np.zeros((4, 4), np.uint8))
    assert 'bendpath/overlay' not in out
    vec = out['bendpath/slope'].vector
    assert math.isnan(vec.x) and vec.y == 0.0 and math.isnan(vec.z)
    assert [m.action for m in out['bendpath/surfaces'].markers] == [3]  # DELETEALL only


def test_surface_markers_carry_quad_polygon_and_slope():
    markers = surface_markers(scene())
    by_ns = {(m.ns, m.id): m for m in markers[1:]}
    assert markers[0].action == 3
    tri = by_ns[('surface_quads', 0)]
    np.testing.assert_array_equal(tri.points, QUAD[[0, 1, 2, 0, 2, 3]])
    outline = by_ns[('surface_outlines', 0)].points
    np.testing.assert_array_equal(outline[[0, -1]], QUAD[[0, 0]])
    label = by_ns[('surface_labels', 0)]
    p = surface_probability('bending', 'bending', 0.8)   # the path surface's probability
    assert 0.0 <= p <= 1.0
    assert label.text == f'bending G=+2.9deg c={p:.2f}'
    np.testing.assert_allclose(label.position, QUAD.mean(axis=0))
    poly = by_ns[('image_polygons', 0)]
    np.testing.assert_array_equal(poly.points[:4, :2], POLY)
    assert poly.color[3] == 0.0 and (poly.points[:, 2] == 0).all()
    assert poly.text == (f'kind=bending label=2 slope_rad=0.0500 confidence={p:.2f} '
                         'score=0.80 support=120.0')
    assert ('image_polygons', 1) in by_ns and ('surface_quads', 1) not in by_ns
    side = by_ns[('image_polygons', 1)].text     # a side wall: no measured probability
    assert 'slope_rad=nan' in side and 'confidence=nan score=0.00' in side
    assert ('image_polygons', 2) not in by_ns  # non-finite polygon left out


def test_messages_serialise_and_read_back_with_rosbags():
    out = build_outputs(scene(), header(), OutputConfig(), np.zeros((48, 64, 3), np.uint8))
    store = get_typestore(Stores.ROS2_JAZZY)
    names = {'bendpath/mask': 'sensor_msgs/msg/Image',
             'bendpath/overlay': 'sensor_msgs/msg/Image',
             'bendpath/surfaces': 'visualization_msgs/msg/MarkerArray',
             'bendpath/slope': 'geometry_msgs/msg/Vector3Stamped'}
    for topic, msg in out.items():
        raw = serialize_message(msg)
        again = deserialize_message(raw, type(msg))
        assert type(again) is type(msg)
        back = store.deserialize_cdr(raw, names[topic])
        if topic == 'bendpath/surfaces':
            assert back.markers[1].ns == 'surface_quads'
            assert len(back.markers[1].points) == 6
        else:
            assert back.header.stamp.nanosec == 999999999


def test_flatten_and_rebuild_nested_configs():
    specs = {s.name: s for s in flatten(PerceiveConfig())}
    assert specs['qos_depth'].range == (1, 100) and specs['qos_depth'].type == 2
    assert specs['min_evidence'].type == 3 and specs['qos_reliability'].type == 4
    new = rebuild(PerceiveConfig(), {'min_evidence': 1, 'other': 5})
    assert new.min_evidence == 1.0 and isinstance(new.min_evidence, float)
    with pytest.raises(ValueError, match='qos_reliability'):
        rebuild(PerceiveConfig(), {'qos_reliability': 'sometimes'})
    with pytest.raises(ValueError, match='no input'):
        rebuild(PerceiveConfig(), {'subscribe_image': False})


def test_mixed_tuple_fields_round_trip_as_double_arrays():
    """(first, last, count) grids travel as ROS double arrays and come back typed."""
    from bendpath_ros.core.pipeline import PipelineConfig
    config = PipelineConfig()
    specs = {s.name: s for s in flatten(config)}
    grid = specs['forest.road_vp.grid_x']
    assert grid.type == 8 and all(isinstance(v, float) for v in grid.default)
    new = rebuild(config, {'forest.road_vp.grid_x': [0.2, 0.8, 16.0]})
    assert new.forest.road_vp.grid_x == (0.2, 0.8, 16)
    assert isinstance(new.forest.road_vp.grid_x[2], int)
    assert new.lines == config.lines


def _names(tree: dict, prefix: str = '') -> set[str]:
    out = set()
    for key, value in tree.items():
        name = f'{prefix}.{key}' if prefix else key
        out |= _names(value, name) if isinstance(value, dict) else {name}
    return out


@pytest.mark.parametrize('node', ['perceive', 'advise'])
def test_config_files_list_every_parameter_and_are_in_sync(node):
    """config/<node>.yaml lists exactly the node's parameters, as generated."""
    committed = (REPO / 'config' / f'{node}.yaml').read_text()
    hint = f'config/{node}.yaml is stale: python -m bendpath_ros.nodes.config_files config/'
    assert committed == config_files.render(node), hint
    params = yaml.safe_load(committed)['/**']['ros__parameters']
    assert _names(params) == {s.name for s in config_files.node_specs(node)}, hint
    assert not any(n.startswith('pipeline.') for n in _names(params))  # the file's now


def test_the_pipeline_file_lists_every_field_and_loads_to_the_defaults():
    """config/pipeline.yaml is generated, names every field and gives the built-in config."""
    from bendpath_ros.nodes import pipeline_file
    path = REPO / 'config' / 'pipeline.yaml'
    hint = 'config/pipeline.yaml is stale: python -m bendpath_ros.nodes.config_files config/'
    assert path.read_text() == pipeline_file.render(), hint
    assert _names(yaml.safe_load(path.read_text())) == \
        {s.name for s in pipeline_file.specs()}
    assert pipeline_file.load_pipeline_config(path) == pipeline_file.default_config()
