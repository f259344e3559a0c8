"""``bendpath bag make|info|play|process``: image bags in and out of the pipeline.

``make`` and ``process`` never start ROS (no DDS); ``play`` publishes with real rclpy.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from bendpath_ros.cli._args import positive_int

DESCRIPTION = """\
Work with rosbag2 bags (a directory with metadata.yaml and MCAP or sqlite3 storage) and
bare .mcap files holding camera images (sensor_msgs/Image or CompressedImage).

  make     images folder / video file / synthetic drive -> image bag (+ truth.csv)
  info     topics, counts, duration, storage, truth
  play     publish the image topic with rclpy at the bag's timing, after subscribers match
  process  run perception and the speed advisor offline: output bag + per-frame CSV
"""


def register(subparsers, name: str, summary: str) -> None:
    """Add ``bendpath bag`` and its subcommands to ``subparsers``."""
    parser = subparsers.add_parser(name, help=summary, description=DESCRIPTION,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest='bag_command', metavar='SUBCOMMAND', required=True)

    make = sub.add_parser('make', help='make an image bag from images, a video or the '
                          'synthetic drive', description=_run_make.__doc__)
    source = make.add_mutually_exclusive_group(required=True)
    source.add_argument('--images', type=Path, metavar='DIR', help='folder of images '
                        '(sorted by file name)')
    source.add_argument('--video', type=Path, metavar='FILE', help='video file (OpenCV)')
    source.add_argument('--synthetic', type=int, metavar='N', help='N frames of the '
                        'synthetic drive: flat, up, flat, down, bend left, bend right')
    make.add_argument('out', type=Path, help='bag directory to create')
    make.add_argument('--rate', type=float, default=None, metavar='HZ',
                      help='frame rate of the stamps (default: the video rate, else 10)')
    make.add_argument('--compressed', choices=('jpeg', 'png'), default=None,
                      help='write sensor_msgs/CompressedImage instead of Image')
    make.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap',
                      help='storage plugin (default mcap; sqlite3 writes .db3)')
    make.add_argument('--topic', default='/image', help='image topic (default /image)')
    make.add_argument('--frame-id', default='camera_optical_frame',
                      help='header.frame_id (default camera_optical_frame)')
    make.add_argument('--max-frames', type=int, default=None, help='stop after N frames')
    make.add_argument('--width', type=int, default=640, help='synthetic: image width')
    make.add_argument('--height', type=int, default=480, help='synthetic: image height')
    make.add_argument('--seed', type=int, default=0, help='synthetic: appearance seed')
    make.add_argument('--force', action='store_true', help='replace an existing bag')
    make.set_defaults(func=_run_make)

    info = sub.add_parser('info', help='describe a bag', description=_run_info.__doc__)
    info.add_argument('bag', type=Path)
    info.set_defaults(func=_run_info)

    play = sub.add_parser('play', help='publish the image topic with rclpy',
                          description=_run_play.__doc__)
    play.add_argument('bag', type=Path)
    play.add_argument('--topic', default=None, help='image topic of the bag when it has '
                      'several')
    play.add_argument('--rate', type=float, default=1.0,
                      help='timing factor: 2 plays twice as fast, 0 as fast as possible')
    play.add_argument('--publish-as', default=None, metavar='TOPIC',
                      help='topic to publish on (default image or image/compressed, '
                      'relative so ROS_NAMESPACE / remapping apply)')
    play.add_argument('--wait-subscribers', type=int, default=1, metavar='N',
                      help='wait until N subscribers matched before playing (default 1; '
                      '0 = do not wait)')
    play.add_argument('--wait-timeout', type=float, default=60.0, metavar='S',
                      help='give up waiting for subscribers after S seconds')
    play.set_defaults(func=_run_play)

    process = sub.add_parser('process', help='run perception and advice offline',
                             description=_run_process.__doc__)
    process.add_argument('bag', type=Path)
    process.add_argument('--out', type=Path, required=True,
                         help='output bag directory (MCAP)')
    process.add_argument('--topic', default=None, help='image topic of the bag when it has '
                         'several')
    process.add_argument('--csv', type=Path, default=None,
                         help='per-frame CSV (default OUT/frames.csv)')
    process.add_argument('--perceive-params', type=Path, default=None, metavar='YAML',
                         help='perceive parameters (ROS params file, as config/perceive.yaml)')
    process.add_argument('--advise-params', type=Path, default=None, metavar='YAML',
                         help='advise parameters (ROS params file, as config/advise.yaml)')
    process.add_argument('--pipeline-config', default=None, metavar='YAML',
                         help="pipeline file (as config/pipeline.yaml; overrides the "
                         "perceive params file's pipeline_config)")
    process.add_argument('--no-overlay', action='store_true',
                         help='do not write bendpath/overlay')
    process.add_argument('--no-mask', action='store_true',
                         help='write only bendpath/slope, the advice and the CSV: the frames '
                         'run what the slope needs (method auto: its bending method), the '
                         'same slopes and advice in less time')
    process.add_argument('--force', action='store_true', help='replace an existing OUT')
    process.add_argument('--jobs', type=positive_int, default=1, metavar='N',
                         help='processes running the pipeline (default 1); the outputs are '
                         'the same, in bag order, faster on a machine with N cores')
    process.set_defaults(func=_run_process)


def _error(message: str) -> int:
    print(f'bendpath bag: error: {message}', file=sys.stderr)
    return 1


def _run_make(args) -> int:
    """Make an image bag (MCAP by default) and, for the synthetic drive, its truth.csv."""
    from bendpath_ros.bags import make
    from bendpath_ros.bags.reader import BagError
    try:
        if args.images is not None:
            frames, rate = make.frames_from_folder(args.images), args.rate or 10.0
        elif args.video is not None:
            frames = make.frames_from_video(args.video)
            rate = args.rate or make.video_rate(args.video) or 10.0
        else:
            if args.synthetic < 1:
                return _error('--synthetic needs at least 1 frame')
            frames = make.frames_from_synthetic(args.synthetic, args.width, args.height,
                                                args.seed)
            rate = args.rate or 10.0
        summary = make.make_bag(frames, args.out, rate_hz=rate, topic=args.topic,
                                frame_id=args.frame_id, compressed=args.compressed,
                                storage=args.storage, max_frames=args.max_frames,
                                overwrite=args.force)
    except (BagError, ValueError) as err:
        return _error(str(err))
    print(f'wrote {summary.bag}: {summary.frames} x {summary.msgtype} '
          f'{summary.size[0]}x{summary.size[1]} on {summary.topic} at {summary.rate_hz:g} Hz'
          + (f'; truth {summary.truth}' if summary.truth else ''))
    return 0


def _run_info(args) -> int:
    """Print a bag's storage, duration, topics and whether it has truth."""
    from bendpath_ros.bags.reader import BagError, ImageBag
    from bendpath_ros.bags.truth import read_truth, truth_path
    try:
        bag = ImageBag(args.bag, pick=False)
    except BagError as err:
        return _error(str(err))
    try:
        bag.select(None)
    except BagError as err:
        print(f'note: {err}')
    topics, image_topic = bag.topics, bag.topic
    print(f'bag:      {bag.path}')
    print(f'storage:  {bag.storage}')
    print(f'duration: {bag.duration_ns / 1e9:.3f} s from {bag.start_ns / 1e9:.3f} s')
    for t in topics:
        mark = '  <- image topic' if t.name == image_topic else ''
        print(f'topic:    {t.name}  {t.msgtype}  {t.count} msgs{mark}')
    truth = read_truth(args.bag)
    print(f'truth:    {truth_path(args.bag)} ({len(truth)} rows)' if truth else 'truth:    none')
    if bag.damaged:
        print(f'DAMAGED:  {bag.open_error}; {bag.count} intact message(s) on {bag.topic}')
        return 1
    return 0


