"""Offscreen rendering of mesh sequences with pyvista: one plotter built once, points updated per frame."""

from __future__ import annotations

import functools
import os
import subprocess
import sys
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from ..core.errors import UsageError
from ..core.sequence import MeshSequence
from .camera import CameraPose, fit_camera, union_bbox, vertex_normals

__all__ = ["Renderer", "render_frames", "offscreen_available", "DEFAULT_SIZE", "PANEL_COLORS"]

#: size of one panel, pixels (width, height); multiples of 16 so MP4 needs no rounding
DEFAULT_SIZE = (640, 480)
#: surface colour of each panel (first: the original, second: the edited one, ...)
PANEL_COLORS = ("#9db8d6", "#e8ad72", "#a8d5a2", "#d7a6d9")
BACKGROUND = "white"
GROUND_COLOR = "#eeeeee"
GRID_COLOR = "#c4c4c4"
#: the ground plane reaches this far (relative to the diagonal) beyond the sequence's footprint
GROUND_PAD = 0.15
#: MSAA samples (smooth edges); in software (Mesa) rendering any MSAA about doubles the frame
#: time against ``multi_samples=0`` (measured: 60 vs 30 ms CPU at 640x480, 13k triangles)
MULTI_SAMPLES = 4
#: and sits this far (relative to the diagonal) below the lowest point, so planted feet do not z-fight
GROUND_DROP = 1e-3


def _import_pyvista():
    # Without a display VTK first tries X and logs a warning before falling back to EGL; go straight to EGL.
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    try:
        import pyvista as pv
    except ImportError as e:  # pragma: no cover - depends on the installation
        raise UsageError(f"rendering needs pyvista (pip install 'meshseq[render]'): {e}") from None
    pv.OFF_SCREEN = True
    return pv


def _as_list(seqs) -> list[MeshSequence]:
    if isinstance(seqs, MeshSequence):
        return [seqs]
    out = list(seqs)
    if not out:
        raise UsageError("render: expected at least one sequence, got none")
    for s in out:
        if not isinstance(s, MeshSequence):
            raise UsageError(f"render: expected MeshSequence objects, got {type(s).__name__}")
    return out


