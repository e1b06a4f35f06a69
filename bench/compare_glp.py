#!/usr/bin/env python3
"""Side-by-side comparison of lumivol's global light propagation (shadows, optionally
first-order scattering, with LAO: `--shading glp`) and VTK's volumetric shadows
(vtkGPUVolumeRayCastMapper with SetVolumetricScatteringBlending), on the same scene, in one
run (this machine's timings swing by up to 2x between runs).

VTK recomputes its shadows at every frame, whatever changed. lumivol computes the light
volume once per light or transfer-function change and the LAO volume once per τ change; a
camera move only re-renders. So three figures per renderer:

* first frame: everything computed (lumivol: LAO + light volume + frame);
* camera-only frame: the camera moves (lumivol: the frame alone);
* light change: the light moves (lumivol: the light volume again + a frame; LAO is kept).

    python3 bench/compare_glp.py [--volume FILE] [--tf FILE] [--size 512x512] [--rounds 2]

Needs a release build of lumivol and VTK in --vtk-python (bench/README.md). Prints a Markdown
table, writes the pictures to --pictures (PNG) and the raw JSON lines to --json.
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
    p.add_argument("--vtk-python", default="/var/tmp/vtk-venv/bin/python")
    p.add_argument("--pictures", default="/tmp", help="folder for glp_lumivol.png and glp_vtk.png")
    p.add_argument("--json", default=None, help="append the raw JSON lines to this file")
    a = p.parse_args()

    rows = {}
    raw = []
    lum_png = os.path.join(a.pictures, "glp_lumivol.png")
    vtk_png = os.path.join(a.pictures, "glp_vtk.png")
    for r in range(a.rounds):
        lum = run_json([a.lumivol, "render", a.volume, "--backend", a.backend, "--tf", a.tf, "--size", a.size,
                        "--shading", "glp", "--glp-light", "dir:" + a.light, "--glp-scatter-radius", a.scatter,
                        "--timings", "--repeat", str(a.frames), "--out", lum_png])
        cam = run_json([a.vtk_python, os.path.join(HERE, "vtk_render.py"), a.volume, "--tf", a.tf, "--size", a.size,
                        "--shadows", a.blend, "--light", a.light, "--frames", str(a.frames), "--out", vtk_png])
        lit = run_json([a.vtk_python, os.path.join(HERE, "vtk_render.py"), a.volume, "--tf", a.tf, "--size", a.size,
                        "--shadows", a.blend, "--light", a.light, "--vary", "light", "--frames", str(a.frames)])
        raw += [dict(lum, round=r), dict(cam, round=r), dict(lit, round=r)]
        frame = min(lum["render_ms"]) / 1e3
        add = lambda k, v: rows.setdefault(k, []).append(v)
        add(("lumivol", "first"), (lum["illum_ms"] + lum["render_ms"][0]) / 1e3)
        add(("lumivol", "camera"), frame)
        add(("lumivol", "light"), lum["glp_ms"] / 1e3 + frame)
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
