"""Experiment configuration files and provenance metadata (ROS-free parts of the experiments)."""

from __future__ import annotations

import hashlib
import subprocess
from pathlib import Path

import pytest
import yaml

from whisker_bringup.experiments import evans2010, lepora2012, provenance
from whisker_bringup.experiments.config import ConfigError, load_experiment_config, merge
from whisker_sim.config import RobotConfig, load_robot_config

ROOT = Path(__file__).resolve().parents[3]


def test_shipped_configs_load_and_quick_is_a_subset() -> None:
    full = load_experiment_config('lepora2012', 'full')
    quick = load_experiment_config('lepora2012', 'quick')
    assert full['sweep']['whisks'] == 404 and full['sweep']['speed'] == 0.0005
    assert quick['objects'] == full['objects'] and len(full['objects']) == 6
    assert quick['sweep']['whisks'] < full['sweep']['whisks']
    # 404 whisks at 2 Hz and 0.5 mm/s: 202 s, 101 mm, i.e. 0.25 mm per whisk.
    start, end, duration = lepora2012.sweep_geometry(full, [0.0, 0.0, 0.0], 0.0)
    assert duration == pytest.approx(202.0)
    assert (end - start).tolist() == pytest.approx([-0.101, 0.0, 0.0])
    runs = lepora2012.plan_runs(full)
    assert len(runs) == 12 and len({r.params['seed'] for r in runs}) == 12
    test_runs = [r for r in runs if r.params['role'] == 'test']
    assert all(r.params['start_shift'] == 0.000125 for r in test_runs)
    thresholds = lepora2012.threshold_list(full['evaluation']['thresholds'])
    assert len(thresholds) == 19 and thresholds[0] == 0.05 and thresholds[-1] == 0.95


def test_evans_grid_matches_the_paper_and_shards_cover_it_once() -> None:
    full = load_experiment_config('evans2010', 'full')
    grid = evans2010.trial_grid(full)
    assert len(grid.radial_distances) == 101 and len(grid.speeds) == 26 and len(grid) == 10504
    assert grid.speeds[1] - grid.speeds[0] == pytest.approx(0.0072)
    runs = evans2010.plan_runs(full)
    assert sum(r.params['count'] for r in runs) == 10504 and len(runs) == 104
    quick = evans2010.plan_runs(load_experiment_config('evans2010', 'quick'))
    assert sum(r.params['count'] for r in quick) == 11 * 6 * 2 * 2


def test_seed_override_and_unknown_keys(tmp_path: Path) -> None:
    assert load_experiment_config('lepora2012', 'quick', overrides={'seed': 7})['seed'] == 7
    bad = tmp_path / 'lepora2012.yaml'
    data = yaml.safe_load((ROOT / 'src/whisker_bringup/config/experiments/lepora2012.yaml').read_text())
    data['variants']['quick']['sweep']['wisks'] = 3
    bad.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=r"lepora2012.yaml \(variant quick\): unknown key 'sweep.wisks'"):
        load_experiment_config('lepora2012', 'quick', path=bad)
    with pytest.raises(ConfigError, match="no variant 'huge'"):
        load_experiment_config('lepora2012', 'huge')
    with pytest.raises(ConfigError, match="'sweep' must be a mapping"):
        merge({'sweep': {'a': 1}}, {'sweep': 3}, source='x')


def test_run_metadata_carries_seed_config_and_code_version() -> None:
    config = load_experiment_config('lepora2012', 'quick')
    robot = load_robot_config()
    meta = provenance.run_metadata(
        experiment='lepora2012',
        variant='quick',
        run='train_x',
        seed=12,
        config=config,
        run_params={'object': 'x'},
        robot_config=robot,
    )
    assert meta['seed'] == '12'
    assert RobotConfig.from_dict(yaml.safe_load(meta['robot_config'])) == robot  # the description, read back
    assert meta['robot_config_sha256'] == hashlib.sha256(meta['robot_config'].encode()).hexdigest()
    assert robot.source not in meta['robot_config']  # where the file was is not part of it
    assert yaml.safe_load(meta['config']) == config
    assert meta['config_sha256'] == hashlib.sha256(meta['config'].encode()).hexdigest()

    def git(*args: str) -> str:
        return subprocess.run(['git', *args], cwd=ROOT, capture_output=True, text=True).stdout.strip()

    assert meta['code_commit'] == git('rev-parse', 'HEAD')
    assert meta['code_version'] == git('describe', '--always', '--dirty', '--tags')
    assert meta['code_dirty'] in ('true', 'false')
    assert all(isinstance(v, str) for v in meta.values())


def test_graph_descriptions_name_only_nodes_the_graph_starts():
    from whisker_bringup.graph import available_graphs, load_graph

    for name in available_graphs():
        graph = load_graph(name)
        executables = {node.executable for node in graph.nodes}
        if 'template classifier' in graph.description.split(';')[0]:
            assert 'template_classifier' in executables, (name, graph.description)
