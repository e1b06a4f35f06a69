"""Batch rendering on dask.distributed: scenes and volumes pickle to worker processes, the
pictures equal the serial ones."""

import numpy as np
import pytest

import lumivol

distributed = pytest.importorskip("distributed")


def render_scene(scene):
    return np.asarray(lumivol.render(scene, backend="cpu"))


def render_array(volume, azimuth):
    return np.asarray(lumivol.render(volume, camera=(azimuth, 20), size=(48, 48), backend="cpu"))


def test_a_local_cluster_renders_8_scenes_as_the_serial_loop():
    vol = lumivol.builtin("ao-scene", 24)
    s = lumivol.Session(vol, backend="cpu")
    scenes = [s.scene(camera=(a, 20), size=(48, 48), shading=sh)
              for a, sh in zip(range(0, 360, 45), ["phong", "lao"] * 4)]
    serial = [render_scene(sc) for sc in scenes]
    arr = lumivol.Volume(np.asarray(vol.to_numpy()).copy())
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        got = client.gather(client.map(render_scene, scenes))
        # A volume made from an array travels by its voxels.
        by_array = client.gather(client.map(render_array, [arr] * 2, [0, 90]))
    assert len(got) == 8
    for a, b in zip(got, serial):
        np.testing.assert_array_equal(a, b)
    assert len({a.tobytes() for a in got}) == 8, "eight different views"
    for az, img in zip([0, 90], by_array):
        np.testing.assert_array_equal(img, render_array(arr, az))
