"""Offscreen pictures of the simulated robot: frames as RGB arrays, PNG stills, MP4 videos.

ROS-free. :class:`SceneRenderer` draws a MuJoCo model and its state (a
:class:`~whisker_sim.simulator.WhiskerSimulator`'s ``model``/``data``, or any model the builder
made) with ``mujoco.Renderer`` into an offscreen framebuffer, from one of the rig's named
cameras (``model_builder.CAMERAS``: ``g1_side``, ``g1_overview``, ``g1_whiskers``,
``stage_overview``, ``stage_top``). No window and no display are needed.

The GL backend: MuJoCo picks its OpenGL platform from ``MUJOCO_GL`` once, when ``mujoco`` is
first imported. Importing this module first (it imports ``mujoco`` only when a frame is
rendered) sets ``MUJOCO_GL`` to ``egl`` where an EGL library with a vendor (Mesa, NVIDIA) is
installed, else to ``osmesa`` where OSMesa is, unless the variable is set already; the test
suite's conftest does the same before any test imports ``mujoco``. :func:`gl_available` says
whether a context can actually be made, and if not why, in one line, so a caller can say why
there is no video and carry on (``scripts/bootstrap.sh`` installs Mesa's EGL and OSMesa where
it can).

Whiskers are 0.25-2 mm thick: a whole rig in a few hundred pixels would draw them thinner than
a pixel, so the renderer draws whisker geoms ``whisker_scale`` times thicker (the picture
only: nothing in the model changes).

Writing: :func:`write_png` (imageio, PNG) and :class:`VideoWriter` (MP4, H.264, through the
ffmpeg binary that ``imageio-ffmpeg`` ships; an animated GIF where that is missing).
"""

from __future__ import annotations

import ctypes
import glob
import os
import sys
import warnings
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from whisker_common.closing import ClosedOnExit

if TYPE_CHECKING:
    import mujoco

    from whisker_sim.simulator import WhiskerSimulator

__all__ = [
    'SceneRenderer',
    'VideoWriter',
    'choose_gl_backend',
    'default_camera',
    'gl_available',
    'render_frame',
    'write_png',
]

#: Offscreen GL backends in the order tried, with the shared libraries each one loads.
_BACKEND_LIBRARIES = {
    'egl': ('libEGL.so.1', 'libEGL.so'),
    'osmesa': ('libOSMesa.so.8', 'libOSMesa.so.6', 'libOSMesa.so'),
}
_HEADLESS = ('egl', 'osmesa')
_EGL_VENDOR_DIRS = ('/usr/share/glvnd/egl_vendor.d', '/etc/glvnd/egl_vendor.d')


def _loadable(names: tuple[str, ...]) -> bool:
    for name in names:
        try:
            ctypes.CDLL(name)
            return True
        except OSError:
            continue
    return False


def _egl_has_vendor() -> bool:
    """Whether libglvnd's EGL finds a vendor library (Mesa's or NVIDIA's) to dispatch to."""
    if os.environ.get('__EGL_VENDOR_LIBRARY_FILENAMES') or os.environ.get('__EGL_VENDOR_LIBRARY_DIRS'):
        return True
    return any(glob.glob(os.path.join(d, '*.json')) for d in _EGL_VENDOR_DIRS)


def choose_gl_backend() -> str:
    """Set ``MUJOCO_GL`` for offscreen rendering if it is unset and ``mujoco`` is not imported yet.

    Returns the backend in force: the value of ``MUJOCO_GL`` if set (by the user or here), or
    '' when none was chosen (no EGL or OSMesa library found, or ``mujoco`` already imported
    without it). ``PYOPENGL_PLATFORM`` is set to match when it is unset.
    """
    current = os.environ.get('MUJOCO_GL', '').strip().lower()
    if current or 'mujoco' in sys.modules:
        return current
    for backend, libraries in _BACKEND_LIBRARIES.items():
        if _loadable(libraries) and (backend != 'egl' or _egl_has_vendor()):
            os.environ['MUJOCO_GL'] = backend
            os.environ.setdefault('PYOPENGL_PLATFORM', backend)
            return backend
    return ''


_BACKEND = choose_gl_backend()


def _backend_in_use() -> str:
    """The platform of MuJoCo's GLContext class in this process (imports mujoco)."""
    from mujoco.rendering.classic import gl_context

    cls = getattr(gl_context, 'GLContext', None)
    module = getattr(cls, '__module__', '') or ''
    return module.rsplit('.', 1)[-1] if module.startswith('mujoco.') else ''


