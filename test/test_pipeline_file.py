"""The pipeline file (``pipeline_config``): loading, defaults and every refusal."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from bendpath_ros.cli.main import main
from bendpath_ros.nodes.pipeline_file import (
    PipelineFileError,
    default_config,
    load_pipeline_config,
)


def write(tmp_path, text: str):
    path = tmp_path / 'pipeline.yaml'
    path.write_text(text)
    return path


def test_no_file_is_the_built_in_config():
    assert load_pipeline_config(None) == load_pipeline_config('') == default_config()


def test_a_file_sets_nested_fields_and_keeps_the_rest(tmp_path):
    config = load_pipeline_config(write(tmp_path, (
        'lines:\n  max_side: 320\n  min_length: 5\n'    # an integer for a float
        'fusion:\n  bending_gate: 0.3\n')))
    assert (config.lines.max_side, config.lines.min_length, config.fusion.bending_gate) == \
        (320, 5.0, 0.3)
    assert isinstance(config.lines.min_length, float)
    assert config.slope == default_config().slope
    assert load_pipeline_config(write(tmp_path, '# only comments\n')) == default_config()


@pytest.mark.parametrize(('text', 'reason'), [
    ('lines:\n  max_sid: 320\n',
     "no such field 'lines.max_sid' (did you mean 'lines.max_side'?)"),
    ('lines:\n  max_side: big\n', "lines.max_side: 'big' is a string, expected an integer"),
    ('lines:\n  max_side: 5\n', 'lines.max_side: 5 is outside its range [32, 8192]'),
    ('lines:\n  max_side: 320.5\n', 'lines.max_side: 320.5 is a float, expected an integer'),
    ('- 1\n', 'not a pipeline file (top level is not a map)'),
    ('lines: [1\n', 'not a YAML file'),
    ('forest:\n  colour:\n    seed_rows: [0.5]\n',
     'forest.colour.seed_rows: expected 2 values, got 1'),
    ('forest:\n  colour:\n    spill_rows: [0.4, 0.2]\n',
     'spill_rows must be (lo, hi) with 0 <= lo < hi <= 1, got (0.4, 0.2)'),
], ids=['unknown', 'type', 'range', 'float for int', 'list', 'yaml', 'tuple length',
        'band order'])
def test_a_bad_file_names_the_file_and_the_field(tmp_path, text, reason):
    path = write(tmp_path, text)
    with pytest.raises(PipelineFileError) as info:
        load_pipeline_config(path)
    assert str(info.value).startswith(f'{path}: ') and reason in str(info.value), info.value


def test_a_list_of_any_length_sets_a_variable_length_field(tmp_path):
    for values in ([1.5], [3.0, 2.0, 1.0]):
        config = load_pipeline_config(write(
            tmp_path, f'forest:\n  colour:\n    spill_thresholds: {values}\n'))
        assert config.forest.colour.spill_thresholds == tuple(values)


def test_a_missing_file_is_refused(tmp_path):
    with pytest.raises(PipelineFileError, match='none.yaml: cannot read'):
        load_pipeline_config(tmp_path / 'none.yaml')


def test_segment_reads_the_same_file(tmp_path, monkeypatch, capsys):
    import bendpath_ros.core.pipeline as pipeline
    seen = []
    real = pipeline.understand

    def spy(image, method='auto', config=None):
        seen.append(config)
        return real(image, method=method, config=config)
    monkeypatch.setattr(pipeline, 'understand', spy)
    image = np.full((120, 160, 3), 128, np.uint8)
    cv2.line(image, (5, 110), (150, 10), (255, 255, 255), 2)
    cv2.imwrite(str(tmp_path / 'img.png'), image)
    path = write(tmp_path, 'lines:\n  max_segments: 50\n')
    out = tmp_path / 'r.json'
    assert main(['segment', str(tmp_path / 'img.png'), '--out', str(tmp_path / 'm'),
                 '--json', str(out), '--pipeline-config', str(path), '--focal', '150']) == 0
    assert (seen[0].lines.max_segments, seen[0].slope.focal_px) == (50, 150.0)
    assert json.loads(out.read_text())['img']['focal_px'] == 150.0
    bad = write(tmp_path, 'lines:\n  max_segments: -1\n')
    with pytest.raises(SystemExit) as exit_info:
        main(['segment', str(tmp_path / 'img.png'), '--out', str(tmp_path / 'm'),
              '--pipeline-config', str(bad)])
    assert exit_info.value.code == 2
    assert 'argument --pipeline-config: ' in capsys.readouterr().err
