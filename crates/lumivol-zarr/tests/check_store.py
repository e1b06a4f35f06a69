"""Reads an OME-Zarr store with the Python `ome-zarr` reader and prints what it found as one
JSON line, for tests/python.rs to compare with what lumivol wrote:

    python check_store.py STORE

{"version": ..., "axes": [...], "levels": [{"shape": [...], "sum": S, "corner": [...],
"transforms": [...]}, ...]}
"""
import json
import sys

import numpy as np
from ome_zarr.io import parse_url
from ome_zarr.reader import Multiscales, Reader

location = parse_url(sys.argv[1])
if location is None:
    sys.exit(f"not a store: {sys.argv[1]}")
nodes = list(Reader(location)())
image = next(n for n in nodes if any(isinstance(s, Multiscales) for s in n.specs))
ms = image.metadata
levels = []
for i, arr in enumerate(image.data):
    a = np.asarray(arr)
    levels.append({
        "shape": list(a.shape),
        "sum": float(a.astype(np.float64).sum()),
        "corner": [float(v) for v in a.reshape(-1)[:4]],
        "transforms": ms["coordinateTransformations"][i],
    })
print(json.dumps({"axes": ms["axes"], "levels": levels, "version": location.version}))
