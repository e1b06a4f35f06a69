#!/usr/bin/env python3
"""Render one lumivol benchmark scene with VTK and time it.

This is the VTK side of the lumivol speed comparison. It sets up the scene exactly
as lumivol defines it (camera, transfer function, step, shading), renders it with
VTK's CPU ray caster ``vtkFixedPointVolumeRayCastMapper`` (or, for reference,
``vtkGPUVolumeRayCastMapper``), and prints one JSON line with the timings.

Only ``vtk`` and the Python standard library are used. Offscreen rendering needs an
OpenGL window class that works without a display; on a headless Linux machine with
``libosmesa6`` installed that is ``vtkOSOpenGLRenderWindow``, which this script
selects by default through ``VTK_DEFAULT_OPENGL_WINDOW`` (set that variable yourself
to override it).

Scene definition (lumivol's, in VTK's conventions):

* Volume: voxel ``(i, j, k)`` sits at world ``(i*sx, j*sy, k*sz)`` — spacing from the
  file, origin 0, identity direction (the NIfTI qform/sform is ignored on purpose).
  The volume's bounds are those of the voxel centres, ``[0, (n-1)*spacing]``.
* Camera: focal point ``c`` = centre of the bounds, view-up ``(0, 0, 1)``,
  ``eye = c + d*(sin az*cos el, -cos az*cos el, sin el)``, perspective with vertical
  view angle ``fov``; default ``d = r / sin(fov/2)`` with ``r`` half the diagonal of
  the bounds (the bounding sphere just fits the view vertically).
* Transfer function: lumivol JSON, piecewise linear colour and opacity, where an
  opacity ``a`` is that of a slab one voxel thick (one *smallest* spacing), hence
  ``SetScalarOpacityUnitDistance(min_spacing)``.
* Step: ``step`` voxels of the smallest spacing, i.e. ``step*min_spacing`` in world
  units, no automatic adjustment, one ray per pixel.
* Shading (optional): Blinn-Phong, ambient 0.2, diffuse 0.7, specular 0.2, power 16,
  VTK's default headlight, black background.

Example::

    VTK_DEFAULT_OPENGL_WINDOW=vtkOSOpenGLRenderWindow \\
      /var/tmp/vtk-venv/bin/python bench/vtk_render.py \\
      ../shared/data/ct/bonsai.nii.gz --tf bench/tf/bonsai.json --shade on --out vtk.png
"""

import argparse
import json
import math
import os
import resource
import statistics
import sys
import time

# Must be set before the first render window is created; harmless if vtk ignores it.
os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkOSOpenGLRenderWindow")

import vtk  # noqa: E402  (import after the environment is prepared)


