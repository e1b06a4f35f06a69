"""The illumination passes as numpy arrays, through the engine's session (as ``lumivol illum``
runs them): float32 indexed ``[z, y, x]`` (one channel) or ``[z, y, x, c]`` (several), at the
pass's resolution over the data's world box. Every function takes ``progress=`` (see
:mod:`lumivol.progress`: a bar on a terminal by default).

Parameters are those of the scene file's blocks (``lumivol.scene.defaults()["lao"]`` and so
on); an unknown name raises ``ValueError`` listing the known ones. For repeated passes keep a
:class:`lumivol.Session` and call :meth:`lumivol.Session.illumination`: it keeps the results.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import scene as _scene
from . import _lumivol as _native
from . import progress as _progress


def _pass(kind: str, volume, tf: Any, shading: str, mode: str, block: str, params: dict,
          backend: str = "auto", dao_cache: Any = True, extra: dict | None = None,
          progress: Any = None) -> np.ndarray:
    kw = {block: params, **(extra or {})}
    s = _scene.make(volume, tf, shading=shading, mode=mode, size=(16, 16), **kw)
    lao_b = backend if kind == "lao" else "auto"
    glp_b = backend if kind == "glp" else "auto"
    session = _native.Session(volume, "cpu", lao_b, glp_b, dao_cache)
    with _progress.resolve(progress) as cb:
        return session.illumination(kind, s.to_json(), cb)


def light(toward=None, *, at=None, color=(1.0, 1.0, 1.0), intensity: float = 1.0) -> dict:
    """A GLP light as the scene file writes it: directional ``toward`` a world (LPS) direction,
    or a point light ``at`` a world position; RGB ``color`` and intensity I_0."""
    if (toward is None) == (at is None):
        raise ValueError("light: give either toward=(x, y, z) or at=(x, y, z)")
    source = ({"directional": {"toward": [float(v) for v in toward]}} if toward is not None
              else {"point": {"position": [float(v) for v in at]}})
    return {"source": source, "color": [float(c) for c in color], "intensity": float(intensity)}


def lao(volume, tf: Any = None, *, backend: str = "auto", progress: Any = None, **params) -> np.ndarray:
    """Local ambient occlusion (Hernell et al. 2007): one channel. ``params``: directions,
    radius, samples, offset, bias, resolution ("full", "half", "quarter"), emission…;
    ``backend`` where the pass runs."""
    return _pass("lao", volume, tf, "lao", "dvr", "lao", params, backend, progress=progress)


def glp(volume, tf: Any = None, *, backend: str = "auto", progress: Any = None, **params) -> np.ndarray:
    """Global light propagation's light volume (Hernell et al. 2008): RGB, ``[z, y, x, 3]``.
    ``params``: lights (a list of :func:`light`), segment_length, samples, resolution,
    light_dims, scattering…"""
    return _pass("glp", volume, tf, "glp", "dvr", "glp", params, backend, extra={"glp_ambient": False},
                 progress=progress)


def dao(volume, tf: Any = None, *, cache: Any = True, progress: Any = None, **params) -> np.ndarray:
    """Dynamic ambient occlusion with colour bleeding (Ropinski et al. 2008): the ambient
    light I_rgb, ``[z, y, x, 3]``. ``params``: radius, bits, packed_bins, code_words, falloff,
    bleeding…; ``cache`` True (the shared cache folder), False or a file path."""
    return _pass("dao", volume, tf, "dao", "dvr", "dao", params, dao_cache=cache, progress=progress)


def vicinity(volume, *, progress: Any = None, **params) -> np.ndarray:
    """Vicinity shading (Stewart 2003), for every iso-value at once: one channel.
    ``params``: directions, radius."""
    return _pass("vicinity", volume, None, "vicinity", "iso", "vicinity", params, progress=progress)
