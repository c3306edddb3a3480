"""Package files through the ament index: the executables `ros2 run` starts, installed shares."""

import os

import pytest

from whisker_common.package_files import config_file, installed_share, load_defaults, package_executable


def test_executable_and_share_come_from_the_ament_index():
    sim = package_executable('whisker_sim', 'sim')
    assert sim.is_file() and os.access(sim, os.X_OK)
    assert sim.parent.name == 'whisker_sim' and sim.parents[1].name == 'lib'
    share = installed_share('whisker_interfaces')
    assert (share / 'package.xml').is_file() and any((share / 'msg').glob('*.msg'))
    assert str(sim.parents[2]) in os.environ['AMENT_PREFIX_PATH'].split(os.pathsep)


def test_unknown_package_or_executable_is_one_clear_error():
    with pytest.raises(FileNotFoundError, match='package no_such_pkg is not in the ament index'):
        package_executable('no_such_pkg', 'sim')
    with pytest.raises(FileNotFoundError, match='package no_such_pkg is not in the ament index'):
        installed_share('no_such_pkg')
    with pytest.raises(FileNotFoundError, match=r'package whisker_sim \(.*\) has no executable no_such_exe'):
        package_executable('whisker_sim', 'no_such_exe')


def test_without_the_environment_the_error_says_to_source_env_sh(monkeypatch):
    monkeypatch.delenv('AMENT_PREFIX_PATH')
    with pytest.raises(FileNotFoundError, match='source env.sh first'):
        package_executable('whisker_sim', 'sim')
    with pytest.raises(FileNotFoundError, match='source env.sh first'):
        installed_share('whisker_interfaces')


def test_config_files_and_defaults():
    assert config_file('whisker_sim', 'robot.yaml').name == 'robot.yaml'
    with pytest.raises(FileNotFoundError, match='config file not found'):
        config_file('whisker_sim', 'missing.yaml')
    assert 'samples_per_message' in load_defaults('whisker_sim', 'sim')