def parse_args(argv=None):
    p = argparse.ArgumentParser(
        description="Render one lumivol benchmark scene with VTK and print its timings as JSON.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("input", nargs="?", help="NIfTI file (.nii or .nii.gz); omit with --synthetic")
    p.add_argument("--synthetic", type=int, metavar="N",
                   help="instead of a file, render an N^3 uint8 volume made by vtkRTAnalyticSource")
    p.add_argument("--tf", metavar="FILE",
                   help="lumivol transfer-function JSON (default: a grey ramp over the data range)")
    p.add_argument("--size", default="512x512", metavar="WxH", help="image size in pixels")
    p.add_argument("--azimuth", type=float, default=30.0, help="camera azimuth, degrees")
    p.add_argument("--elevation", type=float, default=20.0, help="camera elevation, degrees")
    p.add_argument("--distance", type=float, default=None,
                   help="eye-to-centre distance in world units (default: the volume fits the view)")
    p.add_argument("--fov", type=float, default=30.0, help="vertical view angle, degrees")
    p.add_argument("--step", type=float, default=0.5,
                   help="sample step along the ray, in units of the smallest voxel spacing")
    p.add_argument("--shade", choices=["on", "off"], default="off", help="gradient (Phong) shading")
    p.add_argument("--two-sided", choices=["on", "off"], default="on",
                   help="renderer two-sided lighting (VTK's default is on: normals facing away "
                        "from the viewer are flipped before lighting)")
    p.add_argument("--frames", type=int, default=5, help="number of timed renders after the warm-up")
    p.add_argument("--mapper", choices=["fixed", "gpu"], default="fixed",
                   help="fixed: vtkFixedPointVolumeRayCastMapper (CPU); "
                        "gpu: vtkGPUVolumeRayCastMapper (OpenGL, llvmpipe on a machine without GPU)")
    p.add_argument("--threads", type=int, default=None,
                   help="threads for the fixed mapper (default: the cores this process may use)")
    p.add_argument("--out", metavar="PNG", help="write the last frame to this PNG file")
    p.add_argument("--shadows", type=float, default=None, metavar="BLEND",
                   help="volumetric shadows of vtkGPUVolumeRayCastMapper "
                        "(SetVolumetricScatteringBlending, 0..2; implies --mapper gpu and --shade on)")
    p.add_argument("--reach", type=float, default=0.5,
                   help="with --shadows: SetGlobalIlluminationReach (0..1, the fraction of the "
                        "volume a shadow ray travels)")
    p.add_argument("--light", default=None, metavar="X,Y,Z",
                   help="a directional scene light toward X,Y,Z (world) instead of the headlight")
    p.add_argument("--vary", choices=["camera", "light"], default="camera",
                   help="what changes between timed frames: the camera (0.01 degrees) or the "
                        "light (0.5 degrees; needs --light)")
    args = p.parse_args(argv)

    if (args.input is None) == (args.synthetic is None):
        p.error("give either an input file or --synthetic N (not both)")
    if args.synthetic is not None and args.synthetic < 2:
        p.error("--synthetic N needs N >= 2")
    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
        if w <= 0 or h <= 0:
            raise ValueError
    except ValueError:
        p.error("--size must look like 512x512")
    args.width, args.height = w, h
    if args.shadows is not None:
        args.mapper, args.shade = "gpu", "on"
    if args.light is not None:
        try:
            args.light = [float(v) for v in args.light.split(",")]
            if len(args.light) != 3 or not any(args.light):
                raise ValueError
        except ValueError:
            p.error("--light must look like 1,0,0 and be non-zero")
    if args.vary == "light" and args.light is None:
        p.error("--vary light needs --light")
    if args.frames < 1:
        p.error("--frames must be >= 1")
    if args.step <= 0:
        p.error("--step must be > 0")
    if not 0 < args.fov < 180:
        p.error("--fov must be in (0, 180)")
    if args.threads is None:
        try:
            args.threads = len(os.sched_getaffinity(0))
        except AttributeError:
            args.threads = os.cpu_count() or 1
    return args


# --------------------------------------------------------------------------- input


def load_nifti(path):
    """Read a NIfTI file into a vtkImageData laid out as lumivol sees it.

    Returns (image, rescale_slope, rescale_intercept). The image holds the *stored*
    (raw) voxel values; lumivol's data values are ``slope*raw + intercept`` (NIfTI
    scl_slope/scl_inter), which VTK's reader reports but does not apply, so the
    transfer function is mapped to raw values instead (see build_transfer_functions).
    """
    reader = vtk.vtkNIFTIImageReader()
    reader.SetFileName(path)
    reader.Update()
    port = reader.GetOutputPort()

    # VTK reverses the slice order when the header's qfac is -1 (to keep the image
    # right-handed). lumivol uses the file's own voxel order, so undo that.
    if reader.GetQFac() < 0:
        flip = vtk.vtkImageFlip()
        flip.SetInputConnection(port)
        flip.SetFilteredAxis(2)
        flip.Update()
        port = flip.GetOutputPort()
        src = flip
    else:
        src = reader

    image = src.GetOutput()
    # A 4-D file (or vector data) comes out as several components: keep the first.
    if image.GetNumberOfScalarComponents() > 1:
        extract = vtk.vtkImageExtractComponents()
        extract.SetInputConnection(port)
        extract.SetComponents(0)
        extract.Update()
        image = extract.GetOutput()

    out = vtk.vtkImageData()
    out.ShallowCopy(image)
    # Identity geometry: spacing from the header (pixdim, as VTK read it), origin 0,
    # no direction matrix (the mappers would otherwise rotate the volume).
    out.SetSpacing([abs(s) for s in image.GetSpacing()])
    out.SetOrigin(0.0, 0.0, 0.0)
    if hasattr(out, "SetDirectionMatrix"):
        out.SetDirectionMatrix(1, 0, 0, 0, 1, 0, 0, 0, 1)

    slope = reader.GetRescaleSlope()
    inter = reader.GetRescaleIntercept()
    if not math.isfinite(slope) or slope == 0.0:  # NIfTI: scl_slope 0 means "no scaling"
        slope, inter = 1.0, 0.0
    if not math.isfinite(inter):
        inter = 0.0
    return out, slope, inter


def make_synthetic(n):
    """An n^3 uint8 volume without numpy: VTK's analytic "wavelet" scaled to 0..255."""
    src = vtk.vtkRTAnalyticSource()
    src.SetWholeExtent(0, n - 1, 0, n - 1, 0, n - 1)
    src.SetCenter((n - 1) / 2.0, (n - 1) / 2.0, (n - 1) / 2.0)
    src.Update()
    lo, hi = src.GetOutput().GetScalarRange()
    cast = vtk.vtkImageShiftScale()
    cast.SetInputConnection(src.GetOutputPort())
    cast.SetShift(-lo)
    cast.SetScale(255.0 / (hi - lo) if hi > lo else 1.0)
    cast.SetOutputScalarTypeToUnsignedChar()
    cast.ClampOverflowOn()
    cast.Update()
    out = vtk.vtkImageData()
    out.ShallowCopy(cast.GetOutput())
    out.SetSpacing(1.0, 1.0, 1.0)
    out.SetOrigin(0.0, 0.0, 0.0)
    return out


# --------------------------------------------------------------- transfer function


def default_tf():
    """Used when no --tf is given: a grey ramp, transparent below half the data range."""
    return {"name": "default-ramp", "space": "normalized",
            "color": [[0, 0.2, 0.2, 0.2], [1, 1, 1, 1]],
            "opacity": [[0, 0], [0.5, 0], [1, 0.1]]}


def load_tf(path):
    with open(path) as f:
        tf = json.load(f)
    for key in ("color", "opacity"):
        if not isinstance(tf.get(key), list) or not tf[key]:
            raise SystemExit(f"{path}: '{key}' must be a non-empty list")
    if tf.get("space", "value") not in ("value", "normalized"):
        raise SystemExit(f"{path}: 'space' must be 'value' or 'normalized'")
    return tf


def build_transfer_functions(tf, value_range, slope, inter):
    """Map a lumivol TF to vtkColorTransferFunction / vtkPiecewiseFunction.

    lumivol's x are data values (slope*raw + intercept), or fractions of the data's
    [min, max] value range when space is "normalized". The VTK mapper looks the
    transfer functions up with the raw stored values, so every x is converted to
    raw = (value - intercept) / slope. Both functions are piecewise linear in RGB and
    clamp to their end values outside their x range, like lumivol's.
    """
    vmin, vmax = value_range
    normalized = tf.get("space", "value") == "normalized"

    def to_raw(x):
        v = vmin + x * (vmax - vmin) if normalized else x
        return (v - inter) / slope

    ctf = vtk.vtkColorTransferFunction()
    ctf.SetColorSpaceToRGB()
    ctf.ClampingOn()
    for x, r, g, b in sorted(tf["color"], key=lambda p: to_raw(p[0])):
        ctf.AddRGBPoint(to_raw(x), r, g, b)

    otf = vtk.vtkPiecewiseFunction()
    otf.ClampingOn()
    for x, a in sorted(tf["opacity"], key=lambda p: to_raw(p[0])):
        otf.AddPoint(to_raw(x), a)
    return ctf, otf


# ---------------------------------------------------------------------------- scene


def place_camera(camera, image, args):
    """Set the camera exactly as lumivol defines it (see the module docstring)."""
    n = image.GetDimensions()
    sp = image.GetSpacing()
    ext = [(n[i] - 1) * sp[i] for i in range(3)]  # voxel-centre bounds, origin 0
    c = [e / 2.0 for e in ext]
    r = 0.5 * math.sqrt(sum(e * e for e in ext))
    half_fov = math.radians(args.fov) / 2.0
    d = args.distance if args.distance is not None else r / math.sin(half_fov)
    if not d > 0:
        d = 1.0  # a single-voxel volume: any distance shows the same point
    az, el = math.radians(args.azimuth), math.radians(args.elevation)
    dirv = (math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el))
    camera.SetFocalPoint(*c)
    camera.SetPosition(*(c[i] + d * dirv[i] for i in range(3)))
    camera.SetViewUp(0.0, 0.0, 1.0)
    camera.OrthogonalizeViewUp()  # exact for |el| < 90; degenerate at the poles
    camera.ParallelProjectionOff()
    camera.UseHorizontalViewAngleOff()  # ViewAngle is the vertical angle
    camera.SetViewAngle(args.fov)
    return d


