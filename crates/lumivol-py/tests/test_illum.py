"""The illumination passes as numpy arrays: known answers, the CLI's volumes, layouts."""

import subprocess

import numpy as np
import pytest

import lumivol


def test_lao_of_empty_space_is_unoccluded_light():
    # τ's opacity is 0 everywhere: the light from every direction arrives whole, I = 1.
    vol = lumivol.Volume(np.zeros((12, 14, 16), np.uint8))
    tf = {"name": "empty", "space": "value", "color": [[0, 1, 1, 1]], "opacity": [[0, 0.0], [255, 0.0]]}
    v = lumivol.illum.lao(vol, tf, directions=4, radius=4, resolution="full", backend="cpu")
    assert v.shape == (12, 14, 16) and v.dtype == np.float32
    np.testing.assert_allclose(v, 1.0, atol=1e-6)
    # With bias, I = bias + 1.
    v = lumivol.illum.lao(vol, tf, directions=4, radius=4, resolution="full", bias=0.25, backend="cpu")
    np.testing.assert_allclose(v, 1.25, atol=1e-6)


def test_lao_darkens_inside_material_and_matches_the_cli(tmp_path, cli):
    vol = lumivol.builtin("ao-scene", 32)
    v = lumivol.illum.lao(vol, directions=8, radius=6, resolution="full", backend="cpu")
    assert v.shape == (32, 32, 32)
    assert 0.0 <= v.min() < 0.9 and v.max() <= 1.0 + 1e-6
    out = tmp_path / "lao.nrrd"
    subprocess.run([cli, "illum", "lao", "--builtin", "ao-scene", "--builtin-size", "32", "--lao-directions", "8",
                    "--lao-radius", "6", "--lao-resolution", "full", "--lao-backend", "cpu", "--out", str(out)],
                   check=True, capture_output=True)
    theirs = lumivol.open(out)
    assert theirs.shape == v.shape
    np.testing.assert_allclose(theirs.to_numpy(), v, atol=1e-6)


def test_half_resolution_and_the_other_passes():
    vol = lumivol.builtin("ao-scene", 24)
    half = lumivol.illum.lao(vol, directions=4, radius=4, backend="cpu")
    # Half resolution covers the same box: ceil((n - 1) / 2) + 1 voxels along each axis.
    assert half.shape == (13, 13, 13)
    light = lumivol.illum.glp(vol, lights=[lumivol.illum.light(toward=(0, 0, 1))], resolution="half",
                              backend="cpu")
    assert light.ndim == 4 and light.shape[3] == 3 and light.dtype == np.float32
    assert 0.0 <= light.min() and light.max() <= 1.0 + 1e-6
    vic = lumivol.illum.vicinity(vol, directions=16, radius=4)
    assert vic.ndim == 3 and 0.0 <= vic.min() and vic.max() <= 1.0 + 1e-6
    dao = lumivol.illum.dao(vol, cache=False, radius=3, code_words=16)
    assert dao.ndim == 4 and dao.shape[3] == 3
    with pytest.raises(ValueError, match="lao: unknown parameter 'rays'"):
        lumivol.illum.lao(vol, rays=3)


def test_session_illumination_is_kept():
    vol = lumivol.builtin("ao-scene", 24)
    s = lumivol.Session(vol, backend="cpu", lao_backend="cpu")
    a = s.illumination("lao", lao={"directions": 4, "radius": 4})
    b = s.illumination("lao", lao={"directions": 4, "radius": 4}, camera=(80, 0))
    np.testing.assert_array_equal(a, b)
    assert s.counters()["lao"] == 1
    with pytest.raises(ValueError, match="unknown pass"):
        s.illumination("ssao")