class Renderer:
    """Renders frames of one or several sequences side by side, with one fixed camera.

    The plotter, the meshes and the camera are built once in the constructor;
    :meth:`render` only moves the points (and normals) of each mesh, so
    rendering many frames is cheap.  The camera frames the bounding box of
    every frame of every sequence, +Y up, over a ground grid at the lowest
    point; shading is smooth, without shadows.

    Parameters
    ----------
    seqs : MeshSequence or sequence of MeshSequence
        Panels from left to right; all must have the same number of frames.
    size : (int, int)
        Width and height of one panel in pixels; the image is ``(H, k W, 3)``.
    labels : sequence of str, optional
        A caption per panel (upper left).
    frame_numbers : bool
        Write ``frame k`` in the upper right corner of the last panel.
    ground : bool
        Draw the ground grid.
    camera : CameraPose, optional
        Use this camera instead of the fitted one.
    multi_samples : int
        MSAA samples; ``0`` renders about twice as fast with jagged edges.

    Examples
    --------
    >>> with Renderer(seq, size=(320, 240)) as r:          # doctest: +SKIP
    ...     img = r.render(0)                              # (240, 320, 3) uint8
    """

    def __init__(self, seqs, size=DEFAULT_SIZE, labels: Sequence[str] | None = None, frame_numbers: bool = True,
                 ground: bool = True, camera: CameraPose | None = None, multi_samples: int = MULTI_SAMPLES):
        self.seqs = _as_list(seqs)
        counts = {s.n_frames for s in self.seqs}
        if len(counts) > 1:
            desc = ", ".join(f"{s.name or f'sequence {i}'}: {s.n_frames}" for i, s in enumerate(self.seqs))
            raise UsageError(f"compare: expected sequences with the same number of frames, got {desc}")
        self.n_frames = self.seqs[0].n_frames
        if labels is not None:
            labels = [str(x) for x in labels]
            if len(labels) != len(self.seqs):
                raise UsageError(f"labels: expected {len(self.seqs)} label(s), got {len(labels)}")
        self.labels = labels
        w, h = (int(size[0]), int(size[1]))
        if w < 8 or h < 8:
            raise UsageError(f"size: expected at least 8x8 pixels, got {w}x{h}")
        self.size = (w, h)
        k = len(self.seqs)
        lo, hi = union_bbox(self.seqs)
        diag = float(np.linalg.norm(hi - lo)) or 1.0
        self.camera = camera if camera is not None else fit_camera(lo, hi, aspect=w / h)

        pv = _import_pyvista()
        self._pv = pv
        p = pv.Plotter(off_screen=True, shape=(1, k), window_size=(w * k, h), border=False)
        p.ren_win.SetMultiSamples(max(0, int(multi_samples)))   # before the first render creates the framebuffers
        self._plotter = p
        self._meshes = []
        self._frame_text = None
        self._label_actors = []
        font = max(8, int(round(h / 32)))
        ground_mesh = self._ground(pv, lo, hi, diag) if ground else None
        for j, seq in enumerate(self.seqs):
            p.subplot(0, j)
            p.set_background(BACKGROUND)
            V = seq.vertices[0]
            cells = np.hstack([np.full((seq.n_faces, 1), 3, np.int64), seq.faces]).ravel()
            mesh = pv.PolyData(V.copy(), cells)
            mesh.point_data["Normals"] = vertex_normals(V, seq.faces)
            mesh.point_data.active_normals_name = "Normals"
            actor = p.add_mesh(mesh, color=PANEL_COLORS[j % len(PANEL_COLORS)], smooth_shading=False,
                               specular=0.25, specular_power=20, diffuse=0.85, ambient=0.15)
            actor.prop.interpolation = "phong"     # use the point normals set above
            self._meshes.append((mesh, seq))
            if ground_mesh is not None:
                p.add_mesh(ground_mesh.copy(), color=GROUND_COLOR, show_edges=True, edge_color=GRID_COLOR,
                           line_width=1, lighting=False)
            if self.labels is not None:
                self._label_actors.append(
                    p.add_text(self.labels[j], position="upper_left", font_size=font, color="black"))
            if frame_numbers and j == k - 1:
                self._frame_text = p.add_text("", position="upper_right", font_size=font, color="#555555")
        p.link_views()
        c = self.camera
        p.subplot(0, 0)
        p.camera.position = tuple(c.position)
        p.camera.focal_point = tuple(c.focal_point)
        p.camera.up = tuple(c.view_up)
        p.camera.view_angle = c.view_angle
        pad = GROUND_PAD * diag
        bounds = (lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad, lo[2] - pad, hi[2] + pad)
        for r in p.renderers:
            r.ResetCameraClippingRange(*bounds)
        self._bounds = bounds

    @staticmethod
    def _ground(pv, lo, hi, diag):
        """A grid of quads in the plane y = lowest point, a little larger than the footprint."""
        pad = GROUND_PAD * diag
        x0, x1 = lo[0] - pad, hi[0] + pad
        z0, z1 = lo[2] - pad, hi[2] + pad
        cell = max(x1 - x0, z1 - z0) / 16
        nx = max(1, int(round((x1 - x0) / cell)))
        nz = max(1, int(round((z1 - z0) / cell)))
        xs, zs = np.linspace(x0, x1, nx + 1), np.linspace(z0, z1, nz + 1)
        X, Z = np.meshgrid(xs, zs, indexing="ij")
        P = np.stack([X.ravel(), np.full(X.size, lo[1] - GROUND_DROP * diag), Z.ravel()], axis=1)
        i, j = np.meshgrid(np.arange(nx), np.arange(nz), indexing="ij")
        a = (i * (nz + 1) + j).ravel()
        quads = np.stack([np.full(a.size, 4), a, a + 1, a + nz + 2, a + nz + 1], axis=1)
        return pv.PolyData(P, quads.ravel())

    def render(self, frame: int, show_labels: bool = True) -> np.ndarray:
        """The image of one frame, ``(H, k W, 3) uint8``.

        Parameters
        ----------
        frame : int
        show_labels : bool
            Draw the panel captions (a filmstrip shows them on its first column only).

        Raises
        ------
        UsageError
            ``frame`` out of range.
        """
        if self._plotter is None:
            raise UsageError("render: this Renderer is closed")
        frame = int(frame)
        if not -self.n_frames <= frame < self.n_frames:
            raise UsageError(f"frame {frame} out of range for {self.n_frames} frames")
        frame %= self.n_frames
        for mesh, seq in self._meshes:
            V = seq.vertices[frame]
            mesh.points[:] = V
            mesh.point_data["Normals"][:] = vertex_normals(V, seq.faces)
            mesh.Modified()
            mesh.GetPoints().Modified()
            mesh.GetPointData().GetNormals().Modified()
        if self._frame_text is not None:
            self._frame_text.SetText(3, f"frame {frame}")
        for a in self._label_actors:
            a.SetVisibility(bool(show_labels))
        for r in self._plotter.renderers:
            r.ResetCameraClippingRange(*self._bounds)
        self._plotter.render()
        img = self._plotter.screenshot(return_img=True)
        return np.ascontiguousarray(img[..., :3], dtype=np.uint8)

    def panels(self, image: np.ndarray) -> list[np.ndarray]:
        """Split an image of :meth:`render` into its ``k`` panels, each ``(H, W, 3)``."""
        w = self.size[0]
        return [image[:, j * w:(j + 1) * w] for j in range(len(self.seqs))]

    def close(self) -> None:
        if self._plotter is not None:
            self._plotter.close()
            self._plotter = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - never raise from a finaliser
            pass


