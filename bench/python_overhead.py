"""The Python package's call overhead against the CLI's frame time, on the same scene.

    python bench/python_overhead.py [--cli PATH] [--volume PATH] [--tf FILE] [--size 512] [--repeat 10]

The CLI reports its per-frame render times (`lumivol render --timings --repeat N`: the
engine's `Session::render`, without loading or writing the PNG); the package's time per frame
is the wall time of `Session.render(scene)` from Python: the scene's JSON checked, the view
made, the frame rendered off the GIL, the pixels handed to numpy. Both take the median of
--repeat frames after one warm-up frame, on the CPU backend, in the same build profile. The
overhead is (Python − CLI) / CLI. Prints one JSON line.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import lumivol

HERE = os.path.dirname(os.path.abspath(__file__))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cli", default=os.environ.get("LUMIVOL_CLI", "lumivol"))
    ap.add_argument("--volume", default=os.path.join(HERE, "..", "..", "shared", "data", "ct", "bonsai.nii.gz"))
    ap.add_argument("--tf", default=os.path.join(HERE, "tf", "bonsai.json"))
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--shading", default="phong")
    ap.add_argument("--repeat", type=int, default=10)
    a = ap.parse_args()

    vol = lumivol.open(a.volume)
    session = lumivol.Session(vol, backend="cpu")
    scene = session.scene(tf=a.tf, shading=a.shading, size=(a.size, a.size))
    session.render(scene)  # warm-up: normals, brick grid, τ tables
    py_ms = []
    for _ in range(a.repeat):
        t = time.perf_counter()
        session.render(scene)
        py_ms.append((time.perf_counter() - t) * 1e3)

    with tempfile.TemporaryDirectory() as d:
        out = subprocess.run(
            [a.cli, "render", a.volume, "--tf", a.tf, "--shading", a.shading, "--size", f"{a.size}x{a.size}",
             "--backend", "cpu", "--timings", "--repeat", str(a.repeat + 1), "--out", os.path.join(d, "x.png")],
            check=True, capture_output=True, text=True,
        ).stdout
    cli = json.loads(out.strip().splitlines()[-1])
    cli_ms = cli["render_ms"][1:]  # the first frame builds what the warm-up built
    py_med, cli_med = statistics.median(py_ms), statistics.median(cli_ms)
    print(json.dumps({
        "volume": os.path.basename(a.volume),
        "size": a.size,
        "shading": a.shading,
        "renderer": session.renderer,
        "python_ms": py_ms,
        "cli_ms": cli_ms,
        "python_median_ms": py_med,
        "cli_median_ms": cli_med,
        "python_min_ms": min(py_ms),
        "cli_min_ms": min(cli_ms),
        "overhead_median": (py_med - cli_med) / cli_med,
        "overhead_min": (min(py_ms) - min(cli_ms)) / min(cli_ms),
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main())
