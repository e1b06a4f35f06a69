"""The rendered picture: a numpy ``(H, W, 4)`` uint8 array that Jupyter shows inline."""

from __future__ import annotations

import os

import numpy as np

from . import _lumivol as _native


class Image(np.ndarray):
    """A rendered picture, ``(H, W, 4)`` uint8 RGBA, rows top to bottom: a numpy array in
    every respect, plus ``_repr_png_`` (Jupyter shows it) and :meth:`save`."""

    def _repr_png_(self) -> bytes | None:
        if self.ndim != 3 or self.shape[2] not in (3, 4) or self.dtype != np.uint8:
            return None
        return _native.png_bytes(np.ascontiguousarray(self.view(np.ndarray)))

    def png(self) -> bytes:
        """The picture as PNG bytes (the bytes ``lumivol render`` writes)."""
        data = self._repr_png_()
        if data is None:
            raise ValueError(f"an image of shape {self.shape} and dtype {self.dtype} is not a picture")
        return data

    def save(self, path: str | os.PathLike) -> None:
        """Writes the picture as PNG."""
        with open(path, "wb") as f:
            f.write(self.png())


def wrap(array: np.ndarray) -> Image:
    """``array`` viewed as an :class:`Image` (no copy)."""
    return array.view(Image)
