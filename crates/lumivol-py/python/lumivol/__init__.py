"""lumivol: volume rendering with advanced illumination, for numpy volumes.

::

    import numpy as np, lumivol
    vol = lumivol.open("ct.nii.gz")                    # or lumivol.Volume(array_zyx, spacing=(sx, sy, sz))
    img = lumivol.render(vol, tf="ct-bone", shading="lao", camera=(30, 20), size=(512, 512))
    img.save("ct.png")                                 # img: numpy (H, W, 4) uint8; Jupyter shows it

- :class:`Volume` (numpy ``[z, y, x]`` arrays, copied once), :func:`open` (every format
  ``lumivol render`` reads), :func:`builtin`, :func:`from_nibabel`.
- :func:`render` → :class:`Image`; :class:`Session` for repeated renders (keeps the
  illumination volumes: a camera move reruns no pass); :class:`Scene` (the CLI's and the
  viewer's scene files); :mod:`lumivol.tf` (presets, our JSON, ParaView, matplotlib colormaps).
- :mod:`lumivol.illum` (LAO, GLP, DAO, vicinity as numpy arrays), :func:`reference` (the
  Monte Carlo ground truth), :func:`psnr`, :func:`ssim`, :func:`compare`.

Rendering and passes release the GIL; Ctrl-C cancels them (``KeyboardInterrupt``). Bad
arguments raise ``ValueError``, unreadable files ``OSError``, with the CLI's messages.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _lumivol as _native
from . import illum, progress, tf
from . import scene as _scene_mod
from ._lumivol import SCENE_VERSION, Volume, builtin, open
from .image import Image
from .metrics import compare, psnr, ssim
from .progress import resolve as _progress
from .scene import Scene

__all__ = [
    "Volume", "open", "builtin", "from_nibabel", "render", "reference", "Session", "Scene",
    "Image", "illum", "progress", "tf", "compare", "psnr", "ssim", "SCENE_VERSION",
]


def from_nibabel(img) -> Volume:
    """A nibabel image as a :class:`Volume`, as lumivol reads the same NIfTI file: the stored
    voxels (nibabel's ``[x, y, z]`` array transposed to ``[z, y, x]``), their scaling as the
    rescale, and the affine's RAS turned into lumivol's LPS."""
    affine = np.asarray(img.affine, dtype=np.float64)
    linear = affine[:3, :3]
    spacing = np.linalg.norm(linear, axis=0)
    flip = np.diag([-1.0, -1.0, 1.0])
    direction = flip @ (linear / spacing)
    origin = flip @ affine[:3, 3]
    proxy = img.dataobj
    slope, inter = 1.0, 0.0
    if hasattr(proxy, "get_unscaled"):
        raw = np.asarray(proxy.get_unscaled())
        s, i = getattr(proxy, "slope", 1.0), getattr(proxy, "inter", 0.0)
        slope = 1.0 if s is None or not np.isfinite(s) or s == 0 else float(s)
        inter = 0.0 if i is None or not np.isfinite(i) else float(i)
    else:
        raw = np.asarray(proxy)
    if raw.ndim != 3:
        raise ValueError(f"expected a 3-D image, got shape {raw.shape}")
    name = getattr(img, "get_filename", lambda: None)() or ""
    return Volume(raw.T, spacing=spacing, origin=origin, direction=direction,
                  rescale=(slope, inter), name=str(name))


def _scene_of(volume, scene: Scene | None, kwargs: dict) -> Scene:
    if scene is not None:
        if kwargs:
            raise ValueError(f"give either a scene or rendering arguments, not both ({', '.join(kwargs)})")
        return scene
    return _scene_mod.make(volume, **kwargs)


def render(volume, tf: Any = None, shading: str = "phong", mode: str = "dvr", camera: Any = None,
           size: tuple[int, int] = (512, 512), backend: str = "auto", progress: Any = None,
           **options: Any) -> Image:
    """Renders ``volume`` (a :class:`Volume`, or a :class:`Scene`, whose volume is loaded) to
    a numpy ``(H, W, 4)`` uint8 :class:`Image`, through the engine as ``lumivol render``.

    - ``tf``: see :mod:`lumivol.tf` (a preset name, a file, a dict, a colormap name or
      ``(colormap, opacity points)``; ``None``: ``auto``).
    - ``shading``: ``none``, ``phong``, ``lao``, ``lao-diffuse``, ``lao-phong``, ``vicinity``,
      ``vicinity-diffuse`` (with ``mode="iso"``), ``dao``, ``glp`` ("global + ambient").
    - ``mode``: ``dvr``, ``iso`` (``iso=`` value, default where τ's opacity starts), ``mip``,
      ``minip``, ``average`` (maximum, minimum, mean intensity projection).
    - ``camera``: ``(azimuth, elevation)`` in degrees or a dict of ``azimuth``, ``elevation``,
      ``distance``, ``fov``, ``ortho``, ``zoom``, ``pan`` (VTK's orbit, as the CLI's flags).
    - ``size``: ``(width, height)``; ``backend``: ``auto``, ``cpu``, ``gpu``.
    - ``progress``: a bar on a terminal (``None``), always (``True``), never (``False``), or a
      callable ``progress(label, done, total)``: see :mod:`lumivol.progress`.
    - ``options``: ``step``, ``iso``, ``light`` (``"headlight"`` or a direction),
      ``background``, ``gradient``, ``material``, ``empty_space_skipping``, and the techniques'
      parameter dicts ``lao``, ``glp``, ``dao``, ``vicinity`` (the scene file's blocks),
      ``glp_ambient``; ``clip`` (a plane ``(nx, ny, nz, d)`` keeping ``n·x <= d``, or a list of
      them) and ``crop`` (``(x0, y0, z0, x1, y1, z1)``), world millimetres, as the CLI's
      ``--clip`` and ``--crop``: the frame and every illumination pass see only the kept part.

    For many frames of one volume use a :class:`Session`: it keeps the illumination volumes.
    """
    if isinstance(volume, Scene):
        scene = volume
        if tf is not None or camera is not None or options:
            raise ValueError("render(scene): the scene names its own settings; only backend applies")
        volume = scene.volume()
        return Session(volume, backend=backend).render(scene, progress=progress)
    scene = _scene_mod.make(volume, tf, shading, mode, camera, size, **options)
    return Session(volume, backend=backend).render(scene, progress=progress)


class Session:
    """The engine's session over one volume, for repeated renders: the illumination volumes
    (LAO, GLP, DAO, vicinity) are kept by what they depend on, so a camera move reruns no
    pass and a τ change only the passes that depend on τ.

    ``Session(volume, backend="auto", lao_backend="auto", glp_backend="auto", dao_cache=True)``.
    """

    def __init__(self, volume: Volume, backend: str = "auto", lao_backend: str = "auto",
                 glp_backend: str = "auto", dao_cache: Any = True):
        self.volume = volume
        self._native = _native.Session(volume, backend, lao_backend, glp_backend, dao_cache)

    def scene(self, tf: Any = None, shading: str = "phong", mode: str = "dvr", camera: Any = None,
              size: tuple[int, int] = (512, 512), **options: Any) -> Scene:
        """The scene of :func:`render`'s arguments for this session's volume."""
        return _scene_mod.make(self.volume, tf, shading, mode, camera, size, **options)

    def render(self, scene: Scene | None = None, progress: Any = None, **kwargs: Any) -> Image:
        """Renders ``scene`` (or the scene of :func:`render`'s keyword arguments);
        ``progress`` as :func:`render`'s."""
        s = _scene_of(self.volume, scene, kwargs)
        with _progress(progress) as cb:
            return self._native.render(s.to_json(), cb).view(Image)

    def illumination(self, kind: str, scene: Scene | None = None, progress: Any = None,
                     **kwargs: Any) -> np.ndarray:
        """The illumination volume of ``kind`` (``lao``, ``glp``, ``dao``, ``vicinity``) for the
        scene, kept like a frame's (see :mod:`lumivol.illum` for the layout); ``progress`` as
        :func:`render`'s."""
        s = _scene_of(self.volume, scene, kwargs)
        with _progress(progress) as cb:
            return self._native.illumination(kind, s.to_json(), cb)

    def counters(self) -> dict:
        """What ran since the session began: passes by kind, uploads, τ tables baked."""
        return self._native.counters()

    def runs(self) -> list:
        """The passes of the last render: kind, milliseconds, whether kept, device."""
        return self._native.runs()

    @property
    def renderer(self) -> str:
        """The renderer that draws the frames."""
        return self._native.renderer

    @property
    def backend_reason(self) -> str | None:
        """Why ``auto`` chose the renderer it chose."""
        return self._native.backend_reason

    def notes(self) -> list:
        """Notes gathered since the last call (where ``auto`` put a pass and why…)."""
        return self._native.take_notes()


def reference(volume, tf: Any = None, camera: Any = None, size: tuple[int, int] = (256, 256), *,
              spp: int = 16, seed: int = 1, radius: float = 16.0, offset: float = 1.0, bias: float = 0.0,
              emission: bool = True, lights: Any = (), ambient_weight: float = 1.0, passes: int = 1,
              progress: Any = None, **options: Any) -> Image:
    """The Monte Carlo ground truth (``lumivol render --shading reference``): ambient light
    over all directions within ``radius`` voxels (from ``offset``, plus ``bias``, with τ's
    emission), exact shadow rays toward ``lights`` (``[((x, y, z), intensity)]``, at most
    two), ``passes`` × ``spp`` samples. Its error falls like 1/√spp. ``progress`` as
    :func:`render`'s."""
    s = _scene_mod.make(volume, tf, "none", "dvr", camera, size, **options)
    ls = [(tuple(float(v) for v in d), float(i)) for d, i in lights]
    with _progress(progress) as cb:
        img = _native.reference(volume, s.to_json(), spp, seed, radius, offset, bias, emission, ls,
                                ambient_weight, passes, cb)
    return img.view(Image)
