"""VTK's view is lumivol's view: bench/vtk_render.py, the VTK side of every speed and picture
comparison in BENCHMARKS.md, places the volume with the file's orientation and origin and the
camera as lumivol does, so that both render the same picture.

A volume different along every axis is written to NIfTI with an orientation that is neither
the identity nor axis-aligned (a quarter turn about z, a tilt about x, anisotropic spacing, an
origin off zero); lumivol's CLI and VTK (vtkFixedPointVolumeRayCastMapper through
bench/vtk_render.py) render it unshaded at 128², and the pictures must agree. The same VTK
render with the identity geometry (what the script did before: the mirrored view) must not.

Needs the `vtk` package (.ci/requirements.txt) and an offscreen OpenGL (libosmesa6). Outside
CI a missing one skips with a message; under CI it fails.
"""

import json
import math
import os
import pathlib
import subprocess
import sys

import nibabel as nib
import numpy as np
import pytest

from conftest import ROOT, TF, blobs

VTK_RENDER = ROOT / "bench" / "vtk_render.py"

# Measured 2026-12-20 (VTK 9.7.2, OSMesa, 128²): lumivol against VTK with the file's
# geometry 39.0 dB, with the identity geometry 11.1 dB (the test prints both). The bound is
# 6 dB below the first (VTK's fixed-point arithmetic and sample positions, which may differ
# between VTK versions) and 22 dB above the second. Bonsai at 256² gives 40.7 dB and 13.8 dB.
SAME_VIEW_DB = 33.0


def vtk_or_skip():
    try:
        import vtk  # noqa: F401
    except ImportError:
        if os.environ.get("CI"):
            pytest.fail("the vtk package is missing (pip install -r .ci/requirements.txt)")
        pytest.skip("SKIPPED: the vtk package is missing: VTK's view is not compared "
                    "(pip install -r .ci/requirements.txt)")


def oriented_nifti(path):
    """blobs() (indexed [z, y, x]) as a NIfTI whose sform turns i toward anterior, j toward
    left, tilts both 20° about x, with spacings 1.5, 1, 2 mm and an origin off zero."""
    zyx = blobs(shape=(36, 40, 48), dtype=np.int16)
    t = math.radians(20.0)
    tilt = np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])
    quarter = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], dtype=float)
    affine = np.eye(4)
    affine[:3, :3] = tilt @ quarter @ np.diag([1.5, 1.0, 2.0])
    affine[:3, 3] = [12.0, -30.0, 7.5]
    img = nib.Nifti1Image(zyx.T, affine)  # nibabel's arrays are [x, y, z]
    img.set_sform(affine, code=1)
    nib.save(img, str(path))
    return path


def vtk_render(nii, tf, out, geometry):
    env = dict(os.environ, VTK_DEFAULT_OPENGL_WINDOW="vtkOSOpenGLRenderWindow")
    r = subprocess.run([sys.executable, str(VTK_RENDER), str(nii), "--tf", str(tf), "--size", "128x128",
                        "--frames", "1", "--geometry", geometry, "--out", str(out)],
                       capture_output=True, text=True, env=env, timeout=300)
    if r.returncode != 0 or not out.exists():
        msg = f"bench/vtk_render.py failed (rc {r.returncode}): {r.stderr[-2000:]}"
        if "OSMesa" in r.stderr and not os.environ.get("CI"):
            pytest.skip("SKIPPED: no offscreen OpenGL for VTK (apt-get install libosmesa6): " + msg)
        pytest.fail(msg)
    return json.loads(r.stdout.strip().splitlines()[-1])


def psnr(cli, image, reference):
    r = subprocess.run([cli, "compare", str(image), str(reference)], check=True, capture_output=True,
                       text=True)
    v = json.loads(r.stdout)["psnr_db"]
    return math.inf if v == "inf" else v


def test_vtk_and_lumivol_render_the_same_view(tmp_path, cli):
    vtk_or_skip()
    nii = oriented_nifti(tmp_path / "oriented.nii.gz")
    tf = tmp_path / "tf.json"
    tf.write_text(json.dumps(TF))
    lum = tmp_path / "lumivol.png"
    subprocess.run([cli, "render", str(nii), "--backend", "cpu", "--tf", str(tf), "--size", "128x128",
                    "--shading", "none", "--out", str(lum)], check=True, capture_output=True)
    same = vtk_render(nii, tf, tmp_path / "vtk_file.png", "file")
    mirrored = vtk_render(nii, tf, tmp_path / "vtk_identity.png", "identity")
    assert same["origin"] == pytest.approx([-12.0, 30.0, 7.5], abs=1e-4), same["origin"]

    db_same = psnr(cli, lum, tmp_path / "vtk_file.png")
    db_mirrored = psnr(cli, lum, tmp_path / "vtk_identity.png")
    print(f"lumivol against VTK: file geometry {db_same:.1f} dB, identity geometry {db_mirrored:.1f} dB")
    assert db_same >= SAME_VIEW_DB, f"VTK's picture differs from lumivol's: {db_same:.1f} dB"
    assert db_mirrored < SAME_VIEW_DB, f"the identity geometry renders the same picture: {db_mirrored:.1f} dB"
