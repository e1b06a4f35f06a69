#!/usr/bin/env python3
"""lumivol beside PyVista's ``add_volume`` on the same numpy volume and view (issue #19).

Both renderers get the same C-ordered numpy array ``[z, y, x]`` with the file's spacing, at
origin 0 with identity axes (so the file's orientation plays no part), the same camera
(lumivol's orbit: focal point the box centre, ``eye = c + d (sin az cos el, -cos az cos el,
sin el)``, vertical view angle 30°, the bounding sphere fitting the view), the same τ (our
JSON's piecewise-linear colour and opacity, opacity per smallest spacing: VTK's scalar opacity
unit distance), the same step (0.5 of the smallest spacing, no automatic adjustment), Phong
shading with VTK's default headlight and material (ambient 0.2, diffuse 0.7, specular 0.2,
power 16), black background. PyVista has no ambient occlusion or shadows, so only local
shading is compared.

PyVista is timed with two mappers: ``fixed_point`` (VTK's CPU ray caster) and ``smart`` (what
``add_volume`` picks by default: VTK's GPU ray caster, here on Mesa's software OpenGL). Each
round renders ``--frames`` frames with each renderer in turn, the camera nudged 0.01° a frame
so no frame is a cached copy; the median over all rounds is reported. The pictures of the
last frame go to ``--out`` with the PSNR of each against lumivol's.

Needs the lumivol package on PYTHONPATH (``crates/lumivol-py/python`` with its built module,
see ``.ci/python-tests``) and ``pip install pyvista`` in the same environment; offscreen
rendering needs ``libosmesa6`` (``VTK_DEFAULT_OPENGL_WINDOW=vtkOSOpenGLRenderWindow``, set
here by default)::

    PYTHONPATH=crates/lumivol-py/python /var/tmp/pv-venv/bin/python bench/pyvista_compare.py \\
        ../shared/data/ct/bonsai.nii.gz --tf bench/tf/bonsai.json --out bench/runs
"""

import argparse
import datetime
import json
import math
import os
import pathlib
import platform
import statistics
import subprocess
import time

os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkOSOpenGLRenderWindow")

import numpy as np  # noqa: E402
import pyvista as pv  # noqa: E402
import vtk  # noqa: E402

import lumivol  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[1]


def camera(shape_zyx, spacing, az, el, fov=30.0):
    """lumivol's orbit camera for a box at origin 0: (position, focal point, view up)."""
    nz, ny, nx = shape_zyx
    ext = [(nx - 1) * spacing[0], (ny - 1) * spacing[1], (nz - 1) * spacing[2]]
    c = [e / 2.0 for e in ext]
    r = 0.5 * math.sqrt(sum(e * e for e in ext))
    d = r / math.sin(math.radians(fov) / 2.0)
    a, e = math.radians(az), math.radians(el)
    v = (math.sin(a) * math.cos(e), -math.cos(a) * math.cos(e), math.sin(e))
    return [c[i] + d * v[i] for i in range(3)], c, (0.0, 0.0, 1.0)


def vtk_tf(tf, value_range):
    """Our JSON τ as VTK's colour and opacity functions (piecewise linear in RGB, clamped)."""
    lo, hi = value_range
    at = (lambda x: lo + x * (hi - lo)) if tf.get("space") == "normalized" else (lambda x: x)
    ctf = vtk.vtkColorTransferFunction()
    ctf.SetColorSpaceToRGB()
    for x, r, g, b in tf["color"]:
        ctf.AddRGBPoint(at(x), r, g, b)
    otf = vtk.vtkPiecewiseFunction()
    for x, a in tf["opacity"]:
        otf.AddPoint(at(x), a)
    return ctf, otf


