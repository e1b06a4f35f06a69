"""Transfer functions (τ) as lumivol's JSON, in Python as dicts.

A transfer function maps data values to colour, opacity (per voxel length) and emission,
piecewise linearly (see the README's "Transfer functions")::

    {"name": "bonsai", "space": "value",
     "color": [[x, r, g, b], ...], "opacity": [[x, alpha], ...], "emission": [[x, c_E], ...]}

``"space": "normalized"`` reads every x as a fraction of the data's value range.

Every function that takes ``tf=`` accepts, through :func:`resolve`:

- ``None``: the ``auto`` preset (from the histogram), or the built-in volume's own preset;
- a preset name (:func:`presets`), e.g. ``"ct-bone"``;
- a path to our JSON or a ParaView preset (``RGBPoints``/``Points``);
- a dict in our JSON;
- a matplotlib colormap name, or ``(colormap, opacity_points)``: see :func:`from_colormap`.
"""

from __future__ import annotations

import json
import os
from typing import Any, Sequence

from . import _lumivol as _native

#: The opacity points a bare colormap name gets: a ramp over the normalised range.
DEFAULT_OPACITY = [[0.0, 0.0], [0.2, 0.0], [1.0, 0.4]]


def presets() -> list[tuple[str, str]]:
    """The built-in presets, ``[(name, description)]`` (as ``lumivol presets`` lists them)."""
    return list(_native.preset_names())


def preset(name: str, volume) -> dict:
    """The built-in preset ``name`` for ``volume`` (``auto`` reads its histogram)."""
    return json.loads(_native.tf_preset(volume, name))


def from_json(text: str) -> dict:
    """Parses our JSON or a ParaView preset, checked: ``ValueError`` with what is wrong."""
    return json.loads(_native.tf_from_json(text))


def load(path: str | os.PathLike) -> dict:
    """Reads a τ file (our JSON or a ParaView preset) as ``lumivol render --tf`` does."""
    with open(path, encoding="utf-8") as f:
        text = f.read()
    try:
        return from_json(text)
    except ValueError as e:
        raise ValueError(f"{os.fspath(path)}: {e}") from None


def save(tf: dict, path: str | os.PathLike) -> None:
    """Writes ``tf`` as our JSON (checked first)."""
    checked = from_json(json.dumps(tf))
    with open(path, "w", encoding="utf-8") as f:
        json.dump(checked, f, indent=2)


def from_colormap(
    cmap: str,
    opacity: Sequence[Sequence[float]] = DEFAULT_OPACITY,
    *,
    samples: int = 33,
    range: tuple[float, float] | None = None,
    emission: Sequence[Sequence[float]] = (),
    name: str | None = None,
) -> dict:
    """τ from a matplotlib colormap and opacity points.

    The colour is the colormap sampled at ``samples`` evenly spaced points (linear between
    them, as matplotlib's own ``ListedColormap`` interpolates its entries); the opacity points
    are ``[x, alpha]``. Without ``range`` every x is a fraction of the data's value range
    (``"space": "normalized"``); with ``range=(lo, hi)`` the colormap spans lo..hi in data
    units and the opacity and emission points are data values.
    """
    try:
        import matplotlib
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("a colormap transfer function needs matplotlib (pip install matplotlib)") from e
    try:
        cm = matplotlib.colormaps[cmap]
    except KeyError:
        raise ValueError(f"unknown transfer function {cmap!r}: not a preset, a file or a matplotlib colormap") from None
    if samples < 2:
        raise ValueError(f"samples {samples} must be at least 2")
    color = []
    for i in _range(samples):
        t = i / (samples - 1)
        r, g, b, _ = cm(t)
        x = t if range is None else range[0] + t * (range[1] - range[0])
        color.append([x, float(r), float(g), float(b)])
    tf = {
        "name": name or cmap,
        "space": "normalized" if range is None else "value",
        "color": color,
        "opacity": [[float(x), float(a)] for x, a in opacity],
        "emission": [[float(x), float(e)] for x, e in emission],
    }
    return from_json(json.dumps(tf))


def _range(n: int):
    import builtins

    return builtins.range(n)


def resolve(tf: Any, volume) -> dict:
    """Any accepted ``tf=`` value (see the module documentation) as our JSON dict."""
    if tf is None:
        b = volume.builtin
        name = "ao-scene" if b is not None and b[0] == "ao-scene" else "auto"
        return preset(name, volume)
    if isinstance(tf, dict):
        return from_json(json.dumps(tf))
    if isinstance(tf, os.PathLike):
        return load(tf)
    if isinstance(tf, tuple) and len(tf) == 2 and isinstance(tf[0], str):
        return from_colormap(tf[0], tf[1])
    if isinstance(tf, str):
        if tf in {n for n, _ in presets()}:
            return preset(tf, volume)
        if tf.lower().endswith(".json") or os.path.exists(tf):
            return load(tf)
        return from_colormap(tf)
    raise ValueError(
        f"tf: expected None, a preset name, a file, a dict, a colormap name or (colormap, opacity points), "
        f"got {type(tf).__name__}"
    )
