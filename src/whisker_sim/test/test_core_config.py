"""robot.yaml loading and validation into the typed config: errors name the file and the key."""

import dataclasses

import pytest
import yaml

from whisker_sim.config import ConfigError, RobotConfig, as_robot_config, default_config_path, load_robot_config
from whisker_sim.model_builder import build_model
from whisker_sim.simulator import WhiskerSimulator

CONFIG = load_robot_config()


def test_default_config_lists_the_papers_objects():
    assert CONFIG.object_names('g1') == [
        'hemicylinder_30',
        'hemicylinder_40',
        'hemicylinder_50',
        'hemicylinder_60',
        'hemicylinder_70',
        'hemicylinder_80',
        'hemicylinder_45',
        'hemicylinder_55',
        'hemicylinder_65',
        'none',
    ]
    assert CONFIG.object_names('stage') == ['pole', 'none']
    assert CONFIG.g1_rig.whisker.lengths == (0.05, 0.08, 0.115, 0.16)
    assert CONFIG.default_object('g1') == 'hemicylinder_50' and CONFIG.default_object('stage') == 'pole'


def test_stage_limits_for_the_stage_controller():
    stage = CONFIG.stage_rig.stage
    assert stage.range_x[1] - stage.range_x[0] == pytest.approx(0.35)
    assert stage.range_y[1] - stage.range_y[0] == pytest.approx(0.65)
    assert stage.max_speed == pytest.approx(0.72)
    assert stage.repeatability == pytest.approx(1e-5)


def test_missing_file_names_the_path(tmp_path):
    path = tmp_path / 'nowhere' / 'robot.yaml'
    with pytest.raises(FileNotFoundError, match=str(path)):
        load_robot_config(path)
    with pytest.raises(FileNotFoundError, match=str(path)):
        WhiskerSimulator(path)


def test_unknown_object_names_it():
    with pytest.raises(ValueError, match='hemicylinder_35'):
        WhiskerSimulator(CONFIG, object_name='hemicylinder_35')
    with pytest.raises(ValueError, match="'pole'"):
        build_model(CONFIG, rig='g1', object_name='pole')
    with pytest.raises(ValueError, match='unknown rig'):
        build_model(CONFIG, rig='g2')


def test_bad_value_names_file_and_key(tmp_path):
    data = CONFIG.to_dict()
    data['g1_rig']['whisker']['youngs_modulus'] = '2.5e9'  # YAML 1.1 reads this as a string
    path = tmp_path / 'robot.yaml'
    path.write_text(yaml.safe_dump(data))
    expected = rf'{path}: g1_rig\.whisker\.youngs_modulus: must be a finite number'
    with pytest.raises(ConfigError, match=expected):
        load_robot_config(path)


def test_missing_key_and_inconsistent_values():
    data = CONFIG.to_dict()
    del data['stage_rig']['stage']['max_speed']
    with pytest.raises(ConfigError, match=r'stage_rig\.stage\.max_speed: missing'):
        RobotConfig.from_dict(data)
    with pytest.raises(ConfigError, match='simulation.timestep'):
        CONFIG.with_overrides({'simulation.timestep': 0.0003})  # does not divide 1 ms
    with pytest.raises(ConfigError, match='tip_radius'):
        CONFIG.with_overrides({'g1_rig.whisker.tip_radius': 0.001})
    with pytest.raises(ConfigError, match='unknown key'):
        CONFIG.with_overrides({'g1_rig.whisker.colour': 'red'})


def test_overrides_do_not_touch_the_original():
    changed = CONFIG.with_overrides({'simulation.segments': 12})
    assert changed.simulation.segments == 12
    assert CONFIG.simulation.segments == 10
    assert changed.source.endswith('(with overrides)')


def test_typed_config_is_the_file_frozen():
    raw = yaml.safe_load(default_config_path().read_text())
    assert CONFIG.to_dict() == raw  # every key of the file, nothing added
    assert RobotConfig.from_dict(raw) == CONFIG and as_robot_config(raw) == CONFIG
    assert as_robot_config(None) == CONFIG and as_robot_config(CONFIG) is CONFIG
    assert isinstance(CONFIG.simulation.segments, int) and isinstance(CONFIG.g1_rig.hall.gain[0], float)
    legacy = {**CONFIG.to_dict(), '_source': '/old/robot.yaml'}  # as dicts of earlier versions carried it
    assert RobotConfig.from_dict(legacy) == CONFIG and RobotConfig.from_dict(legacy).source == '/old/robot.yaml'
    with pytest.raises(dataclasses.FrozenInstanceError):
        CONFIG.g1_rig.head.max_rows = 3  # type: ignore[misc]
    assert CONFIG.stage_rig.follicle.joint_stiffness == CONFIG.stage_rig.follicle.stiffness
    rigid = CONFIG.with_overrides({'stage_rig.follicle.rigid': True})
    assert rigid.stage_rig.follicle.joint_stiffness is None


def test_unknown_keys_and_sections_are_refused():
    raw = CONFIG.to_dict()
    raw['g1_rig']['head']['colour'] = 'red'
    with pytest.raises(ConfigError, match=r'g1_rig\.head\.colour: unknown key; g1_rig\.head takes'):
        RobotConfig.from_dict(raw)
    raw = CONFIG.to_dict()
    raw['camera'] = {}
    with pytest.raises(ConfigError, match='camera: unknown section'):
        RobotConfig.from_dict(raw)