def build_pipeline(image, ctf, otf, args):
    min_spacing = min(image.GetSpacing())
    sample = args.step * min_spacing

    if args.mapper == "fixed":
        mapper = vtk.vtkFixedPointVolumeRayCastMapper()
        mapper.SetNumberOfThreads(args.threads)
        mapper.SetImageSampleDistance(1.0)  # one ray per pixel
        mapper.SetMinimumImageSampleDistance(1.0)
        mapper.SetMaximumImageSampleDistance(1.0)
    else:
        mapper = vtk.vtkGPUVolumeRayCastMapper()
        mapper.SetUseJittering(0)
        if args.shadows is not None:
            mapper.SetVolumetricScatteringBlending(args.shadows)
            mapper.SetGlobalIlluminationReach(args.reach)
    mapper.SetInputData(image)
    mapper.SetBlendModeToComposite()
    mapper.SetAutoAdjustSampleDistances(0)
    mapper.SetSampleDistance(sample)
    if hasattr(mapper, "SetInteractiveSampleDistance"):
        mapper.SetInteractiveSampleDistance(sample)
    if hasattr(mapper, "SetLockSampleDistanceToInputSpacing"):
        mapper.SetLockSampleDistanceToInputSpacing(0)

    prop = vtk.vtkVolumeProperty()
    prop.SetColor(ctf)
    prop.SetScalarOpacity(otf)
    # Opacities are per one smallest voxel spacing; the mapper corrects each sample
    # to 1 - (1 - a)^(sample_distance / unit_distance).
    prop.SetScalarOpacityUnitDistance(min_spacing)
    prop.SetInterpolationTypeToLinear()
    prop.IndependentComponentsOn()
    if args.shade == "on":
        prop.ShadeOn()
    else:
        prop.ShadeOff()
    prop.SetAmbient(0.2)
    prop.SetDiffuse(0.7)
    prop.SetSpecular(0.2)
    prop.SetSpecularPower(16.0)

    volume = vtk.vtkVolume()
    volume.SetMapper(mapper)
    volume.SetProperty(prop)

    ren = vtk.vtkRenderer()
    ren.SetBackground(0.0, 0.0, 0.0)
    ren.SetTwoSidedLighting(1 if args.two_sided == "on" else 0)
    ren.AddVolume(volume)  # no light added: the renderer creates its default headlight
    if args.light is not None:
        light = vtk.vtkLight()
        light.SetLightTypeToSceneLight()
        light.PositionalOff()
        ren.AddLight(light)
        ren.SetAutomaticLightCreation(0)

    win = vtk.vtkRenderWindow()
    win.SetOffScreenRendering(1)
    win.SetMultiSamples(0)
    win.SetSize(args.width, args.height)
    win.AddRenderer(ren)
    return mapper, volume, ren, win