@lru_cache(maxsize=1)
def gl_available() -> tuple[bool, str]:
    """Whether this process can render offscreen: ``(True, 'egl: <GL renderer>')`` or ``(False, why)``.

    It makes a tiny context and draws one frame (once per process; the answer is cached). The
    reason is one line, e.g. ``no OpenGL library for offscreen rendering (EGL or OSMesa): install
    libegl1 and libgl1-mesa-dri, or libosmesa6``.
    """
    backend = os.environ.get('MUJOCO_GL', '').strip().lower()
    display = os.environ.get('DISPLAY') or os.environ.get('WAYLAND_DISPLAY')
    if not backend and not display and 'mujoco' not in sys.modules:
        return False, (
            'no OpenGL library for offscreen rendering (EGL or OSMesa) and no display: install '
            'libegl1, libegl-mesa0 and libgl1-mesa-dri, or libosmesa6'
        )
    in_use = _backend_in_use()  # imports mujoco: with a display and no MUJOCO_GL, its window backend
    try:
        with warnings.catch_warnings():  # glfw warns of the missing display before it fails
            warnings.simplefilter('ignore')
            frame, name = _probe_frame()
    except Exception as exc:  # noqa: BLE001 - every GL failure becomes the one-line reason
        text = ' '.join(str(exc).split()) or type(exc).__name__
        hint = ''
        if in_use not in _HEADLESS and not display:
            hint = (
                f' (MUJOCO_GL={backend} needs a display'
                if backend
                else ' (mujoco was imported before whisker_sim.rendering with MUJOCO_GL unset and there is no display'
            ) + ': set MUJOCO_GL=egl or osmesa)'
        text = text if len(text) <= 120 else text[:117] + '...'
        return False, f'no OpenGL context ({in_use or "default"} backend): {text}{hint}'
    if frame.shape != (8, 8, 3):
        return False, f'the {in_use} backend rendered a frame of shape {frame.shape}'
    return True, f'{in_use or backend}: {name}' if name else (in_use or backend)


def _probe_frame() -> tuple[np.ndarray, str]:
    """An 8 x 8 frame of a sphere and the GL renderer's name (raises whatever GL raises)."""
    import mujoco

    spec = mujoco.MjSpec()
    spec.worldbody.add_light(pos=[0.0, 0.0, 1.0])
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0.0, 0.0])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, 8, 8) as renderer:
        renderer.update_scene(data)
        return renderer.render(), _gl_renderer_name()


def _gl_renderer_name() -> str:
    """The current GL context's renderer string (e.g. 'llvmpipe (LLVM 15.0.6, 256 bits)'), or ''."""
    try:
        from OpenGL import GL

        value = GL.glGetString(GL.GL_RENDERER)
        return value.decode() if isinstance(value, bytes) else str(value or '')
    except Exception:  # noqa: BLE001 - only a label
        return ''


def default_camera(model: mujoco.MjModel) -> str:
    """The first named camera of ``model`` (the builder puts the rig's default first), or ''."""
    import mujoco

    if model.ncam == 0:
        return ''
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, 0) or ''


class SceneRenderer(ClosedOnExit):
    """Draw a model's current state offscreen from a named camera; frames are (H, W, 3) uint8 RGB.

    Args:
        model, data: the MuJoCo model and its state (kinematics computed: after a step, or
            :meth:`update_kinematics` after setting ``qpos`` and ``mocap_pos`` by hand).
        width, height: frame size [px] (at most the model's offscreen buffer, 1280 x 960).
        camera: a camera name of the model ('' or None: its first, the rig's default).
        shadows: draw the lights' shadows (pretty stills; with Mesa's software rasteriser a frame
            then costs about 5x more).
        whisker_scale: draw whisker geoms (material ``whisker``) this many times thicker.
        multisamples: anti-aliasing samples per pixel (None: the model's ``quality.offsamples``,
            4); 0 renders about twice as fast with Mesa's software rasteriser (videos).

    Use as a context manager or call :meth:`close` (it frees the GL context).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        *,
        width: int = 640,
        height: int = 360,
        camera: str | None = None,
        shadows: bool = False,
        whisker_scale: float = 3.0,
        multisamples: int | None = None,
    ) -> None:
        import mujoco

        self.model, self.data = model, data
        self.width, self.height = int(width), int(height)
        self.shadows = bool(shadows)
        self.whisker_scale = float(whisker_scale)
        self._camera = -1
        self.camera = camera or default_camera(model)
        material = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, 'whisker')
        self._whisker_geoms = (
            frozenset(np.flatnonzero(model.geom_matid == material).tolist()) if material >= 0 else frozenset()
        )
        # The sample count is read when the GL context is made: set it for this renderer only.
        samples = int(model.vis.quality.offsamples)
        if multisamples is not None:
            model.vis.quality.offsamples = int(multisamples)
        try:
            self._renderer = mujoco.Renderer(model, self.height, self.width)
        finally:
            model.vis.quality.offsamples = samples

    @classmethod
    def for_simulator(cls, sim: WhiskerSimulator, **options: Any) -> SceneRenderer:
        """A renderer of ``sim``'s model and live state (options as for the constructor)."""
        return cls(sim.model, sim.data, **options)

    @property
    def camera(self) -> str:
        """The camera drawn from (a name of the model's cameras, '' for MuJoCo's free camera)."""
        return self._camera_name

    @camera.setter
    def camera(self, name: str) -> None:
        import mujoco

        if not name:
            self._camera, self._camera_name = -1, ''
            return
        index = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, name)
        if index < 0:
            names = [mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(self.model.ncam)]
            raise ValueError(f'no camera {name!r} in the model; its cameras: {names}')
        self._camera, self._camera_name = index, name

    def update_kinematics(self) -> None:
        """Recompute body, geom and camera poses from ``data.qpos`` and ``data.mocap_pos`` (no physics)."""
        import mujoco

        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)

    def render(self) -> np.ndarray:
        """The current state as an (height, width, 3) uint8 RGB frame."""
        import mujoco

        renderer = self._renderer
        renderer.update_scene(self.data, camera=self._camera)
        scene = renderer.scene
        scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows
        if self.whisker_scale != 1.0 and self._whisker_geoms:
            geom_type = int(mujoco.mjtObj.mjOBJ_GEOM)
            for i in range(scene.ngeom):
                g = scene.geoms[i]
                if g.objtype == geom_type and g.objid in self._whisker_geoms:
                    g.size[0] *= self.whisker_scale  # capsule radius (size[2]: half length)
                    g.size[1] *= self.whisker_scale
        frame: np.ndarray = renderer.render()
        return frame

    def close(self) -> None:
        self._renderer.close()


