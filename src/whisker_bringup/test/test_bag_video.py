"""A recorded bag rendered as a video (whisker_bringup.bag_video), on the committed reference bag.

The frames are drawn offscreen by MuJoCo; where no GL context can be made the rendering tests
are skipped with the reason ``whisker_sim.rendering.gl_available`` gives.
"""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from whisker_bringup import bag_video
from whisker_bringup.bag import BagError, BagWriter
from whisker_sim import rendering
from whisker_sim.model_builder import build_model, model_bytes
from whisker_sim.simulator import WhiskerSimulator

REFERENCE = Path(__file__).resolve().parents[3] / 'bags' / 'reference' / 'g1_hemicylinder_50'
GL_OK, GL_WHY = rendering.gl_available()
needs_gl = pytest.mark.skipif(not GL_OK, reason=f'no offscreen rendering: {GL_WHY}')
SMALL = dict(fps=10.0, width=160, height=90)


def test_the_scene_comes_from_the_bag():
    scene = bag_video.bag_scene(REFERENCE)
    assert (scene.rig, scene.object_name, scene.rows, scene.segments) == ('g1', 'hemicylinder_50', 1, 10)
    assert scene.variability is None  # recorded before the draws were stored: nominal
    assert bag_video.bag_scene(REFERENCE, object_name='hemicylinder_70').object_name == 'hemicylinder_70'


def test_the_published_draws_rebuild_the_session_model_exactly():
    sim = WhiskerSimulator(
        rig='g1', object_name='hemicylinder_60', variability='realistic', robot_seed=3, session_seed=17
    )
    variation = bag_video.model_variation(sim.describe_variability())
    rebuilt = build_model(rig='g1', object_name='hemicylinder_60', variation=variation)
    assert model_bytes(rebuilt.compile()) == model_bytes(sim.built.compile())


def test_a_bag_without_joint_states_names_the_topic(tmp_path):
    with BagWriter(tmp_path / 'no_joints') as writer:
        topic = writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        writer.write(topic, 1_000_000, b'\x00\x01\x00\x00' + bytes(8))
    with pytest.raises(BagError, match='whiskers/joint_states'):
        bag_video.bag_scene(tmp_path / 'no_joints')
    assert bag_video.main([str(tmp_path / 'no_joints'), '-o', str(tmp_path / 'x.mp4')]) == 1


@needs_gl
def test_render_a_second_of_the_reference_bag(tmp_path):
    shown = []
    result = bag_video.render_bag(
        REFERENCE,
        output=tmp_path / 'ref.mp4',
        duration_s=1.0,
        stills=2,
        progress=lambda done, total: shown.append((done, total)),
        **SMALL,
    )
    assert result.video == tmp_path / 'ref.mp4' and result.video.read_bytes()[4:8] == b'ftyp'
    assert result.frames == 11 and shown[-1] == (11, 11) and result.sim_seconds == pytest.approx(1.0)
    assert [p.parent.name for p in result.stills] == ['ref_frames'] * 2
    first, last = (iio.imread(p) for p in result.stills)
    assert first.shape == (90, 160, 3) and first.std() > 10.0
    assert bag_video.default_output(REFERENCE) == REFERENCE.parent / 'g1_hemicylinder_50.mp4'


@needs_gl
def test_frames_follow_the_recorded_whisks(tmp_path):
    """A frame at the start (before whisking) and one mid-protraction differ: joints come from the bag."""
    frames = []
    for start in (0.0, 0.45):
        result = bag_video.render_bag(
            REFERENCE,
            output=tmp_path / f'at_{start}.mp4',
            start_s=start,
            duration_s=0.0,
            stills=1,
            captions=False,
            camera='g1_whiskers',
            **SMALL,
        )
        assert result.frames == 1
        frames.append(iio.imread(result.stills[0]).astype(float))
    assert np.abs(frames[0] - frames[1]).mean() > 0.5


@needs_gl
def test_the_console_script(tmp_path, capsys):
    out = tmp_path / 'cli.mp4'
    assert (
        bag_video.main(
            [
                str(REFERENCE),
                '-o',
                str(out),
                '--duration',
                '0.3',
                '--fps',
                '10',
                '--width',
                '160',
                '--height',
                '90',
                '--stills',
                '0',
                '--camera',
                'g1_side',
            ]
        )
        == 0
    )
    assert out.is_file() and f'{out}: 4 frames' in capsys.readouterr().out
    assert bag_video.main([str(REFERENCE), '-o', str(out), '--camera', 'nowhere', '--duration', '0.1']) == 2
