"""Scenes: everything needed to render a view again, in the format of ``lumivol render
--scene`` and the viewer's *Save scene* (see ``lumivol_core::scene``).

A :class:`Scene` holds the scene's JSON as a dict plus the folder its relative input path is
read from. :func:`make` builds one from the keyword arguments :func:`lumivol.render` takes.
"""

from __future__ import annotations

import copy
import json
import math
import os
from typing import Any

from . import _lumivol as _native
from . import tf as _tf

_DEFAULT = json.loads(_native.default_scene_json())

#: The shadings (``lumivol render --shading``) and the scene techniques they are.
SHADINGS = {
    "none": "none",
    "phong": "phong",
    "lao": "lao",
    "lao-diffuse": "lao-diffuse",
    "lao-phong": "lao-phong",
    "vicinity": "vicinity",
    "vicinity-diffuse": "vicinity-diffuse",
    "dao": "dao",
    "glp": "global-ambient",
    "global-ambient": "global-ambient",
}
MODES = ("dvr", "iso", "mip", "minip", "average")
_CAMERA_KEYS = {"azimuth": "azimuth", "elevation": "elevation", "distance": "distance", "fov": "fov_y_deg",
                "fov_y_deg": "fov_y_deg", "ortho": "orthographic", "orthographic": "orthographic"}


def defaults() -> dict:
    """A scene with every default (the CLI's and the viewer's), as a dict."""
    return copy.deepcopy(_DEFAULT)


def _merge(block: str, given: dict | None) -> dict:
    base = copy.deepcopy(_DEFAULT[block])
    if given is None:
        return base
    if not isinstance(given, dict):
        raise ValueError(f"{block}: expected a dict of parameters, got {type(given).__name__}")
    for k, v in given.items():
        if k not in base:
            raise ValueError(f"{block}: unknown parameter {k!r} (choose from {', '.join(base)})")
        base[k] = v
    return base


def _camera(camera: Any) -> dict:
    cam = copy.deepcopy(_DEFAULT["camera"])
    if camera is None:
        return cam
    if isinstance(camera, (tuple, list)):
        if len(camera) != 2:
            raise ValueError(f"camera: expected (azimuth, elevation) or a dict, got {camera!r}")
        camera = {"azimuth": camera[0], "elevation": camera[1]}
    if not isinstance(camera, dict):
        raise ValueError(f"camera: expected (azimuth, elevation) or a dict, got {type(camera).__name__}")
    for k, v in camera.items():
        if k in _CAMERA_KEYS:
            cam["orbit"][_CAMERA_KEYS[k]] = v
        elif k in ("zoom", "pan"):
            cam[k] = list(v) if k == "pan" else v
        else:
            keys = sorted(set(_CAMERA_KEYS) | {"zoom", "pan"})
            raise ValueError(f"camera: unknown key {k!r} (choose from {', '.join(keys)})")
    return cam


def _input_of(volume) -> dict:
    if volume.builtin is not None:
        name, size = volume.builtin
        return {"kind": "builtin", "name": name, "size": size}
    if volume.path is not None:
        return {"kind": "file", "path": os.path.abspath(os.fspath(volume.path))}
    # An in-memory array: the scene renders with the volume given beside it; saving it needs
    # a file (``Scene.save`` says so).
    return {"kind": "file", "path": ""}


def _finite(values: Any, n: int, what: str, expected: str, given: Any) -> list:
    """``values`` as ``n`` floats, each finite (checked here: the scene's JSON cannot carry NaN
    or infinity to the core's check)."""
    try:
        v = [float(x) for x in values]
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected {expected}, got {given!r}") from None
    if len(v) != n:
        raise ValueError(f"{what}: expected {expected}, got {given!r}")
    if not all(math.isfinite(x) for x in v):
        raise ValueError(f"{what}: {v} must be finite")
    return v


def _clip(clip: Any, crop: Any) -> dict | None:
    """The scene's ``render.clip`` block of :func:`make`'s ``clip`` (one plane
    ``(nx, ny, nz, d)`` keeping ``n·x <= d``, or a list of them; world millimetres) and ``crop``
    (``(x0, y0, z0, x1, y1, z1)``); ``None`` without either. The core checks the values (a
    zero normal, NaN, an inverted box are errors)."""
    if clip is None and crop is None:
        return None
    planes = []
    if clip is not None:
        items = list(clip)
        if items and not isinstance(items[0], (list, tuple)):
            items = [items]
        planes = [_finite(p, 4, "clip", "(nx, ny, nz, d) or a list of them", clip) for p in items]
    out: dict = {"planes": planes}
    if crop is not None:
        out["crop"] = _finite(crop, 6, "crop", "(x0, y0, z0, x1, y1, z1)", crop)
    return out


