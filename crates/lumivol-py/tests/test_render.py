"""Rendering through the engine: the CLI's picture, sessions keeping their passes, transfer
functions (colormaps, JSON, ParaView), scenes round-tripping with the CLI, the GIL, Ctrl-C,
errors, Jupyter's PNG."""

import _thread
import json
import pickle
import subprocess
import threading
import time

import numpy as np
import pytest

import lumivol
from conftest import TF, blobs

SIZE = (64, 48)


def read_png(path):
    """A PNG the CLI wrote, as (H, W, 4) uint8, read back through lumivol's own Image: the
    CLI writes what Image.png() writes, so compare the decoded pixels with matplotlib."""
    mpl_image = pytest.importorskip("matplotlib.image")
    return (mpl_image.imread(str(path)) * 255 + 0.5).astype(np.uint8)


def test_cli_renders_the_same_picture(tmp_path, cli, zyx):
    nib = pytest.importorskip("nibabel")
    p = tmp_path / "blobs.nii.gz"
    nib.save(nib.Nifti1Image(zyx.T, np.diag([0.8, 1.0, 1.5, 1.0])), str(p))
    tf_file = tmp_path / "tf.json"
    tf_file.write_text(json.dumps(TF))
    out = tmp_path / "cli.png"
    for shading in ("phong", "lao"):
        subprocess.run([cli, "render", str(p), "--tf", str(tf_file), "--size", "64x48", "--shading", shading,
                        "--backend", "cpu", "--out", str(out)], check=True, capture_output=True)
        ours = lumivol.render(lumivol.open(p), tf=str(tf_file), shading=shading, size=SIZE, backend="cpu")
        theirs = read_png(out)
        assert np.abs(ours.astype(np.float64) - theirs.astype(np.float64)).max() <= 1e-6, shading
    # …and the PNG bytes Python writes decode to the same pixels.
    mine = tmp_path / "py.png"
    ours.save(mine)
    np.testing.assert_array_equal(read_png(mine), ours)


def test_scene_round_trip_with_the_cli(tmp_path, cli):
    vol = lumivol.builtin("ao-scene", 32)
    scene = lumivol.Session(vol).scene(shading="lao-diffuse", camera={"azimuth": 50, "elevation": 25, "zoom": 1.2},
                                       size=SIZE, lao={"directions": 8, "radius": 6})
    f = tmp_path / "view.json"
    scene.save(f)
    back = lumivol.Scene.load(f)
    assert back == scene
    assert json.loads(f.read_text())["version"] == lumivol.SCENE_VERSION
    assert pickle.loads(pickle.dumps(scene)) == scene
    out = tmp_path / "scene.png"
    subprocess.run([cli, "render", "--scene", str(f), "--backend", "cpu", "--out", str(out)], check=True,
                   capture_output=True)
    ours = lumivol.render(back, backend="cpu")
    np.testing.assert_array_equal(ours, read_png(out))
    # A relative input path is read relative to the scene file's folder, as the CLI does.
    nib = pytest.importorskip("nibabel")
    z = blobs()
    nib.save(nib.Nifti1Image(z.T, np.eye(4)), str(tmp_path / "b.nii.gz"))
    d = scene.to_dict()
    d["input"] = {"kind": "file", "path": "b.nii.gz"}
    (tmp_path / "rel.json").write_text(json.dumps(d))
    np.testing.assert_array_equal(lumivol.Scene.load(tmp_path / "rel.json").volume().to_numpy(), z)


def test_a_session_keeps_its_passes_across_camera_moves(zyx, tfd):
    s = lumivol.Session(lumivol.Volume(zyx), backend="cpu", lao_backend="cpu")
    lao = {"directions": 4, "radius": 4}
    a = s.render(shading="lao", tf=tfd, camera=(0, 10), size=SIZE, lao=lao)
    assert s.counters()["lao"] == 1
    b = s.render(shading="lao", tf=tfd, camera=(90, 10), size=SIZE, lao=lao)
    assert s.counters()["lao"] == 1, "a camera move reruns no pass"
    assert [r["cached"] for r in s.runs()] == [True]
    assert np.abs(a.astype(int) - b.astype(int)).max() > 10, "a different view"
    tf2 = dict(tfd, opacity=[[0, 0.0], [100, 0.0], [200, 0.6], [460, 0.9]])
    s.render(shading="lao", tf=tf2, camera=(90, 10), size=SIZE, lao=lao)
    assert s.counters()["lao"] == 2, "a τ change recomputes LAO"
    np.testing.assert_array_equal(b, lumivol.render(lumivol.Volume(zyx), tf=tfd, shading="lao", camera=(90, 10),
                                                    size=SIZE, backend="cpu", lao=lao))


