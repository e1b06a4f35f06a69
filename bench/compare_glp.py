#!/usr/bin/env python3
"""Side-by-side comparison of lumivol's global light propagation (shadows, optionally
first-order scattering, with LAO: `--shading glp`) and VTK's volumetric shadows
(vtkGPUVolumeRayCastMapper with SetVolumetricScatteringBlending), on the same scene, in one
run (this machine's timings swing by up to 2x between runs).

VTK recomputes its shadows at every frame, whatever changed. lumivol computes the light
volume once per light or transfer-function change and the LAO volume once per τ change; a
camera move only re-renders. Three figures per renderer, each measured (none derived from
another):

* first frame: everything computed. VTK: its first Render() (the setup: τ tables, gradients,
  shadows, the frame). lumivol: an empty session over the loaded volume to the first picture
  (brick grid, normals, τ tables, LAO, the light volume, the frame).
* camera-only frame: the camera turned by 0.01° (lumivol: the frame alone).
* light change: the light turned by 0.5° about z (lumivol: a new light direction each time,
  so the light volume again + a frame; LAO is kept, the JSON line's counters say so).

lumivol's figures come from the engine's glp_frames example (one session, the picture
byte-identical to `lumivol render --shading glp`'s), VTK's from vtk_render.py.

    python3 bench/compare_glp.py [--volume FILE] [--tf FILE] [--size 512x512] [--rounds 2]

Needs a release build of lumivol's glp_frames (cargo build --release -p lumivol-engine
--example glp_frames; found beside --lumivol, in examples/) and VTK in --vtk-python
(bench/README.md). Prints a Markdown table, writes the pictures to --pictures (PNG) and the
raw JSON lines to --json.
"""
import argparse
import json
import os
import sys

from compare_vtk import HERE, ROOT, run_json


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--volume", default=os.path.join(ROOT, "..", "shared", "data", "ct", "bonsai.nii.gz"))
    p.add_argument("--tf", default=os.path.join(HERE, "tf", "bonsai.json"))
    p.add_argument("--size", default="512x512")
    p.add_argument("--light", default="1,-1,1", help="direction toward the light, world")
    p.add_argument("--scatter", default="8", help="lumivol --glp-scatter-radius (0: shadows only)")
    p.add_argument("--blend", default="1.0", help="VTK SetVolumetricScatteringBlending")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument("--frames", type=int, default=3)
    p.add_argument("--backend", default="cpu", help="lumivol --backend")
    p.add_argument("--lumivol", default=os.path.join(os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target")), "release", "lumivol"))
    p.add_argument("--glp-frames", default=None,
                   help="the glp_frames example (default: examples/glp_frames beside --lumivol)")
    p.add_argument("--vtk-python", default="/var/tmp/vtk-venv/bin/python")
    p.add_argument("--pictures", default="/tmp", help="folder for glp_lumivol.png and glp_vtk.png")
    p.add_argument("--json", default=None, help="append the raw JSON lines to this file")
    a = p.parse_args()

    frames_bin = a.glp_frames or os.path.join(os.path.dirname(a.lumivol), "examples", "glp_frames")
    rows = {}
    raw = []
    lum_png = os.path.join(a.pictures, "glp_lumivol.png")
    vtk_png = os.path.join(a.pictures, "glp_vtk.png")
    for r in range(a.rounds):
        lum = run_json([frames_bin, a.volume, "--backend", a.backend, "--tf", a.tf, "--size", a.size,
                        "--light", a.light, "--scatter", a.scatter, "--frames", str(a.frames), "--out", lum_png])
        cam = run_json([a.vtk_python, os.path.join(HERE, "vtk_render.py"), a.volume, "--tf", a.tf, "--size", a.size,
                        "--shadows", a.blend, "--light", a.light, "--frames", str(a.frames), "--out", vtk_png])
        lit = run_json([a.vtk_python, os.path.join(HERE, "vtk_render.py"), a.volume, "--tf", a.tf, "--size", a.size,
                        "--shadows", a.blend, "--light", a.light, "--vary", "light", "--frames", str(a.frames)])
        raw += [dict(lum, round=r), dict(cam, round=r), dict(lit, round=r)]
        add = lambda k, v: rows.setdefault(k, []).append(v)
        add(("lumivol", "first"), lum["first_ms"] / 1e3)
        add(("lumivol", "camera"), lum["camera_min_ms"] / 1e3)
        add(("lumivol", "light"), lum["light_min_ms"] / 1e3)
        add(("vtk", "first"), cam["warmup_s"])
        add(("vtk", "camera"), cam["min_s"])
        add(("vtk", "light"), lit["min_s"])
    print(f"| {a.size}, {os.path.basename(a.volume)} | lumivol (s, best of {a.rounds}) | VTK (s) | VTK / lumivol |")
    print("|---|---|---|---|")
    for what, label in (("first", "first frame"), ("camera", "camera-only frame"), ("light", "light change + frame")):
        l, v = min(rows[("lumivol", what)]), min(rows[("vtk", what)])
        print(f"| {label} | {l:.3f} | {v:.3f} | {v / l:.1f}x |")
    print(f"\npictures: {lum_png}, {vtk_png}")
    if a.json:
        with open(a.json, "a") as f:
            for line in raw:
                f.write(json.dumps(line) + "\n")


if __name__ == "__main__":
    sys.exit(main())
