"""JSON output of the subcommands: the file is written, or the failure is named."""

import json

import cv2
import numpy as np

from bendpath_ros.cli._json import write_json
from bendpath_ros.cli.main import main


def test_write_json_round_trip_and_failure(tmp_path, capsys):
    assert write_json(tmp_path / 'a.json', {'x': [1, 2]}, 'vp')
    assert json.loads((tmp_path / 'a.json').read_text()) == {'x': [1, 2]}
    assert not write_json(tmp_path / 'missing' / 'a.json', {}, 'vp')
    assert 'bendpath vp: cannot write' in capsys.readouterr().err


def test_vp_and_segment_report_an_unwritable_json_file(tmp_path, capsys):
    image = np.full((48, 64, 3), 128, np.uint8)
    cv2.line(image, (5, 40), (60, 5), (255, 255, 255), 2)
    cv2.imwrite(str(tmp_path / 'img.png'), image)
    bad = str(tmp_path / 'missing' / 'out.json')
    assert main(['vp', str(tmp_path / 'img.png'), '--json', bad]) == 1
    assert main(['segment', str(tmp_path / 'img.png'), '--out', str(tmp_path / 'masks'),
                 '--json', bad]) == 1
    err = capsys.readouterr().err
    assert 'bendpath vp: cannot write' in err and 'bendpath segment: cannot write' in err
    assert (tmp_path / 'masks' / 'img.png').is_file()  # the masks are still written


def test_inputs_sharing_a_stem_get_folder_names_and_none_is_overwritten(tmp_path, capsys):
    # one image per folder (the <id>/rgb.jpg layout): outputs <id>_rgb, unique stems kept
    image = np.full((48, 64, 3), 128, np.uint8)
    cv2.line(image, (5, 40), (60, 5), (255, 255, 255), 2)
    for folder in ('id1', 'id2'):
        (tmp_path / folder).mkdir()
        cv2.imwrite(str(tmp_path / folder / 'rgb.png'), image)
    cv2.imwrite(str(tmp_path / 'solo.png'), image)
    inputs = [str(tmp_path / 'id1' / 'rgb.png'), str(tmp_path / 'id2' / 'rgb.png'),
              str(tmp_path / 'solo.png')]
    out, js, vp_js = tmp_path / 'masks', tmp_path / 'seg.json', tmp_path / 'vp.json'
    assert main(['segment', *inputs, '--out', str(out), '--json', str(js)]) == 0
    assert main(['vp', *inputs, '--json', str(vp_js)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ['id1_rgb.png', 'id2_rgb.png', 'solo.png']
    assert sorted(json.loads(js.read_text())) == ['id1_rgb', 'id2_rgb', 'solo']
    assert sorted(json.loads(vp_js.read_text())) == ['id1_rgb', 'id2_rgb', 'solo']
    assert 'overwritten' not in capsys.readouterr().err
    # the same file twice keeps its stem and is reported
    assert main(['vp', inputs[2], inputs[2], '--json', str(vp_js)]) == 0
    assert list(json.loads(vp_js.read_text())) == ['solo']
    assert 'seen before, overwritten' in capsys.readouterr().err


def test_segment_json_carries_every_cue_verdict_and_the_slope_confidence():
    import math

    from bendpath_ros.cli.segment import result_json
    from bendpath_ros.core.pipeline import understand
    from bendpath_ros.core.slope_cues.arbitrate import CUES
    from bendpath_ros.core.synthetic import SceneSpec, render_scene

    # a +8 deg section from 7 m on: the outline's profile reads it
    r = understand(render_scene(SceneSpec(slope_rad=math.radians(8.0), slope_start_m=7.0)
                                ).image, 'auto')
    entry = json.loads(json.dumps(result_json(r)))
    assert set(entry['verdicts']) == set(CUES)
    outline = entry['verdicts']['outline']
    assert outline['kind'] == 'slope' and outline['source'] == entry['slope_source']
    assert math.isclose(outline['slope'], entry['slope']) and entry['motion'] == 'accelerate'
    assert entry['confidence'] == r.slope_confidence and 0.5 <= entry['confidence'] <= 1.0
    assert entry['work_scale'] == [1.0, 1.0]                # a sharp 640x480 frame
    assert all(v['kind'] in ('slope', 'crest', 'level', 'none')
               for v in entry['verdicts'].values())
    # the mask's confidence is the calibrated probability read from the method's score
    from bendpath_ros.core.mask_calibration import mask_probability
    assert entry['mask_score'] == r.confidence
    assert entry['mask_confidence'] == mask_probability('auto', r.confidence)
    assert 0.0 <= entry['mask_confidence'] <= 1.0
    # each path surface's confidence is its probability, side and overhead ones have none
    from bendpath_ros.core.mask_calibration import PATH_KINDS, surface_probability
    kinds = [s['kind'] for s in entry['surfaces']]
    assert 'road' in kinds or 'floor' in kinds
    for s, surface in zip(entry['surfaces'], r.surfaces, strict=True):
        assert s['score'] == surface.confidence
        if s['kind'] in PATH_KINDS:
            assert s['confidence'] == surface_probability('auto', s['kind'],
                                                          surface.confidence)
            assert 0.0 <= s['confidence'] <= 1.0
        else:
            assert s['confidence'] is None


def _without_timings(entry: dict) -> dict:
    return {k: v for k, v in entry.items() if k != 'timings_ms'}


def test_segment_jobs_give_the_same_outputs_and_report_a_bad_input(tmp_path, capsys):
    from bendpath_ros.core.synthetic import SceneSpec, generate_sequence
    names = []
    for k, scene in enumerate(generate_sequence(5, seed=2, base=SceneSpec(
            width=320, height=240, seed=2))):
        cv2.imwrite(str(tmp_path / f'f{k}.png'), scene.image)
        names.append(f'f{k}')
    (tmp_path / 'broken.png').write_bytes(b'not an image')
    inputs = [str(tmp_path / f'{n}.png') for n in names[:2]] + [str(tmp_path / 'broken.png')] \
        + [str(tmp_path / f'{n}.png') for n in names[2:]]
    outs = {}
    for jobs in (1, 2):
        out, js = tmp_path / f'out{jobs}', tmp_path / f'seg{jobs}.json'
        assert main(['segment', *inputs, '--out', str(out), '--json', str(js),
                     '--jobs', str(jobs)]) == 1          # the broken file
        assert 'broken.png' in capsys.readouterr().err
        outs[jobs] = (json.loads(js.read_text()),
                      {n: cv2.imread(str(out / f'{n}.png'), cv2.IMREAD_UNCHANGED) for n in names})
    (json1, masks1), (json2, masks2) = outs[1], outs[2]
    assert list(json1) == list(json2) == names              # input order, broken left out
    assert {n: _without_timings(e) for n, e in json1.items()} == \
        {n: _without_timings(e) for n, e in json2.items()}
    assert all(np.array_equal(masks1[n], masks2[n]) for n in names)
