"""Image metrics as ``lumivol compare`` computes them (``lumivol_core::metrics``): RMSE, PSNR
and the largest difference over RGB, SSIM of the luma, mean CIELAB ΔE76.

Images are ``(H, W, 3|4)`` arrays: uint8 (read as value/255, as the CLI reads PNGs) or floats
in 0..1; alpha is ignored.
"""

from __future__ import annotations

import numpy as np

from . import _lumivol as _native


def _rgb(img, what: str) -> np.ndarray:
    a = np.asarray(img)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ValueError(f"{what}: expected an (H, W, 3) or (H, W, 4) image, got shape {a.shape}")
    a = a[..., :3]
    if a.dtype == np.uint8:
        a = a.astype(np.float32) / np.float32(255.0)
    elif np.issubdtype(a.dtype, np.floating):
        a = a.astype(np.float32)
    else:
        raise ValueError(f"{what}: expected uint8 or float pixels, got {a.dtype}")
    return np.ascontiguousarray(a)


def compare(image, reference) -> dict:
    """``{"rmse", "psnr", "ssim", "max_abs", "mean_delta_e"}`` of ``image`` against
    ``reference`` (the JSON line ``lumivol compare`` prints)."""
    return _native.compare(_rgb(image, "image"), _rgb(reference, "reference"))


def psnr(image, reference) -> float:
    """Peak signal-to-noise ratio in dB, 20·log10(1/RMSE); inf for identical images."""
    return compare(image, reference)["psnr"]


def ssim(image, reference) -> float:
    """Mean structural similarity of the luma (Wang et al. 2004), 1 for identical images."""
    return compare(image, reference)["ssim"]