def render_frames(seqs, frames: Iterable[int] | None = None, size=DEFAULT_SIZE, labels: Sequence[str] | None = None,
                  progress: Callable[[int], None] | None = None, **options) -> list[np.ndarray]:
    """Render frames of one sequence, or of several side by side.

    Parameters
    ----------
    seqs : MeshSequence or sequence of MeshSequence
        One panel each (same number of frames).
    frames : iterable of int, optional
        Frame indices (default: all).
    size : (int, int)
        Width and height of one panel.
    labels : sequence of str, optional
        A caption per panel.
    progress : callable, optional
        Called with ``1`` after each frame.
    **options
        Passed to :class:`Renderer` (``frame_numbers``, ``ground``, ``camera``, ``multi_samples``).

    Returns
    -------
    list of (H, k W, 3) uint8
    """
    with Renderer(seqs, size=size, labels=labels, **options) as r:
        idx = range(r.n_frames) if frames is None else list(frames)
        out = []
        for k in idx:
            out.append(r.render(k))
            if progress is not None:
                progress(1)
        return out


def _probe() -> None:
    """Render one tiny frame (run in a child process by :func:`offscreen_available`)."""
    seq = MeshSequence(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]), [[0, 1, 2]])
    with Renderer(seq, size=(16, 16), frame_numbers=False) as r:
        img = r.render(0)
    if img.shape != (16, 16, 3):
        raise SystemExit(f"unexpected image shape {img.shape}")


@functools.lru_cache(maxsize=1)
def offscreen_available() -> tuple[bool, str]:
    """Whether offscreen OpenGL rendering works on this machine, and if not why.

    Probed once per process in a child process, because a broken OpenGL
    stack can abort the process rather than raise.

    Returns
    -------
    ok : bool
    reason : str
        The child's last line of error output when ``ok`` is false.
    """
    code = "from meshseq.render.scene import _probe; _probe()"
    try:
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    except (OSError, subprocess.TimeoutExpired) as e:
        return False, str(e)
    if p.returncode == 0:
        return True, ""
    lines = [line for line in p.stderr.splitlines() if line.strip()]
    return False, lines[-1] if lines else f"exit status {p.returncode}"
