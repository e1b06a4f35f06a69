"""Batch rendering on dask.distributed: a directory of studies, or a turntable of one.

    python examples/python/dask_batch.py ../shared/data/ct --out pictures/
    python examples/python/dask_batch.py ../shared/data/ct/bonsai.nii.gz --turntable 36 --out turntable/
    python examples/python/dask_batch.py DIR --address tcp://scheduler:8786   # an existing cluster

Without --address it starts a LocalCluster of --workers processes (one thread each: lumivol
already uses every core of a worker). Volumes travel by path (each worker reads its own
study) and scenes as JSON, so the same code runs unchanged on a multi-machine cluster whose
workers see the same files.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import lumivol

EXTENSIONS = (".nii", ".nii.gz", ".nrrd", ".nhdr", ".mha", ".mhd", ".vtk", ".vti", ".slc")


def render_study(path: str, out: str, shading: str, size: int) -> tuple[str, float]:
    """On a worker: reads one study, renders it with the auto transfer function, writes a PNG."""
    t = time.perf_counter()
    vol = lumivol.open(path)
    lumivol.render(vol, shading=shading, size=(size, size)).save(out)
    return out, time.perf_counter() - t


def render_scene(scene: lumivol.Scene, out: str) -> tuple[str, float]:
    """On a worker: renders one scene (its volume read from the scene's input path)."""
    t = time.perf_counter()
    lumivol.render(scene).save(out)
    return out, time.perf_counter() - t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("input", help="a directory of volumes, or one volume with --turntable")
    ap.add_argument("--out", default="pictures", help="output folder (created)")
    ap.add_argument("--shading", default="phong")
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--turntable", type=int, default=0, help="render N azimuths of one volume")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--address", help="an existing scheduler instead of a LocalCluster")
    a = ap.parse_args()

    from dask.distributed import Client, LocalCluster

    os.makedirs(a.out, exist_ok=True)
    cluster = None if a.address else LocalCluster(n_workers=a.workers, threads_per_worker=1,
                                                   dashboard_address=None)
    with Client(a.address or cluster) as client:
        t0 = time.perf_counter()
        if a.turntable:
            base = lumivol.Session(lumivol.open(a.input)).scene(shading=a.shading, size=(a.size, a.size))
            scenes = [base.with_camera((360.0 * k / a.turntable, 20.0)) for k in range(a.turntable)]
            outs = [os.path.join(a.out, f"frame{k:04d}.png") for k in range(a.turntable)]
            futures = client.map(render_scene, scenes, outs)
        else:
            paths = sorted(os.path.join(a.input, f) for f in os.listdir(a.input) if f.lower().endswith(EXTENSIONS))
            outs = [os.path.join(a.out, os.path.basename(p).split(".")[0] + ".png") for p in paths]
            futures = client.map(render_study, paths, outs, shading=a.shading, size=a.size)
        results = client.gather(futures)
        wall = time.perf_counter() - t0
    if cluster is not None:
        cluster.close()
    busy = sum(t for _, t in results)
    for out, t in results:
        print(f"{out}: {t:.2f} s")
    print(f"{len(results)} pictures in {wall:.2f} s on the cluster ({busy:.2f} s of work)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