def render_frame(
    sim: WhiskerSimulator,
    *,
    camera: str | None = None,
    width: int = 640,
    height: int = 360,
    shadows: bool = False,
    whisker_scale: float = 3.0,
) -> np.ndarray:
    """One frame of ``sim`` as it is now (a renderer made and freed for it: for stills)."""
    with SceneRenderer.for_simulator(
        sim, camera=camera, width=width, height=height, shadows=shadows, whisker_scale=whisker_scale
    ) as renderer:
        return renderer.render()


def write_png(path: str | os.PathLike[str], frame: np.ndarray) -> Path:
    """Write an RGB frame as a PNG file (parent directories made); returns the path."""
    import imageio.v3 as iio

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(out, np.ascontiguousarray(frame, dtype=np.uint8), extension='.png')
    return out


def _ffmpeg_exe() -> str | None:
    try:
        import imageio_ffmpeg

        exe: str = imageio_ffmpeg.get_ffmpeg_exe()
        return exe
    except (ImportError, RuntimeError):
        return None


class VideoWriter(ClosedOnExit):
    """Write RGB frames to an MP4 file (H.264, yuv420p: plays in browsers and players).

    ``path`` ending in ``.gif``, or no ffmpeg (``imageio-ffmpeg`` missing), writes an animated
    GIF instead (``path`` with ``.gif``): :attr:`path` is the file actually written. Frames must
    all have the same size; odd sizes are padded by one pixel for H.264. Use as a context
    manager or call :meth:`close`.
    """

    def __init__(self, path: str | os.PathLike[str], *, fps: float, quality: int = 7) -> None:
        self.fps = float(fps)
        if self.fps <= 0:
            raise ValueError(f'fps must be > 0, got {fps!r}')
        self.path = Path(path)
        self.frames = 0
        ffmpeg = _ffmpeg_exe()
        self.format = 'gif' if self.path.suffix.lower() == '.gif' or ffmpeg is None else 'mp4'
        if self.format == 'gif':
            self.path = self.path.with_suffix('.gif')
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._quality = int(quality)
        self._writer: Any = None
        self._gif: list[Any] = []
        self._size: tuple[int, int] | None = None

    def append(self, frame: np.ndarray) -> None:
        """Add one (H, W, 3) uint8 RGB frame."""
        frame = np.ascontiguousarray(frame, dtype=np.uint8)
        if frame.ndim != 3 or frame.shape[2] != 3:
            raise ValueError(f'frames must be (height, width, 3) RGB, got shape {frame.shape}')
        if self._size is None:
            self._size = frame.shape[:2]
        elif frame.shape[:2] != self._size:
            raise ValueError(f'frame size {frame.shape[:2]} differs from the first frame {self._size}')
        if self.format == 'gif':
            from PIL import Image

            self._gif.append(Image.fromarray(frame).quantize(colors=128, method=Image.Quantize.FASTOCTREE))
        else:
            if self._writer is None:
                import imageio_ffmpeg

                h, w = frame.shape[:2]
                self._writer = imageio_ffmpeg.write_frames(
                    str(self.path),
                    (w + w % 2, h + h % 2),
                    fps=self.fps,
                    codec='libx264',
                    quality=self._quality,
                    pix_fmt_out='yuv420p',
                    macro_block_size=1,
                    ffmpeg_log_level='error',
                    output_params=['-movflags', '+faststart'],
                )
                self._writer.send(None)
            if frame.shape[0] % 2 or frame.shape[1] % 2:
                frame = np.pad(frame, ((0, frame.shape[0] % 2), (0, frame.shape[1] % 2), (0, 0)), mode='edge')
            self._writer.send(frame)
        self.frames += 1

    def close(self) -> None:
        """Finish the file (nothing is written for a writer that got no frame)."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        if self._gif:
            first, *rest = self._gif
            first.save(self.path, save_all=True, append_images=rest, duration=round(1000.0 / self.fps), loop=0)
            self._gif = []
