"""Offscreen rendering (whisker_sim.rendering): real MuJoCo frames of both rigs, PNG and MP4 files.

Where no offscreen GL context can be made (no EGL or OSMesa library) the tests that draw are
skipped with the one-line reason ``gl_available`` gives; the camera and backend tests run anyway.
"""

from __future__ import annotations

import os
import subprocess
import sys

import mujoco  # after the repository's conftest chose the GL backend (rendering.choose_gl_backend)
import numpy as np
import pytest

from whisker_sim import rendering
from whisker_sim.model_builder import CAMERAS, build_model
from whisker_sim.simulator import WhiskerSimulator

GL_OK, GL_WHY = rendering.gl_available()
needs_gl = pytest.mark.skipif(not GL_OK, reason=f'no offscreen rendering: {GL_WHY}')

W, H = 320, 180
#: A frame with the scene in it varies much more than this (a blank or single-colour frame: ~0).
MIN_PIXEL_STD = 10.0
#: Mean absolute difference [grey levels of 255] between a retracted and a protracted row of
#: whiskers seen close up (measured 3.6; two renders of one state: 0).
MIN_WHISK_DIFFERENCE = 1.0


@pytest.fixture(scope='module')
def g1() -> WhiskerSimulator:
    return WhiskerSimulator(rig='g1', object_name='hemicylinder_50')


def test_backend_is_chosen_and_the_reason_is_one_line():
    assert os.environ.get('MUJOCO_GL') in ('egl', 'osmesa', 'glfw', 'glx', '', None)
    ok, why = rendering.gl_available()
    assert isinstance(ok, bool) and why and '\n' not in why
    # A fresh process: importing the module before mujoco chooses a headless backend (where GL works).
    env = {k: v for k, v in os.environ.items() if k not in ('MUJOCO_GL', 'PYOPENGL_PLATFORM', 'DISPLAY')}
    chosen = subprocess.run(
        [
            sys.executable,
            '-c',
            'import os, whisker_sim.rendering as r; print(r.choose_gl_backend(), os.environ.get("PYOPENGL_PLATFORM"))',
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    ).stdout.split()
    if GL_OK:
        assert chosen[0] in ('egl', 'osmesa') and chosen[1] == chosen[0]


@pytest.mark.parametrize('rig', ['g1', 'stage'])
def test_each_rig_has_its_named_cameras(rig):
    built = build_model(rig=rig)
    model = built.compile()
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
    assert names == list(CAMERAS[rig]) == built.cameras
    assert rendering.default_camera(model) == CAMERAS[rig][0]


@needs_gl
def test_g1_frames_from_every_camera_show_the_scene(g1):
    g1.reset()
    g1.step_samples(20)
    with rendering.SceneRenderer.for_simulator(g1, width=W, height=H) as renderer:
        assert renderer.camera == 'g1_overview'
        for camera in CAMERAS['g1']:
            renderer.camera = camera
            frame = renderer.render()
            assert frame.shape == (H, W, 3) and frame.dtype == np.uint8
            assert frame.std() > MIN_PIXEL_STD, camera
        with pytest.raises(ValueError, match='no camera'):
            renderer.camera = 'nowhere'


@needs_gl
def test_a_retracted_whisk_looks_different_from_a_protracted_one(g1):
    frames = {}
    with rendering.SceneRenderer.for_simulator(g1, width=W, height=H, camera='g1_whiskers') as renderer:
        for angle in (-0.4, 0.4):
            g1.reset()
            g1.set_whisk_angle(angle)
            g1.step_samples(250)  # the servos reach the angle within 0.1 s
            frames[angle] = renderer.render().astype(float)
        again = renderer.render().astype(float)
    assert np.abs(again - frames[0.4]).mean() == 0.0  # one state, one picture
    difference = np.abs(frames[0.4] - frames[-0.4]).mean()
    assert difference > MIN_WHISK_DIFFERENCE, difference


@needs_gl
def test_the_stage_rig_and_a_thicker_whisker(tmp_path):
    sim = WhiskerSimulator(rig='stage')
    thin = rendering.render_frame(sim, camera='stage_top', width=W, height=H, whisker_scale=1.0)
    thick = rendering.render_frame(sim, camera='stage_top', width=W, height=H, whisker_scale=4.0)
    assert thin.std() > MIN_PIXEL_STD
    # Whiskers are dark: drawn thicker, more of the frame is dark.
    assert (thick.mean(axis=2) < 60).sum() > 1.5 * (thin.mean(axis=2) < 60).sum()
    png = rendering.write_png(tmp_path / 'stills' / 'stage.png', thick)
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


@needs_gl
def test_video_writer_writes_an_mp4_and_a_gif(tmp_path, g1):
    g1.reset()
    with (
        rendering.SceneRenderer.for_simulator(g1, width=161, height=91) as renderer,
        rendering.VideoWriter(tmp_path / 'clip.mp4', fps=10) as video,
        rendering.VideoWriter(tmp_path / 'clip.gif', fps=10) as gif,
    ):
        for _ in range(5):
            g1.step_samples(20)
            frame = renderer.render()  # odd size: padded for H.264
            video.append(frame)
            gif.append(frame)
        with pytest.raises(ValueError, match='differs'):
            video.append(frame[:-1])
    assert video.format == 'mp4' and video.frames == 5
    data = video.path.read_bytes()
    assert data[4:8] == b'ftyp' and len(data) > 1000
    assert gif.path.suffix == '.gif' and gif.path.read_bytes()[:6] == b'GIF89a'
