"""Bag I/O: make -> read round trips, bare MCAP files, truncated and corrupt bags."""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader

from bendpath_ros.bags.make import SourceFrame, frames_from_folder, make_bag, stamp_ns
from bendpath_ros.bags.reader import (
    COMPRESSED_TYPE,
    IMAGE_TYPE,
    BagCorruptError,
    BagError,
    ImageBag,
    cdr_header_stamp_ns,
    deserialize,
    header_stamp_ns,
)
from bendpath_ros.bags.truth import TruthRow, read_truth, truth_path, write_truth
from bendpath_ros.bags.writer import BagWriter
from bendpath_ros.cli.main import main as cli_main
from bendpath_ros.messages.image_codec import decode_compressed, image_msg_to_bgr

START = 1_600_000_000 * 10**9


def frame(index: int, width: int = 96, height: int = 64) -> np.ndarray:
    """Return a deterministic BGR test card: gradients, a square placed by ``index``."""
    y, x = np.mgrid[0:height, 0:width]
    image = np.stack([(x * 255 // width), (y * 255 // height),
                      np.full_like(x, (index * 37) % 256)], axis=-1).astype(np.uint8)
    image[10:20, 5 + 3 * index:15 + 3 * index] = (255, 255, 255)
    return image


def frames(n: int, **kw):
    return [SourceFrame(frame(i, **kw), f'f{i}') for i in range(n)]


def decode(message):
    msg = deserialize(message)
    if message.msgtype == COMPRESSED_TYPE:
        return msg, decode_compressed(msg)
    return msg, image_msg_to_bgr(msg)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
@pytest.mark.parametrize('compressed', [None, 'png', 'jpeg'])
def test_make_then_read_round_trip(tmp_path, storage, compressed):
    bag_dir = tmp_path / 'bag'
    summary = make_bag(frames(6), bag_dir, rate_hz=15.0, compressed=compressed,
                       storage=storage, start_ns=START, frame_id='cam_optical')
    assert summary.frames == 6 and summary.truth is None  # no truth known: none written
    suffix = '.mcap' if storage == 'mcap' else '.db3'
    assert (bag_dir / 'metadata.yaml').is_file()
    assert len(list(bag_dir.glob(f'*{suffix}'))) == 1
    bag = ImageBag(bag_dir)
    assert bag.topic == '/image' and len(bag) == 6 and not bag.damaged
    assert bag.msgtype == (IMAGE_TYPE if compressed is None else COMPRESSED_TYPE)
    messages = list(bag)
    assert [m.index for m in messages] == list(range(6))
    for i, message in enumerate(messages):
        expected_stamp = START + round(i * 1e9 / 15.0)
        msg, image = decode(message)
        assert message.log_time_ns == expected_stamp == header_stamp_ns(msg)
        assert cdr_header_stamp_ns(message.rawdata) == expected_stamp
        assert msg.header.frame_id == 'cam_optical'
        assert image.shape == (64, 96, 3)
        error = np.abs(image.astype(int) - frame(i).astype(int))
        if compressed == 'jpeg':
            assert error.mean() < 4.0
        else:
            assert error.max() == 0
        # the square of frame i is where frame i put it, not where a neighbour did
        assert image[15, 6 + 3 * i:14 + 3 * i].min() > 200


def test_images_folder_grey_and_16_bit(tmp_path):
    folder = tmp_path / 'images'
    folder.mkdir()
    grey = frame(0)[:, :, 1]
    deep = (frame(1)[:, :, 0].astype(np.uint16) * 257)
    cv2.imwrite(str(folder / 'a.png'), grey)
    cv2.imwrite(str(folder / 'b.png'), deep)
    (folder / 'notes.txt').write_text('not an image')
    make_bag(frames_from_folder(folder), tmp_path / 'bag', rate_hz=2.0)
    first, second = [decode(m) for m in ImageBag(tmp_path / 'bag')]
    assert first[0].encoding == 'mono8' and np.array_equal(first[1], grey)
    assert second[0].encoding == 'mono16' and np.array_equal(second[1], deep)


def test_bare_mcap_file_reads_like_the_directory(tmp_path):
    make_bag(frames(4), tmp_path / 'bag', rate_hz=10.0, start_ns=START)
    bare = tmp_path / 'single.mcap'
    shutil.copy(tmp_path / 'bag' / 'bag.mcap', bare)
    from_dir = list(ImageBag(tmp_path / 'bag'))
    from_file = list(ImageBag(bare))
    assert [m.rawdata for m in from_file] == [m.rawdata for m in from_dir]
    assert [m.log_time_ns for m in from_file] == [stamp_ns(i, 10.0, START) for i in range(4)]


def test_topic_choice_when_several_image_topics(tmp_path):
    make_bag(frames(2), tmp_path / 'one', rate_hz=10.0)
    two = tmp_path / 'two'
    with BagWriter(two) as writer:
        for message in ImageBag(tmp_path / 'one'):
            writer.write_raw('/front/image', message.log_time_ns, message.msgtype,
                             message.rawdata)
            writer.write_raw('/rear/image', message.log_time_ns + 1, message.msgtype,
                             message.rawdata)
            writer.write_raw('/speed', message.log_time_ns, 'std_msgs/msg/String',
                             b'\x00\x01\x00\x00\x02\x00\x00\x00a\x00')
    with pytest.raises(BagError, match='several image topics.*--topic'):
        ImageBag(two)
    assert len(ImageBag(two, topic='/rear/image')) == 2
    assert ImageBag(two, topic='front/image').topic == '/front/image'
    with pytest.raises(BagError, match='not an image type'):
        ImageBag(two, topic='/speed')
    with pytest.raises(BagError, match="no topic '/nope'"):
        ImageBag(two, topic='/nope')


def _truncate(src: Path, dst: Path, fraction: float) -> None:
    data = src.read_bytes()
    dst.write_bytes(data[:int(len(data) * fraction)])


def _big_bag(tmp_path: Path, n: int = 24) -> Path:
    """Make a bag with several MCAP chunks (rosbags closes a chunk after 1 MiB)."""
    make_bag(frames(n, width=640, height=480), tmp_path / 'big', rate_hz=10.0,
             start_ns=START)
    return tmp_path / 'big'


def test_truncated_mcap_names_file_and_last_good_message(tmp_path):
    bag_dir = _big_bag(tmp_path)
    # a bag directory whose storage file was cut off (recorder killed mid-write)
    storage = bag_dir / 'big.mcap'
    _truncate(storage, tmp_path / 'cut.mcap', 0.6)
    shutil.copy(tmp_path / 'cut.mcap', storage)
    for path, named in ((bag_dir, storage), (tmp_path / 'cut.mcap', tmp_path / 'cut.mcap')):
        bag = ImageBag(path)
        assert bag.damaged
        good = []
        with pytest.raises(BagCorruptError) as info:
            for message in bag:
                good.append(message)
        err = info.value
        assert 0 < len(good) < 24 and err.count == len(good)
        assert err.last_good == good[-1] and err.last_good.index == len(good) - 1
        assert err.path == named
        assert str(named) in str(err)
        assert f'message #{len(good) - 1}' in str(err)
        assert str(good[-1].log_time_ns) in str(err)
        # what was read is intact: stamps continue without a gap
        assert [m.log_time_ns for m in good] == [stamp_ns(i, 10.0, START)
                                                 for i in range(len(good))]


def test_corrupt_chunk_names_file_and_last_good_message(tmp_path):
    bag_dir = _big_bag(tmp_path)
    storage = bag_dir / 'big.mcap'
    with open(storage, 'rb') as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    assert len(chunks) >= 3
    data = bytearray(storage.read_bytes())
    offset = chunks[2].chunk_start_offset
    data[offset + 40:offset + 60] = b'\xff' * 20  # inside the third chunk's records
    storage.write_bytes(bytes(data))
    good = []
    with pytest.raises(BagCorruptError) as info:
        for message in ImageBag(bag_dir):
            good.append(message)
    err = info.value
    assert 0 < len(good) < 24 and err.last_good == good[-1]
    assert str(storage) in str(err) and f'message #{len(good) - 1}' in str(err)


def test_missing_and_unknown_inputs_fail_clearly(tmp_path):
    with pytest.raises(BagError, match='no such bag'):
        ImageBag(tmp_path / 'absent')
    junk = tmp_path / 'junk.mcap'
    junk.write_bytes(b'not an mcap file at all')
    with pytest.raises(BagError, match='junk.mcap'):
        list(ImageBag(junk))


def test_truth_csv_round_trip_and_location(tmp_path):
    make_bag(frames(3), tmp_path / 'bag', rate_hz=10.0, start_ns=START)
    rows = [TruthRow(i, stamp_ns(i, 10.0, START), s, m, g)
            for i, (s, m, g) in enumerate([(0.0, 'maintain', 'flat'),
                                           (0.14, 'accelerate', 'up'), (None, None, '')])]
    path = write_truth(tmp_path / 'bag', rows)
    assert path == tmp_path / 'bag' / 'truth.csv' == truth_path(tmp_path / 'bag')
    assert truth_path(tmp_path / 'x.mcap') == tmp_path / 'x.truth.csv'
    back = read_truth(tmp_path / 'bag')
    assert [back[r.stamp_ns] for r in rows] == rows
    assert len(ImageBag(tmp_path / 'bag')) == 3  # the extra file does not disturb readers


def test_cli_make_and_info(tmp_path, capsys):
    folder = tmp_path / 'images'
    folder.mkdir()
    for i in range(3):
        cv2.imwrite(str(folder / f'{i:03d}.png'), frame(i))
    out = tmp_path / 'bag'
    assert cli_main(['bag', 'make', '--images', str(folder), str(out), '--rate', '5',
                     '--compressed', 'png', '--storage', 'sqlite3']) == 0
    assert 'wrote' in capsys.readouterr().out
    assert cli_main(['bag', 'make', '--images', str(folder), str(out)]) == 1
    assert 'exists already' in capsys.readouterr().err
    assert cli_main(['bag', 'info', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'sensor_msgs/msg/CompressedImage  3 msgs  <- image topic' in text
    assert 'duration: 0.400 s' in text


def test_truncated_sqlite3_bag_names_the_db3_file(tmp_path):
    make_bag(frames(12, width=320, height=240), tmp_path / 'bag', rate_hz=10.0,
             storage='sqlite3')
    storage = tmp_path / 'bag' / 'bag.db3'
    _truncate(storage, tmp_path / 'cut.db3', 0.5)
    shutil.copy(tmp_path / 'cut.db3', storage)
    # sqlite3 refuses a truncated file as a whole: nothing is readable, and the error
    # says which file and that no message could be read
    with pytest.raises(BagCorruptError) as info:
        list(ImageBag(tmp_path / 'bag'))
    assert info.value.path == storage and info.value.count == 0
    assert str(storage) in str(info.value) and 'before its first image message' in str(
        info.value)


def test_video_file_to_bag_at_its_own_rate(tmp_path, capsys):
    video = tmp_path / 'drive.avi'
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*'MJPG'), 12.0, (96, 64))
    for i in range(9):
        writer.write(frame(i))
    writer.release()
    assert cli_main(['bag', 'make', '--video', str(video), str(tmp_path / 'bag')]) == 0
    messages = list(ImageBag(tmp_path / 'bag'))
    assert len(messages) == 9
    assert [m.log_time_ns - messages[0].log_time_ns for m in messages] == \
        [round(i * 1e9 / 12.0) for i in range(9)]
    for i, message in enumerate(messages):  # MJPG is lossy; the square still moves
        _, image = decode(message)
        assert image[15, 6 + 3 * i:14 + 3 * i].mean() > 180
    assert cli_main(['bag', 'info', str(tmp_path / 'bag')]) == 0
    assert 'rosbag2 directory, mcap storage' in capsys.readouterr().out
