"""Progress reports from long work, and the GPU backend from Python (lavapipe in CI)."""

import io
import os

import numpy as np
import pytest

import lumivol
from lumivol import progress as lp


def test_a_callable_hears_every_stage_to_its_end():
    vol = lumivol.builtin("ao-scene", 32)
    calls = []
    v = lumivol.illum.lao(vol, directions=16, radius=6, resolution="full", backend="cpu",
                          progress=lambda label, done, total: calls.append((label, done, total)))
    assert v.shape == (32, 32, 32)
    assert calls, "no progress reported"
    # Each call is a new state; within a stage, done only grows and never passes the total.
    for (l0, d0, t0), (l1, d1, t1) in zip(calls, calls[1:]):
        assert (l0, d0, t0) != (l1, d1, t1)
        if l0 == l1 and t0 == t1:
            assert d1 >= d0
    assert all(0 <= d <= t for _, d, t in calls)
    # The last report is the LAO pass complete: its 16 directions done.
    assert calls[-1] == ("LAO", 16, 16)


def test_a_raising_callable_cancels_and_its_exception_propagates():
    vol = lumivol.builtin("ao-scene", 24)

    def stop(label, done, total):
        raise RuntimeError(f"stop at {label} {done}/{total}")

    with pytest.raises(RuntimeError, match="stop at LAO"):
        lumivol.illum.lao(vol, directions=4, radius=4, backend="cpu", progress=stop)


def test_a_frame_reports_its_tiles_and_the_session_still_works():
    vol = lumivol.builtin("ao-scene", 24)
    s = lumivol.Session(vol, backend="cpu", lao_backend="cpu")
    calls = []
    img = s.render(shading="lao", size=(64, 64), lao={"directions": 4, "radius": 4},
                   progress=lambda *a: calls.append(a))
    assert img.shape == (64, 64, 4)
    labels = {c[0] for c in calls}
    assert "render" in labels, calls
    # Quiet by default when stderr is no terminal, as here: the same picture.
    again = s.render(shading="lao", size=(64, 64), lao={"directions": 4, "radius": 4})
    np.testing.assert_array_equal(img, again)


def test_the_text_bar_draws_one_line_per_stage():
    out = io.StringIO()
    bar = lp.TextBar(out)
    bar("lao", 0, 4)
    bar("lao", 2, 4)
    bar("lao", 4, 4)
    bar("render", 1, 2)
    bar.close()
    lines = out.getvalue().split("\n")
    assert lines[0].endswith("[" + "=" * 30 + "] 4/4") and "\r             lao [" in lines[0]
    assert "[==============>               ] 2/4" in lines[0]
    assert lines[1].endswith("] 1/2") and "render" in lines[1]
    assert lines[2] == ""


def test_progress_true_draws_a_bar_and_bad_values_are_refused(monkeypatch):
    out = io.StringIO()
    monkeypatch.setattr(lp, "_bar", lambda: lp.TextBar(out))
    vol = lumivol.builtin("ao-scene", 24)
    lumivol.illum.lao(vol, directions=4, radius=4, backend="cpu", progress=True)
    assert "LAO [" in out.getvalue() and out.getvalue().endswith("4/4\n")
    with pytest.raises(ValueError, match="progress: expected None, True, False or a callable"):
        lumivol.illum.lao(vol, directions=4, radius=4, backend="cpu", progress="yes")


def gpu_session(vol, **kw):
    """A session drawing on the GPU (lavapipe in CI); skipped loudly without an adapter, failed
    under CI."""
    try:
        return lumivol.Session(vol, backend="gpu", **kw)
    except Exception as e:  # the engine's "no GPU adapter" error
        if os.environ.get("CI"):
            pytest.fail(f"no GPU under CI: {e}")
        pytest.skip(f"SKIPPED: no GPU adapter ({e})")


def test_gpu_frames_from_python_agree_with_the_cpu():
    vol = lumivol.builtin("shepp-logan", 48)
    g = gpu_session(vol)
    assert g.renderer.lower().startswith("gpu"), g.renderer
    c = lumivol.Session(vol, backend="cpu")
    for shading in ("none", "phong"):
        a = c.render(shading=shading, camera=(30, 20), size=(96, 96))
        b = g.render(shading=shading, camera=(30, 20), size=(96, 96))
        psnr = lumivol.psnr(a, b)
        print(f"{shading}: GPU vs CPU from Python {psnr:.1f} dB")
        # Measured on lavapipe: none identical (inf dB), phong 87.8 dB (the shading's float order differs);
        # bounds with a margin: 85 and 80 dB. A wrong camera or τ gives 10–25 dB.
        assert psnr >= {"none": 85.0, "phong": 80.0}[shading], (shading, psnr)


def test_the_lao_pass_on_the_gpu_from_python_agrees_with_the_cpu():
    vol = lumivol.builtin("ao-scene", 32)
    gpu_session(vol)  # skips without an adapter
    a = lumivol.illum.lao(vol, directions=8, radius=6, resolution="full", backend="cpu")
    b = lumivol.illum.lao(vol, directions=8, radius=6, resolution="full", backend="gpu")
    d = np.abs(a.astype(np.float64) - b)
    mean, rms, big = float(d.mean()), float(np.sqrt((d * d).mean())), float(d.max())
    print(f"LAO GPU vs CPU from Python: mean {mean:.4f}, RMS {rms:.4f}, max {big:.3f}")
    # The GPU evaluates each voxel's rays, the CPU sweeps lattice lines (its one approximation);
    # the bounds of the gpu crate's own test of the two (tests/gpu_lao.rs): mean ≤ 0.01, RMS ≤
    # 0.02, largest ≤ 0.15. Measured here: largest 0.081.
    assert a.shape == b.shape and mean <= 0.01 and rms <= 0.02 and big <= 0.15, (mean, rms, big)