def test_a_colormap_tf_equals_the_same_tf_in_json(zyx):
    pytest.importorskip("matplotlib")
    vol = lumivol.Volume(zyx)
    opacity = [[0.0, 0.0], [0.3, 0.0], [1.0, 0.5]]
    # matplotlib's "gray" is the ramp black → white (a table of 256 entries, so within 1/255):
    # its τ is known without matplotlib.
    gray = lumivol.tf.from_colormap("gray", opacity)
    by_hand = {"name": "gray", "space": "normalized", "color": [[0, 0, 0, 0], [1, 1, 1, 1]], "opacity": opacity}
    assert gray["space"] == "normalized" and len(gray["color"]) == 33
    for x, r, g, b in gray["color"]:
        assert r == pytest.approx(x, abs=1 / 255) and g == r and b == r
    a = lumivol.render(vol, tf=("gray", opacity), size=SIZE, backend="cpu")
    b = lumivol.render(vol, tf=by_hand, size=SIZE, backend="cpu")
    assert np.abs(a.astype(int) - b.astype(int)).max() <= 1
    # viridis runs from #440154 to #fde725.
    v = lumivol.tf.from_colormap("viridis", opacity)
    assert np.allclose(v["color"][0][1:], [0x44 / 255, 0x01 / 255, 0x54 / 255], atol=2e-3)
    assert np.allclose(v["color"][-1][1:], [0xFD / 255, 0xE7 / 255, 0x25 / 255], atol=2e-3)
    with pytest.raises(ValueError, match="unknown transfer function 'no-such-map'"):
        lumivol.render(vol, tf="no-such-map", size=SIZE)


def test_paraview_presets_and_files(tmp_path, zyx, tfd):
    vol = lumivol.Volume(zyx)
    pv = [{"Name": "test", "RGBPoints": [c for p in tfd["color"] for c in p],
           "Points": [c for x, a in tfd["opacity"] for c in (x, a, 0.5, 0.0)]}]
    (tmp_path / "pv.json").write_text(json.dumps(pv))
    from_pv = lumivol.tf.load(tmp_path / "pv.json")
    assert from_pv["opacity"] == tfd["opacity"]
    a = lumivol.render(vol, tf=str(tmp_path / "pv.json"), size=SIZE, backend="cpu")
    b = lumivol.render(vol, tf=tfd, size=SIZE, backend="cpu")
    np.testing.assert_array_equal(a, b)
    assert {n for n, _ in lumivol.tf.presets()} >= {"auto", "ct-bone", "grey-ramp"}


def test_a_clip_plane_reruns_the_passes_and_bad_ones_are_value_errors(zyx, tfd):
    s = lumivol.Session(lumivol.Volume(zyx), backend="cpu", lao_backend="cpu")
    lao = {"directions": 4, "radius": 4}
    whole = s.render(shading="lao", tf=tfd, camera=(30, 10), size=SIZE, lao=lao)
    n = zyx.shape[2] / 2
    cut = s.render(shading="lao", tf=tfd, camera=(30, 10), size=SIZE, lao=lao, clip=(1, 0, 0, n))
    assert s.counters()["lao"] == 2, "a clip change recomputes LAO"
    assert np.abs(whole.astype(int) - cut.astype(int)).max() > 10, "the clip removes a part"
    s.render(shading="lao", tf=tfd, camera=(90, 10), size=SIZE, lao=lao, clip=[(1, 0, 0, n)])
    assert s.counters()["lao"] == 2, "a camera move under a clip reruns no pass"
    box = s.render(shading="lao", tf=tfd, camera=(30, 10), size=SIZE, lao=lao, crop=(-1e3, -1e3, -1e3, n, 1e3, 1e3))
    np.testing.assert_array_equal(box, cut)
    for kw, msg in [(dict(clip=(0, 0, 0, 1)), "normal must not be zero"),
                    (dict(clip=(1, 0, float("nan"), 1)), "finite"),
                    (dict(clip=(1, 0, 0)), "expected (nx, ny, nz, d)"),
                    (dict(crop=(1, 1, 1, 0, 2, 2)), "x0 ≤ x1")]:
        with pytest.raises(ValueError) as e:
            lumivol.render(lumivol.Volume(zyx), tf=tfd, size=SIZE, **kw)
        assert msg in str(e.value), (kw, str(e.value))


