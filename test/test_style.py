"""Style and layering checks over the whole package, as ROS 2 package templates run them.

ament_flake8 and ament_pep257 are replaced by ruff with the equivalent rule sets
(``ruff.toml``); the layering rule of the project is checked on the import graph.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / 'bendpath_ros'
ROS_MODULES = ('rclpy', 'sensor_msgs', 'geometry_msgs', 'std_msgs', 'visualization_msgs',
               'diagnostic_msgs', 'builtin_interfaces', 'rosbags', 'mcap')


def test_ruff_is_clean():
    """flake8 + pep257 equivalents over the package, tests, launch files and setup.py."""
    ruff = Path(sys.executable).parent / 'ruff'
    result = subprocess.run(
        [str(ruff), 'check', '--no-cache', 'bendpath_ros', 'test', 'launch', 'setup.py'],
        cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr


def imported_modules(path: Path) -> set[str]:
    """Top-level names of every module ``path`` imports."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def test_core_imports_nothing_of_ros_or_upper_layers():
    """The core is ROS-free and knows nothing of the nodes, the CLI, bags or evaluation."""
    offenders = []
    for path in sorted((PACKAGE / 'core').rglob('*.py')):
        for name in imported_modules(path):
            top = name.split('.')[0]
            upper = name.startswith(('bendpath_ros.nodes', 'bendpath_ros.cli',
                                     'bendpath_ros.bags', 'bendpath_ros.evaluation'))
            if top in ROS_MODULES or upper:
                offenders.append(f'{path.relative_to(REPO)} imports {name}')
    assert not offenders, '\n'.join(offenders)


def test_cli_help_lists_every_registered_command():
    """``bendpath --help`` runs and names every subcommand registered in the CLI."""
    from bendpath_ros.cli.main import COMMANDS
    exe = Path(sys.executable).parent / 'bendpath'
    result = subprocess.run([str(exe), '--help'], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert 'usage: bendpath' in result.stdout
    for name in COMMANDS:
        assert name in result.stdout


def test_the_readme_parameter_tables_are_the_generated_ones():
    """README's perceive / advise tables are docs/parameters.md's (the nodes' declarations)."""
    from bendpath_ros.nodes.config_files import HEADERS, render_markdown
    text = (REPO / 'README.md').read_text()
    for node in HEADERS:
        assert f'#### {node}\n\n{render_markdown(node)}' in text, (
            f"README.md's {node} table is stale: paste python -m "
            'bendpath_ros.nodes.config_files --markdown')


def test_parameter_reference_is_in_sync_with_the_code():
    """docs/parameters.md lists exactly what the nodes declare (regenerate it if not)."""
    from bendpath_ros.nodes.config_files import HEADERS, render_markdown
    text = (REPO / 'docs' / 'parameters.md').read_text()
    for node in HEADERS:
        assert f'### {node}\n\n{render_markdown(node)}' in text, (
            'docs/parameters.md is stale: python -m bendpath_ros.nodes.config_files '
            '--markdown')
