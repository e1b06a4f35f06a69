#!/usr/bin/env python3
"""Side-by-side speed comparison of lumivol's CPU ray caster and VTK's
vtkFixedPointVolumeRayCastMapper on the same scene, in one run.

This machine's timings swing by up to 2x from run to run, so the two renderers are run
alternately, several rounds each, and the best and median frame of each are reported.
Both render the same volume with the same transfer function (bench/tf/*.json, opacity per
smallest voxel spacing), camera (VTK orbit convention), image size and step, shaded with
ambient 0.2, diffuse 0.7, specular 0.2, power 16 under a headlight.

    python3 bench/compare_vtk.py [--volume FILE] [--tf FILE] [--rounds 3] [--frames 5]

Needs: a release build of lumivol (cargo build --release -p lumivol-cli) and VTK in the
Python given by --vtk-python (see bench/README.md). Prints a Markdown table and writes the
raw JSON lines to --json.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def run_json(cmd):
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--volume", default=os.path.join(ROOT, "..", "shared", "data", "ct", "bonsai.nii.gz"))
    p.add_argument("--tf", default=os.path.join(HERE, "tf", "bonsai.json"))
    p.add_argument("--size", default="512x512")
    p.add_argument("--step", default="0.5")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--frames", type=int, default=5)
    p.add_argument("--lumivol", default=os.path.join(os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target")), "release", "lumivol"))
    p.add_argument("--vtk-python", default="/var/tmp/vtk-venv/bin/python")
    p.add_argument("--json", default=None, help="append the raw JSON lines to this file")
    a = p.parse_args()

    rows = {}
    raw = []
    for shade in ("off", "on"):
        for r in range(a.rounds):
            lum = run_json([a.lumivol, "render", a.volume, "--backend", "cpu", "--tf", a.tf, "--size", a.size, "--step", a.step,
                            "--shading", "phong" if shade == "on" else "none", "--timings",
                            "--repeat", str(a.frames), "--out", "/tmp/lumivol_bench.png"])
            vtk = run_json([a.vtk_python, os.path.join(HERE, "vtk_render.py"), a.volume, "--tf", a.tf,
                            "--size", a.size, "--step", a.step, "--shade", shade, "--frames", str(a.frames),
                            "--out", "/tmp/vtk_bench.png"])
            raw += [dict(lum, round=r, shade=shade), dict(vtk, round=r, shade=shade)]
            rows.setdefault(("lumivol", shade), []).extend(ms / 1e3 for ms in lum["render_ms"])
            rows.setdefault(("vtk", shade), []).extend(vtk["frames_s"])
            rows.setdefault(("lumivol-mem", shade), []).append(lum["peak_rss_mib"])
            rows.setdefault(("vtk-mem", shade), []).append(vtk["peak_rss_mb"])
            rows.setdefault(("samples", shade), []).append(lum["samples"])
    print(f"| shading | lumivol best / median (s) | VTK best / median (s) | VTK / lumivol (best) | "
          f"lumivol samples/s | peak RSS lumivol / VTK (MiB) |")
    print("|---|---|---|---|---|---|")
    for shade in ("off", "on"):
        l, v = rows[("lumivol", shade)], rows[("vtk", shade)]
        sps = rows[("samples", shade)][0] / min(l)
        print(f"| {'Phong' if shade == 'on' else 'none'} | {min(l):.3f} / {statistics.median(l):.3f} | "
              f"{min(v):.3f} / {statistics.median(v):.3f} | {min(v) / min(l):.2f}x | {sps / 1e6:.1f} M | "
              f"{max(rows[('lumivol-mem', shade)]):.0f} / {max(rows[('vtk-mem', shade)]):.0f} |")
    if a.json:
        with open(a.json, "a") as f:
            for line in raw:
                f.write(json.dumps(line) + "\n")


if __name__ == "__main__":
    sys.exit(main())