def _run_play(args) -> int:
    """Publish a bag's image topic with rclpy at its timing, after subscribers matched.

    The raw CDR bytes of the bag are published (header stamps unchanged).  Use
    ``ROS_DOMAIN_ID`` / ``ROS_AUTOMATIC_DISCOVERY_RANGE`` as for any ROS 2 process.
    """
    import rclpy
    from rclpy.duration import Duration

    from bendpath_ros.bags.reader import BagError, ImageBag
    from bendpath_ros.replay.player import BagPlayer

    if args.rate < 0:
        return _error('--rate must be >= 0')
    try:
        bag = ImageBag(args.bag, args.topic)
    except BagError as err:
        return _error(str(err))
    rclpy.init()
    node = rclpy.create_node('bendpath_bag_play')
    try:
        player = BagPlayer(node, bag, args.publish_as)
        name = player.publisher.topic_name
        if args.wait_subscribers > 0:
            print(f'waiting for {args.wait_subscribers} subscriber(s) on {name} ...',
                  flush=True)
            if not player.wait_for_subscribers(args.wait_subscribers, args.wait_timeout):
                return _error(f'no {args.wait_subscribers} subscriber(s) on {name} within '
                              f'{args.wait_timeout:g} s')
        print(f'playing {len(bag)} messages of {bag.topic} on {name} at x{args.rate:g}',
              flush=True)
        result = player.play(rate=args.rate)
        # reliable publisher: do not exit before the subscribers have the last messages
        player.publisher.wait_for_all_acked(Duration(seconds=5))
        print(f'published {result.published} messages')
        if result.error is not None:
            return _error(str(result.error))
        return 0
    except KeyboardInterrupt:
        return 130
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _run_process(args) -> int:
    """Run perception and the advisor over a bag offline (no DDS, deterministic).

    Writes OUT as an MCAP rosbag2 bag with every output topic of the live nodes, stamped
    with the input stamps, and a per-frame CSV.  A truncated or corrupt input keeps what
    was processed, names the file and the last good message, and exits with status 1.
    """
    from bendpath_ros.bags.process import ProcessOptions, process_bag
    from bendpath_ros.bags.reader import BagCorruptError, BagError
    from bendpath_ros.workers import BrokenProcessPool
    options = ProcessOptions(topic=args.topic, perceive_params=args.perceive_params,
                             advise_params=args.advise_params,
                             overlay=not args.no_overlay, mask=not args.no_mask,
                             overwrite=args.force,
                             csv_path=args.csv, jobs=args.jobs, perceive_overrides=(
                                 {} if args.pipeline_config is None
                                 else {'pipeline_config': args.pipeline_config}))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always', UserWarning)
        try:
            summary = process_bag(args.bag, args.out, options)
        except BagCorruptError as err:
            print(f'kept {err.count} processed frame(s) in {args.out}', file=sys.stderr)
            return _error(str(err))
        except (BagError, ValueError) as err:
            return _error(str(err))
        except BrokenProcessPool as err:
            return _error(f'a worker process died ({err}); {args.out} holds the frames '
                          'before it')
        finally:
            for w in caught:      # e.g. a params-file name the node does not have
                print(f'bendpath bag: warning: {w.message}', file=sys.stderr)
    print(summary.describe())
    return 0