def test_bad_arguments_raise_value_error_with_the_cli_messages(zyx, tfd):
    vol = lumivol.Volume(zyx)
    cases = [
        (dict(shading="gouraud"), "unknown shading 'gouraud'"),
        (dict(mode="xray"), "unknown mode 'xray'"),
        (dict(size=(0, 10)), "image size 0x10 must be between 1 and 16384"),
        (dict(step=0.0), "step 0 must be between 0.01 and 64 voxels"),
        (dict(camera={"zoom": 0}), "camera zoom 0 must be between 0.001 and 1000"),
        (dict(camera={"roll": 3}), "camera: unknown key 'roll'"),
        (dict(lao={"directionz": 3}), "lao: unknown parameter 'directionz'"),
        (dict(shading="lao", lao={"directions": 0}), "directions"),
        (dict(shading="vicinity"), "vicinity shading is for isosurfaces"),
        (dict(tf={"name": "x", "color": [], "opacity": []}), "has no opacity points"),
        (dict(tf="ct-bones"), "unknown transfer function 'ct-bones'"),
        (dict(backend="tpu"), "unknown backend"),
    ]
    for kw, msg in cases:
        kw = {"tf": tfd, "size": SIZE, **kw}
        with pytest.raises(ValueError) as e:
            lumivol.render(vol, **kw)
        assert msg in str(e.value), (kw, str(e.value))
    with pytest.raises(FileNotFoundError):
        lumivol.Scene.load("/no/such/scene.json")


def test_render_releases_the_gil():
    vol = lumivol.builtin("shepp-logan", 96)
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    try:
        time.sleep(0.02)
        t0 = time.perf_counter()
        lumivol.render(vol, size=(256, 256), backend="cpu", step=0.25)
        t1 = time.perf_counter()
    finally:
        stop.set()
        t.join()
    during = [x for x in ticks if t0 < x < t1]
    assert t1 - t0 > 0.05, "the render should take a while for this test to mean anything"
    # The other thread ticked all through the render; a held GIL would leave no tick at all.
    # (A tenth of the ideal count: the render keeps both cores busy, so the ticker's sleeps
    # overrun on a loaded machine.)
    assert len(during) >= 0.1 * (t1 - t0) / 0.0011, (len(during), t1 - t0)


def test_ctrl_c_cancels_a_long_pass():
    vol = lumivol.builtin("ao-scene", 96)
    s = lumivol.Session(vol, backend="cpu", lao_backend="cpu")
    timer = threading.Timer(0.3, _thread.interrupt_main)
    t0 = time.perf_counter()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        s.render(shading="lao", size=SIZE, lao={"directions": 4096, "radius": 32, "resolution": "full"})
    took = time.perf_counter() - t0
    timer.cancel()
    assert took < 5.0, f"cancelled after {took:.1f} s"
    assert s.counters()["lao"] == 0


def test_the_image_shows_itself_in_jupyter(zyx, tfd):
    img = lumivol.render(lumivol.Volume(zyx), tf=tfd, size=SIZE, backend="cpu")
    assert isinstance(img, np.ndarray) and isinstance(img, lumivol.Image)
    png = img._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert int.from_bytes(png[16:20], "big") == 64 and int.from_bytes(png[20:24], "big") == 48
    assert img[0]._repr_png_() is None  # a row is not a picture


def test_reference_and_metrics():
    vol = lumivol.builtin("ao-scene", 24)
    lo = lumivol.reference(vol, size=(32, 32), spp=2, radius=6, seed=1)
    hi = lumivol.reference(vol, size=(32, 32), spp=32, radius=6, seed=2)
    hi2 = lumivol.reference(vol, size=(32, 32), spp=32, radius=6, seed=3)
    assert lo.shape == (32, 32, 4)
    # More samples, less noise: two 32-spp estimates agree better than a 2-spp one with either.
    assert lumivol.psnr(hi, hi2) > lumivol.psnr(lo, hi2)
    assert lumivol.psnr(hi, hi) == float("inf") and lumivol.ssim(hi, hi) == pytest.approx(1.0)
    # PSNR is 20·log10(1/RMSE): a uniform offset of 10/255 gives exactly that.
    a = np.full((16, 16, 3), 100, np.uint8)
    b = a + 10
    assert lumivol.psnr(a, b) == pytest.approx(20 * np.log10(255 / 10), rel=1e-5)
    with pytest.raises(ValueError, match="images differ in size"):
        lumivol.compare(a, np.zeros((8, 8, 3), np.uint8))


def test_a_scene_of_an_array_needs_a_file_to_be_saved(tmp_path, zyx, tfd):
    nib = pytest.importorskip("nibabel")
    vol = lumivol.Volume(zyx)
    scene = lumivol.Session(vol).scene(tf=tfd, size=SIZE)
    with pytest.raises(ValueError, match="in-memory array"):
        scene.save(tmp_path / "x.json")
    nib.save(nib.Nifti1Image(zyx.T, np.eye(4)), str(tmp_path / "z.nii.gz"))
    scene.input = tmp_path / "z.nii.gz"
    scene.save(tmp_path / "x.json")
    back = lumivol.Scene.load(tmp_path / "x.json")
    assert back.input == {"kind": "file", "path": str(tmp_path / "z.nii.gz")}
    np.testing.assert_array_equal(back.volume().to_numpy(), zyx)