def write_png(win, path):
    grab = vtk.vtkWindowToImageFilter()
    grab.SetInput(win)
    grab.SetInputBufferTypeToRGB()
    grab.ReadFrontBufferOff()  # read the back buffer the last Render() drew
    grab.Update()
    writer = vtk.vtkPNGWriter()
    writer.SetFileName(path)
    writer.SetInputConnection(grab.GetOutputPort())
    writer.Write()


def main(argv=None):
    args = parse_args(argv)

    if args.synthetic is not None:
        image, slope, inter = make_synthetic(args.synthetic), 1.0, 0.0
        input_name = f"synthetic:{args.synthetic}"
    else:
        if not os.path.isfile(args.input):
            raise SystemExit(f"no such file: {args.input}")
        image, slope, inter = load_nifti(args.input)
        input_name = args.input

    raw_lo, raw_hi = image.GetScalarRange()
    value_range = sorted((slope * raw_lo + inter, slope * raw_hi + inter))

    tf = load_tf(args.tf) if args.tf else default_tf()
    if tf.get("emission"):
        print("vtk_render: the TF's 'emission' has no VTK equivalent and is ignored",
              file=sys.stderr)
    ctf, otf = build_transfer_functions(tf, value_range, slope, inter)

    mapper, volume, ren, win = build_pipeline(image, ctf, otf, args)
    camera = ren.GetActiveCamera()
    distance = place_camera(camera, image, args)
    light = None
    if args.light is not None:
        light = ren.GetLights().GetItemAsObject(0)
        focal = camera.GetFocalPoint()

        def aim(deg):
            # Rotate the light's direction about world z by deg degrees.
            x, y, z = args.light
            c, s_ = math.cos(math.radians(deg)), math.sin(math.radians(deg))
            d = (c * x - s_ * y, s_ * x + c * y, z)
            light.SetFocalPoint(*focal)
            light.SetPosition(*(focal[i] + d[i] * distance for i in range(3)))
        aim(0.0)
    ren.ResetCameraClippingRange()

    # Warm-up, untimed: the first render builds the transfer-function tables, the
    # space-leaping min/max volume and, when shading, the gradient normals.
    t0 = time.perf_counter()
    win.Render()
    warmup_s = time.perf_counter() - t0

    frames, mapper_frames = [], []
    for i in range(args.frames):
        # A tiny camera change so that each Render() really re-casts every ray;
        # alternating sign keeps the view where it was to within 0.01 degrees.
        if args.vary == "light":
            aim(0.5 if i % 2 == 0 else 0.0)
        else:
            camera.Azimuth(0.01 if i % 2 == 0 else -0.01)
        ren.ResetCameraClippingRange()
        t0 = time.perf_counter()
        win.Render()
        frames.append(time.perf_counter() - t0)
        if hasattr(mapper, "GetTimeToDraw"):
            mapper_frames.append(mapper.GetTimeToDraw())

    if args.out:
        write_png(win, args.out)

    result = {
        "tool": "vtk",
        "vtk_version": vtk.vtkVersion.GetVTKVersion(),
        "mapper": mapper.GetClassName(),
        "input": input_name,
        "dims": list(image.GetDimensions()),
        "spacing": list(image.GetSpacing()),
        "scalar_type": image.GetScalarTypeAsString(),
        "tf": tf.get("name"),
        "size": [args.width, args.height],
        "step": args.step,
        "shade": args.shade == "on",
        "shadows": args.shadows,
        "reach": args.reach if args.shadows is not None else None,
        "light": args.light,
        "vary": args.vary,
        "two_sided": args.two_sided == "on",
        "threads": args.threads if args.mapper == "fixed" else None,
        "azimuth": args.azimuth,
        "elevation": args.elevation,
        "fov": args.fov,
        "distance": distance,
        "render_window": win.GetClassName(),
        "warmup_s": round(warmup_s, 6),
        "frames_s": [round(t, 6) for t in frames],
        "min_s": round(min(frames), 6),
        "median_s": round(statistics.median(frames), 6),
        # The fixed mapper's own timer (ray casting plus drawing its image), if any.
        "mapper_min_s": round(min(mapper_frames), 6) if mapper_frames else None,
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1),
        "out": args.out,
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