def make(
    volume,
    tf: Any = None,
    shading: str = "phong",
    mode: str = "dvr",
    camera: Any = None,
    size: tuple[int, int] = (512, 512),
    *,
    step: float = 0.5,
    iso: float | None = None,
    light: Any = "headlight",
    background: tuple[float, float, float] = (0.0, 0.0, 0.0),
    gradient: str | None = None,
    material: dict | None = None,
    empty_space_skipping: bool = True,
    lao: dict | None = None,
    glp: dict | None = None,
    glp_ambient: bool = True,
    dao: dict | None = None,
    vicinity: dict | None = None,
    clip: Any = None,
    crop: Any = None,
) -> "Scene":
    """The scene of :func:`lumivol.render`'s arguments for ``volume`` (see its documentation)."""
    if shading not in SHADINGS:
        raise ValueError(f"unknown shading {shading!r} (choose from {', '.join(SHADINGS)})")
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r} (choose from {', '.join(MODES)})")
    try:
        w, h = (int(v) for v in size)
    except (TypeError, ValueError):
        raise ValueError(f"size: expected (width, height), got {size!r}") from None
    tfd = _tf.resolve(tf, volume)
    render = copy.deepcopy(_DEFAULT["render"])
    if light == "headlight":
        lt = {"kind": "headlight"}
    else:
        try:
            lt = {"kind": "directional", "direction": [float(v) for v in light]}
        except (TypeError, ValueError):
            raise ValueError(f"light: expected 'headlight' or (x, y, z), got {light!r}") from None
        if len(lt["direction"]) != 3:
            raise ValueError(f"light: expected 'headlight' or (x, y, z), got {light!r}")
    if iso is None:
        iso = _native.default_iso(volume, json.dumps(tfd))
    bg = [float(v) for v in background]
    if len(bg) not in (3, 4):
        raise ValueError(f"background: expected (r, g, b), got {background!r}")
    render.update(
        width=w,
        height=h,
        mode=mode,
        step=float(step),
        iso=float(iso),
        light=lt,
        background=(bg + [1.0])[:4],
        empty_space_skipping=bool(empty_space_skipping),
    )
    c = _clip(clip, crop)
    if c is not None:
        render["clip"] = c
    if gradient is not None:
        render["gradient"] = gradient
    if material is not None:
        render["material"] = _merge_into(render["material"], material, "material")
    d = {
        "version": _DEFAULT["version"],
        "input": _input_of(volume),
        "transfer_function": tfd,
        "camera": _camera(camera),
        "render": render,
        "technique": SHADINGS[shading],
        "lao": _merge("lao", lao),
        "glp": _merge("glp", glp),
        "dao": _merge("dao", dao),
        "vicinity": _merge("vicinity", vicinity),
        "glp_ambient": bool(glp_ambient),
    }
    return Scene(d)


def _merge_into(base: dict, given: dict, what: str) -> dict:
    for k, v in given.items():
        if k not in base:
            raise ValueError(f"{what}: unknown parameter {k!r} (choose from {', '.join(base)})")
        base[k] = v
    return base


class Scene:
    """A view to render again: input, τ, camera, render parameters, technique, parameters.

    ``Scene(data, base_dir=None)`` checks ``data`` (the scene's JSON as a dict; ``ValueError``
    says what is wrong). :meth:`load` reads a scene file (the viewer's, or one :meth:`save`
    wrote), :meth:`save` writes one ``lumivol render --scene`` renders. Scenes pickle as their
    JSON, so they travel to Dask workers.
    """

    def __init__(self, data: dict, base_dir: str | os.PathLike | None = None):
        self._data = json.loads(_native.scene_check(json.dumps(data)))
        self.base_dir = os.fspath(base_dir) if base_dir is not None else os.getcwd()

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Scene":
        """Reads and checks a scene file; relative inputs are read relative to its folder."""
        data = json.loads(_native.scene_read(os.fspath(path)))
        return cls(data, os.path.dirname(os.path.abspath(os.fspath(path))))

    def save(self, path: str | os.PathLike) -> None:
        """Writes the scene as the viewer does (format version ``SCENE_VERSION``)."""
        if self._data["input"] == {"kind": "file", "path": ""}:
            raise ValueError(
                "this scene's volume is an in-memory array: set scene.input to a file "
                "(e.g. write the array as NIfTI) before saving it"
            )
        with open(path, "w", encoding="utf-8") as f:
            f.write(self.to_json())

    def to_json(self) -> str:
        """The scene's JSON, as the CLI writes it."""
        return _native.scene_check(json.dumps(self._data))

    def to_dict(self) -> dict:
        """A copy of the scene as a dict."""
        return copy.deepcopy(self._data)

    @property
    def input(self) -> dict:
        """Where the volume comes from: ``{"kind": "file", "path": …}`` or a built-in."""
        return copy.deepcopy(self._data["input"])

    @input.setter
    def input(self, value: Any) -> None:
        if isinstance(value, (str, os.PathLike)):
            value = {"kind": "file", "path": os.fspath(value)}
        d = dict(self._data, input=value)
        self._data = json.loads(_native.scene_check(json.dumps(d)))

    def replace(self, **changes: Any) -> "Scene":
        """A copy with top-level fields replaced, e.g. ``scene.replace(technique="lao")``."""
        d = self.to_dict()
        for k, v in changes.items():
            if k not in d and k != "lod":
                raise ValueError(f"scene: unknown field {k!r} (choose from {', '.join(d)})")
            d[k] = v
        return Scene(d, self.base_dir)

    def with_camera(self, camera: Any) -> "Scene":
        """A copy with the camera of ``camera`` (as :func:`lumivol.render` takes it)."""
        return self.replace(camera=_camera(camera))

    def volume(self):
        """Loads the volume the scene names (a relative path from :attr:`base_dir`)."""
        return _native.scene_volume(self.to_json(), self.base_dir)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Scene) and self._data == other._data

    def __repr__(self) -> str:
        r = self._data["render"]
        return (f"<lumivol.Scene {self._data['technique']} {r['mode']} {r['width']}x{r['height']} "
                f"input={self._data['input']}>")

    def __reduce__(self):
        return (_from_state, (self.to_json(), self.base_dir))


def _from_state(text: str, base_dir: str) -> Scene:
    return Scene(json.loads(text), base_dir)
