"""Time zarr-python reading a store's level 0 into NumPy, beside lumivol's figure
(`cargo run --profile test -p lumivol-zarr --example zarr_bench -- 256 DIR` writes the stores).

    python bench/zarr_read.py STORE [LEVEL]

Prints one line: the store, the level's shape, the best of three reads in seconds and MiB/s.
"""
import sys
import time

import zarr

store, level = sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else "0"
arr = zarr.open_array(f"{store}/{level}", mode="r")
best = float("inf")
for _ in range(3):
    t = time.perf_counter()
    data = arr[...]
    best = min(best, time.perf_counter() - t)
mib = data.nbytes / 1048576
print(f"{store} level {level} {list(data.shape)}: {best:.3f} s ({mib / best:.0f} MiB/s)")
