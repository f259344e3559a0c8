"""Start-up of the real node executables: the ready line, and bad parameters (ROS_DOMAIN_ID 64).

The executables are the installed launchers ``<prefix>/lib/bendpath_ros/<exe>`` that
``ros2 run`` runs.  A bad start-up parameter must end the process with one FATAL log line
naming the parameter and the reason, exit status 1 and no Python traceback; a node that
started logs one INFO line saying what it subscribes and publishes.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from nodes_harness import ros_env

DOMAIN = 64


def executable(exe: str) -> str:
    path = Path(sys.prefix) / 'lib' / 'bendpath_ros' / exe
    assert path.is_file(), f'{path} missing: run the tests on the installed package (make)'
    return str(path)


BAD = [
    ('perceive', 'method:=bogus',
     "invalid start-up parameters: method='bogus' is not 'bending', 'forest' or 'auto'"),
    ('perceive', 'qos_depth:=500',
     "invalid start-up parameter 'qos_depth': 500 is outside its range [1, 100]"),
    ('perceive', 'qos_depth:=abc',
     "invalid start-up parameter 'qos_depth': 'abc' is a string, expected an integer"),
    ('perceive', 'min_evidence:=[1, 2]',
     "invalid start-up parameter 'min_evidence': [1, 2] is a list of integers, "
     'expected a float'),
    ('perceive', 'pipeline_config:=/nonexistent/pipeline.yaml',
     "invalid start-up parameter 'pipeline_config': /nonexistent/pipeline.yaml: cannot "
     'read: No such file or directory'),
    ('advise', 'cruise_speed:=5.0',
     'invalid start-up parameters: cruise_speed=5.0 is outside [min_speed=0.0, '
     'max_speed=1.0]'),
    ('advise', 'mode:=bogus', "mode='bogus' is not 'advisory' or 'filter'"),
    ('advise', 'tick_rate:=fast',
     "invalid start-up parameter 'tick_rate': 'fast' is a string, expected a float"),
]


@pytest.mark.parametrize(('exe', 'param', 'reason'), BAD,
                         ids=[f'{e} {p}' for e, p, _ in BAD])
def test_a_bad_start_up_parameter_is_one_fatal_line_and_status_1(tmp_path, exe, param,
                                                                 reason):
    done = subprocess.run([executable(exe), '--ros-args', '-p', param],
                          env=ros_env(tmp_path, DOMAIN), capture_output=True, text=True,
                          timeout=60)
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == 1, (done.stdout, done.stderr)
    assert len(lines) == 1 and '[FATAL]' in lines[0] and f'[{exe}]' in lines[0], lines
    assert reason in lines[0] and lines[0].endswith('; not started'), lines[0]
    assert 'Traceback' not in done.stdout + done.stderr


def ready_line(tmp_path, exe: str, args: list[str]) -> str:
    """Start ``exe``, wait for its ready line, SIGINT it (status 0); return the line."""
    log = tmp_path / f'{exe}.log'
    with log.open('w') as out:
        proc = subprocess.Popen([executable(exe), '--ros-args', *args],
                                env=ros_env(tmp_path, DOMAIN), stdout=out,
                                stderr=subprocess.STDOUT)
        try:
            deadline = time.monotonic() + 60
            while 'ready:' not in log.read_text():
                assert proc.poll() is None, log.read_text()
                assert time.monotonic() < deadline, log.read_text()
                time.sleep(0.1)
            proc.send_signal(signal.SIGINT)
            assert proc.wait(30) == 0, log.read_text()
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)
    lines = [line for line in log.read_text().splitlines() if 'ready:' in line]
    assert len(lines) == 1, lines
    return lines[0]


def test_perceive_says_when_it_is_ready_with_resolved_topics_method_and_qos(tmp_path):
    line = ready_line(tmp_path, 'perceive', [
        '-r', '__ns:=/r1', '-r', 'image:=/robot/cam/image_raw', '-p', 'method:=forest',
        '-p', 'qos_reliability:=reliable', '-p', 'min_evidence:=1'])  # an int for a float
    assert '[INFO]' in line and '[r1.perceive]' in line
    assert ('ready: subscribes /robot/cam/image_raw (Image), /robot/cam/camera_info '
            '(CameraInfo); publishes /r1/bendpath/mask (Image), /r1/bendpath/surfaces '
            '(MarkerArray), /r1/bendpath/slope (Vector3Stamped), /r1/bendpath/overlay '
            '(Image), /diagnostics (DiagnosticArray); method forest; input QoS reliable, '
            'depth 1') in line


def test_advise_says_when_it_is_ready(tmp_path):
    line = ready_line(tmp_path, 'advise', ['-p', 'mode:=filter'])
    assert ('[advise]: ready: subscribes /bendpath/slope (Vector3Stamped), /cmd_vel '
            '(Twist); publishes /cmd_vel_advice (Twist), /bendpath/motion (String), '
            '/diagnostics (DiagnosticArray); mode filter; input QoS reliable, depth 10') in line


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason='needs two CPUs')
def test_perceive_runs_auto_in_two_threads_when_told_to(tmp_path):
    default = ready_line(tmp_path, 'perceive', [])
    assert not line_says_two_threads(default)
    assert '; the mask stage only while the mask is subscribed (lazy_mask)' in default
    assert line_says_two_threads(
        ready_line(tmp_path, 'perceive', ['-p', 'parallel_methods:=true']))
    assert not line_says_two_threads(ready_line(
        tmp_path, 'perceive', ['-p', 'parallel_methods:=true', '-p', 'workers:=2']))


def line_says_two_threads(line: str) -> bool:
    return line.endswith('; auto in two threads')
