"""Writes an OME-Zarr store with the Python `ome-zarr` and `zarr` packages, for
tests/python.rs: a generated volume whose voxels the Rust test knows in closed form.

    python make_store.py OUT v04|v05|v05-sharded

Voxel (t, c, z, y, x) of level 0 is (7x + 13y + 29z + 1000c + 500t) mod 4096 (uint16); level 1
is level 0 at (2x, 2y, 2z) (decimation, so the test knows it exactly). Axes tczyx for v04,
czyx for v05; blosc (v04), gzip (v05) or zstd in shards (v05-sharded); x, y, z in micrometres, scale (0.5, 0.75, 1.25) at level 0 (x, y, z),
translation (10, -5, 3), both doubled / shifted by half a voxel at level 1.
"""
import sys

import numpy as np
import zarr
from numcodecs import Blosc
from zarr.codecs import GzipCodec
from ome_zarr.format import FormatV04, FormatV05
from ome_zarr.writer import write_multiscale

out, variant = sys.argv[1], sys.argv[2]
nx, ny, nz = 37, 29, 23
nt = 2 if variant == "v04" else 1
z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
base = 7 * x + 13 * y + 29 * z
full = np.stack([np.stack([(base + 1000 * c + 500 * t) % 4096 for c in range(2)]) for t in range(nt)])
full = full.astype(np.uint16)
if variant != "v04":
    full = full[0]  # czyx
axes = "tczyx" if variant == "v04" else "czyx"
lead = [1.0] * (len(axes) - 3)
s0 = lead + [1.25, 0.75, 0.5]
t0 = [0.0] * len(lead) + [3.0, -5.0, 10.0]
s1 = lead + [2.5, 1.5, 1.0]
t1 = [0.0] * len(lead) + [3.625, -4.625, 10.25]
pyramid = [full, full[..., ::2, ::2, ::2].copy()]
transforms = [
    [{"type": "scale", "scale": s0}, {"type": "translation", "translation": t0}],
    [{"type": "scale", "scale": s1}, {"type": "translation", "translation": t1}],
]
chunks = tuple([1] * len(lead) + [8, 16, 16])
if variant == "v04":
    fmt = FormatV04()
    group = zarr.open_group(out, mode="w", zarr_format=2)
    options = {"chunks": chunks, "compressor": Blosc(cname="lz4", clevel=5, shuffle=Blosc.SHUFFLE)}
else:
    fmt = FormatV05()
    group = zarr.open_group(out, mode="w", zarr_format=3)
    options = {"chunks": chunks}
    if variant == "v05":
        options["compressor"] = GzipCodec(level=5)
    if variant == "v05-sharded":
        options["shards"] = tuple([1] * len(lead) + [16, 32, 32])
units = {a: "micrometer" for a in "zyx"}
write_multiscale(
    pyramid, group, fmt=fmt, axes=axes, coordinate_transformations=transforms,
    storage_options=options, name="generated", axes_units=units,
)