class PyVistaSide:
    def __init__(self, arr, spacing, tf, args, mapper):
        nz, ny, nx = arr.shape
        grid = pv.ImageData(dimensions=(nx, ny, nz), spacing=spacing, origin=(0.0, 0.0, 0.0))
        grid.point_data["v"] = arr.ravel(order="C")  # x fastest: numpy's C order of [z, y, x]
        self.pl = pv.Plotter(off_screen=True, window_size=list(args.size))
        self.pl.background_color = "black"
        actor = self.pl.add_volume(grid, scalars="v", mapper=mapper, show_scalar_bar=False)
        step = args.step * min(spacing)
        m = actor.mapper
        m.SetAutoAdjustSampleDistances(0)
        m.SetSampleDistance(step)
        if mapper == "fixed_point":
            m.SetImageSampleDistance(1.0)
            m.SetMinimumImageSampleDistance(1.0)
            m.SetMaximumImageSampleDistance(1.0)
            m.SetNumberOfThreads(len(os.sched_getaffinity(0)))
        elif hasattr(m, "SetUseJittering"):
            m.SetUseJittering(0)
        prop = actor.prop
        ctf, otf = vtk_tf(tf, (float(arr.min()), float(arr.max())))
        prop.SetColor(ctf)
        prop.SetScalarOpacity(otf)
        prop.SetScalarOpacityUnitDistance(min(spacing))
        prop.SetInterpolationTypeToLinear()
        prop.ShadeOn()
        prop.SetAmbient(0.2)
        prop.SetDiffuse(0.7)
        prop.SetSpecular(0.2)
        prop.SetSpecularPower(16.0)
        self.shape, self.spacing = arr.shape, spacing

    def frame(self, az, el):
        pos, focal, up = camera(self.shape, self.spacing, az, el)
        cam = self.pl.camera
        cam.position, cam.focal_point, cam.up = pos, focal, up
        cam.view_angle = 30.0
        t = time.perf_counter()
        self.pl.render()
        img = self.pl.screenshot(return_img=True)  # reads the frame back: the frame is done
        return time.perf_counter() - t, img


class LumivolSide:
    def __init__(self, arr, spacing, tf, args):
        self.vol = lumivol.Volume(arr, spacing=spacing)  # origin 0, identity axes, shared memory
        self.session = lumivol.Session(self.vol, backend=args.backend)
        self.tf, self.args = tf, args

    def frame(self, az, el):
        t = time.perf_counter()
        img = self.session.render(tf=self.tf, shading="phong", camera=(az, el), size=tuple(self.args.size),
                                  step=self.args.step, progress=False)
        return time.perf_counter() - t, np.asarray(img)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("input")
    p.add_argument("--tf", required=True)
    p.add_argument("--size", type=int, nargs=2, default=(512, 512))
    p.add_argument("--step", type=float, default=0.5)
    p.add_argument("--azimuth", type=float, default=30.0)
    p.add_argument("--elevation", type=float, default=20.0)
    p.add_argument("--frames", type=int, default=5)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--backend", default="cpu", help="lumivol's frame backend")
    p.add_argument("--out", default="bench/runs", help="folder for the stored run and pictures")
    args = p.parse_args()
    load_before = os.getloadavg()

    src = lumivol.open(args.input)
    arr = np.ascontiguousarray(src.to_numpy())
    spacing = tuple(float(s) for s in src.spacing)
    tf = json.loads(pathlib.Path(args.tf).read_text())
    sides = {
        "lumivol": LumivolSide(arr, spacing, tf, args),
        "pyvista fixed_point": PyVistaSide(arr, spacing, tf, args, "fixed_point"),
        "pyvista smart": PyVistaSide(arr, spacing, tf, args, "smart"),
    }
    times = {k: [] for k in sides}
    last = {}
    for k, s in sides.items():  # warm-up: first frames build gradients, textures, pipelines
        s.frame(args.azimuth, args.elevation)
    for r in range(args.rounds):
        for k, s in sides.items():
            for i in range(args.frames):
                dt, img = s.frame(args.azimuth + 0.01 * (i + 1), args.elevation)
                times[k].append(dt)
                last[k] = img
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stamp = datetime.date.today().isoformat()
    ref = last["lumivol"][..., :3]
    result = {
        "command": "bench/pyvista_compare.py " + " ".join(os.sys.argv[1:]),
        "date": datetime.datetime.now().isoformat(timespec="seconds"),
        "commit": subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                                 text=True).stdout.strip(),
        "cpu": next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")),
                    platform.processor()),
        "cores": len(os.sched_getaffinity(0)),
        "load_before": load_before,
        "pyvista": pv.__version__, "vtk": vtk.vtkVersion.GetVTKVersion(),
        "input": args.input, "size": list(args.size), "step": args.step,
        "camera": [args.azimuth, args.elevation], "frames": args.frames * args.rounds,
        "lumivol_renderer": sides["lumivol"].session.renderer,
        "median_ms": {k: 1000 * statistics.median(v) for k, v in times.items()},
        "min_ms": {k: 1000 * min(v) for k, v in times.items()},
        "psnr_vs_lumivol": {},
    }
    for k, img in last.items():
        name = k.replace(" ", "_")
        rgba = np.dstack([img[..., :3], np.full(img.shape[:2], 255, np.uint8)])
        np.ascontiguousarray(rgba).view(lumivol.Image).save(out / f"pyvista_compare-{name}.png")
        if k != "lumivol":
            result["psnr_vs_lumivol"][k] = lumivol.psnr(ref, img[..., :3])
    result["load_after"] = os.getloadavg()
    (out / f"pyvista_compare-{stamp}.json").write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
