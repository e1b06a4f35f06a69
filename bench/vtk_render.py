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

* Volume: voxel ``(i, j, k)`` sits at world ``o + D·(i*sx, j*sy, k*sz)``, lumivol's
  geometry of the file (``lumivol-io``'s NIfTI reader): the affine of the header by
  method 3 (sform), else 2 (qform, with qfac), else 1 (pixdim), converted from NIfTI's RAS
  to lumivol's LPS world (x and y rows negated); spacing = the affine's column lengths,
  ``D`` its unit columns, ``o`` its translation. The voxels stay in the file's order and
  the geometry is the ``vtkVolume``'s user matrix (both mappers honour it). Bonsai's i
  and j axes point along −X and −Y, so without it VTK would look at the other side of
  the pot. ``--geometry identity`` places the volume as earlier versions of this script
  did (origin 0, identity direction): the mirrored view the tests check against.
* Camera: focal point ``c`` = the world position of the volume's central voxel index
  ``(n-1)/2``, view-up ``(0, 0, 1)``, ``eye = c + d*(sin az*cos el, -cos az*cos el, sin el)``
  (``lumivol-core``'s ``Camera::orbit``), perspective with vertical view angle ``fov``;
  default ``d = r / sin(fov/2)`` with ``r`` half the diagonal of the world bounding box of
  the voxel centres (``Volume::world_bounds``: the bounding sphere just fits the view).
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
import gzip
import json
import math
import os
import resource
import statistics
import struct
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
    p.add_argument("--geometry", choices=["file", "identity"], default="file",
                   help="file: the header's orientation and origin in lumivol's LPS world, as "
                        "lumivol places the volume; identity: origin 0, identity direction (the "
                        "mirrored view earlier versions of this script rendered; for tests)")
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


def nifti_geometry(path):
    """lumivol's geometry of a NIfTI-1 file, read from its header (``lumivol-io``'s
    ``nifti::geometry``, step for step): the voxel-to-world affine by method 3 (sform, when
    ``sform_code > 0`` and invertible), else 2 (qform with ``qfac = pixdim[0]``), else 1
    (pixdim), converted from RAS to LPS and to millimetres. Returns (spacing, direction
    columns, origin), with ``index_to_world(idx) = origin + sum_j direction[j]*spacing[j]*idx[j]``.
    """
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rb") as f:
        h = f.read(348)
    if len(h) < 348:
        raise SystemExit(f"{path}: a NIfTI-1 header is 348 bytes")
    end = "<" if struct.unpack("<i", h[:4])[0] == 348 else ">"
    f32s = lambda off, n: struct.unpack(end + "f" * n, h[off:off + 4 * n])
    i16 = lambda off: struct.unpack(end + "h", h[off:off + 2])[0]
    pixdim = f32s(76, 8)
    zoom = lambda i: abs(pixdim[i]) if math.isfinite(pixdim[i]) and pixdim[i] != 0.0 else 1.0
    qform_code, sform_code = i16(252), i16(254)

    def det3(c):
        return (c[0][0] * (c[1][1] * c[2][2] - c[2][1] * c[1][2])
                - c[1][0] * (c[0][1] * c[2][2] - c[2][1] * c[0][2])
                + c[2][0] * (c[0][1] * c[1][2] - c[1][1] * c[0][2]))

    affine = None
    if sform_code > 0:
        rows = [f32s(280, 4), f32s(296, 4), f32s(312, 4)]
        axes = [[rows[0][j], rows[1][j], rows[2][j]] for j in range(3)]
        d = det3(axes)
        if math.isfinite(d) and abs(d) > 1e-12:
            affine = (axes, [rows[0][3], rows[1][3], rows[2][3]])
    if affine is None and qform_code > 0:
        b, c, d = f32s(256, 3)
        qfac = -1.0 if pixdim[0] < 0.0 else 1.0
        sq = b * b + c * c + d * d
        if sq > 1.0:
            n = math.sqrt(sq)
            a, b, c, d = 0.0, b / n, c / n, d / n
        else:
            a = math.sqrt(1.0 - sq)
        r = [[a * a + b * b - c * c - d * d, 2 * (b * c + a * d), 2 * (b * d - a * c)],
             [2 * (b * c - a * d), a * a + c * c - b * b - d * d, 2 * (c * d + a * b)],
             [2 * (b * d + a * c), 2 * (c * d - a * b), a * a + d * d - c * c - b * b]]
        z = [zoom(1), zoom(2), qfac * zoom(3)]
        affine = ([[v * z[j] for v in r[j]] for j in range(3)], list(f32s(268, 3)))
    if affine is None:
        affine = ([[zoom(j + 1) if i == j else 0.0 for i in range(3)] for j in range(3)], [0.0] * 3)
    units = {1: 1000.0, 3: 0.001}.get(h[123] & 0x07, 1.0)  # metres, microns -> mm
    axes, origin = affine
    lps = lambda v: [-v[0] * units, -v[1] * units, v[2] * units]
    axes, origin = [lps(a) for a in axes], lps(origin)
    spacing = [math.sqrt(sum(v * v for v in a)) for a in axes]
    direction = [[v / spacing[j] for v in a] for j, a in enumerate(axes)]
    return spacing, direction, origin


def user_matrix(direction, origin):
    """The vtkVolume matrix taking VTK's data coordinates (index * spacing, origin 0) to
    lumivol's world: the direction's columns and the origin."""
    m = vtk.vtkMatrix4x4()
    for i in range(3):
        for j in range(3):
            m.SetElement(i, j, direction[j][i])
        m.SetElement(i, 3, origin[i])
    return m


def world_of(image, matrix, index):
    """World position of a (fractional) voxel index of ``image`` placed by ``matrix``."""
    sp = image.GetSpacing()
    p = [index[i] * sp[i] for i in range(3)] + [1.0]
    return [sum(matrix.GetElement(i, j) * p[j] for j in range(4)) for i in range(3)]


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
    # The voxels in the file's order at origin 0 with lumivol's spacing (the affine's column
    # lengths) and no direction matrix of their own: the orientation and origin go into the
    # vtkVolume's user matrix (see nifti_geometry, build_pipeline).
    spacing, _, _ = nifti_geometry(path)
    out.SetSpacing(spacing)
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


def place_camera(camera, image, matrix, args):
    """Set the camera exactly as lumivol defines it (see the module docstring)."""
    n = image.GetDimensions()
    corners = [world_of(image, matrix, [(n[i] - 1) * ((c >> i) & 1) for i in range(3)]) for c in range(8)]
    lo = [min(p[i] for p in corners) for i in range(3)]
    hi = [max(p[i] for p in corners) for i in range(3)]
    c = world_of(image, matrix, [(n[i] - 1) / 2.0 for i in range(3)])
    r = 0.5 * math.sqrt(sum((hi[i] - lo[i]) ** 2 for i in range(3)))
    # Camera::orbit: the sphere fits the narrower of the vertical and horizontal views.
    half_v = min(max(math.radians(args.fov) / 2.0, 1e-4), 1.5)
    half_h = math.atan(math.tan(half_v) * max(args.width / args.height, 1e-6))
    d = args.distance if args.distance is not None else r / math.sin(min(half_v, half_h))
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


def build_pipeline(image, matrix, ctf, otf, args):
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
    volume.SetUserMatrix(matrix)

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
    if args.geometry == "file" and args.synthetic is None:
        _, direction, origin = nifti_geometry(args.input)
    else:
        direction, origin = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [0.0, 0.0, 0.0]
    matrix = user_matrix(direction, origin)

    raw_lo, raw_hi = image.GetScalarRange()
    value_range = sorted((slope * raw_lo + inter, slope * raw_hi + inter))

    tf = load_tf(args.tf) if args.tf else default_tf()
    if tf.get("emission"):
        print("vtk_render: the TF's 'emission' has no VTK equivalent and is ignored",
              file=sys.stderr)
    ctf, otf = build_transfer_functions(tf, value_range, slope, inter)

    mapper, volume, ren, win = build_pipeline(image, matrix, ctf, otf, args)
    camera = ren.GetActiveCamera()
    distance = place_camera(camera, image, matrix, args)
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
        "geometry": args.geometry,
        "direction": [direction[j][i] for i in range(3) for j in range(3)],  # row-major
        "origin": origin,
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
