#!/usr/bin/env python3
"""napari beside lumivol for volumes larger than memory: how fast does napari show a
multiscale OME-Zarr store in 3D, and which level does it show?

Two modes, each meant to run in its own process (peak RSS is per process):

  # write a synthetic u16 OME-Zarr (NGFF 0.4, zarr v2, 64³ chunks, blosc-zstd), chunk by chunk,
  # with a pyramid of levels halving each axis until the largest axis is <= --min-size
  python bench/napari_compare.py --make 512,512,512 /var/tmp/napari-stores/s512.ome.zarr

  # open it in napari (needs a display: xvfb-run), switch to 3D, time the first 3D picture
  xvfb-run -a -s "-screen 0 1280x1024x24" \
      python bench/napari_compare.py /var/tmp/napari-stores/s512.ome.zarr --json out.json

Shape is given z,y,x (numpy order).  --how plugin (default) opens with
viewer.open(path, plugin="napari-ome-zarr"); --how dask adds the levels with
viewer.add_image([dask levels], multiscale=True).  --lock-level N additionally sets
layer.locked_data_level = N (napari >= 0.9) and times the 3D picture of that level.
"""
import argparse
import json
import os
import resource
import sys
import time


def rss_peak_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def rss_now_mib():
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return None


# ---------------------------------------------------------------- generation

def block_values(block_info=None, cell=128):
    """A u16 chunk: spheres on a `cell`-spaced lattice (radius and brightness hashed from the
    cell index) over a weak 3-bit noise floor.  Computed from the chunk's global position
    only, so any chunk can be produced independently."""
    import numpy as np

    loc = block_info[None]["array-location"]
    shape = block_info[None]["chunk-shape"]
    z = np.arange(loc[0][0], loc[0][1])
    y = np.arange(loc[1][0], loc[1][1])
    x = np.arange(loc[2][0], loc[2][1])
    cz, cy, cx = z // cell, y // cell, x // cell
    dz = (z % cell - cell // 2).astype(np.int32) ** 2
    dy = (y % cell - cell // 2).astype(np.int32) ** 2
    dx = (x % cell - cell // 2).astype(np.int32) ** 2
    d2 = dz[:, None, None] + dy[None, :, None] + dx[None, None, :]
    h = (cz[:, None, None] * 73856093) ^ (cy[None, :, None] * 19349663) ^ (cx[None, None, :] * 83492791)
    h = h & 0xFFFF
    r = (cell // 6) + (h % (cell // 3))           # radius in [cell/6, cell/2)
    val = 2000 + (h * 7) % 60000                     # brightness
    out = np.where(d2 < r * r, val, 0).astype(np.uint16)
    seed = (int(loc[0][0]) * 1000003 + int(loc[1][0])) * 1000033 + int(loc[2][0])
    rng = np.random.default_rng(seed & 0xFFFFFFFF)
    out += rng.integers(0, 8, size=shape, dtype=np.uint16)
    return out


def make_store(path, shape, chunk=64, min_size=64, workers=2):
    import dask
    import dask.array as da
    import numpy as np
    import zarr
    from numcodecs import Blosc
    from ome_zarr.writer import write_multiscales_metadata

    t0 = time.perf_counter()
    shape = tuple(int(s) for s in shape)
    if os.path.exists(path):
        raise SystemExit(f"{path} exists; delete it first")
    compressor = Blosc(cname="zstd", clevel=3, shuffle=Blosc.BITSHUFFLE)
    root = zarr.open_group(path, mode="w", zarr_format=2)

    levels = [shape]
    while max(levels[-1]) > min_size:
        levels.append(tuple(max(1, s // 2) for s in levels[-1]))
    timings = []
    dask.config.set(scheduler="threads", num_workers=workers)
    for i, lshape in enumerate(levels):
        ti = time.perf_counter()
        chunks = tuple(min(chunk, s) for s in lshape)
        arr = root.create_array(str(i), shape=lshape, chunks=chunks, dtype="uint16",
                                compressors=compressor,
                                chunk_key_encoding={"name": "v2", "separator": "/"},
                                fill_value=0)
        if i == 0:
            src = da.map_blocks(block_values, dtype=np.uint16,
                                chunks=tuple(tuple(min(c, s - o) for o in range(0, s, c))
                                             for c, s in zip(chunks, lshape)))
        else:
            prev = da.from_zarr(root[str(i - 1)])
            # 2x2x2 mean of the level above (crop to even), then rechunk to 64³
            even = prev[tuple(slice(0, 2 * s) for s in lshape)]
            src = da.coarsen(np.mean, even, {0: 2, 1: 2, 2: 2}, trim_excess=True)
            src = src.astype(np.uint16).rechunk(chunks)
        da.store(src, arr, lock=False, compute=True)
        timings.append(round(time.perf_counter() - ti, 2))
        print(f"level {i} {lshape} written in {timings[-1]} s", flush=True)

    datasets = [{"path": str(i),
                 "coordinateTransformations": [{"type": "scale", "scale": [2.0 ** i] * 3}]}
                for i in range(len(levels))]
    from ome_zarr.format import FormatV04
    write_multiscales_metadata(root, datasets, fmt=FormatV04(),
                               axes=[{"name": "z", "type": "space"},
                                     {"name": "y", "type": "space"},
                                     {"name": "x", "type": "space"}],
                               name="spheres")
    du = sum(os.path.getsize(os.path.join(d, f))
             for d, _, fs in os.walk(path) for f in fs)
    info = {"path": path, "shape": list(shape), "levels": [list(l) for l in levels],
            "chunk": chunk, "dtype": "uint16", "codec": "blosc zstd clevel 3 bitshuffle",
            "zarr_format": 2, "ngff": "0.4",
            "decoded_bytes": int(np.prod(shape)) * 2, "disk_bytes": du,
            "gen_s": round(time.perf_counter() - t0, 2), "gen_s_per_level": timings,
            "peak_rss_mib": round(rss_peak_mib(), 1)}
    print(json.dumps(info), flush=True)
    return info


# ---------------------------------------------------------------- viewing

def gl_info(viewer):
    out = {}
    try:
        sc = viewer.window._qt_viewer.canvas._scene_canvas
        sc.set_current()
        from vispy.gloo import gl
        out["renderer"] = gl.glGetParameter(gl.GL_RENDERER)
        out["version"] = gl.glGetParameter(gl.GL_VERSION)
        out["max_3d_texture_size"] = int(gl.glGetParameter(gl.GL_MAX_3D_TEXTURE_SIZE))
        out["max_texture_size"] = int(gl.glGetParameter(gl.GL_MAX_TEXTURE_SIZE))
    except Exception as e:  # noqa: BLE001
        out["error"] = repr(e)
    return out


def rendered_shape(layer, viewer):
    """Shape of the array napari handed to vispy for this layer, and the texture's."""
    out = {}
    try:
        out["slice_shape"] = list(layer._slice.image.view.shape)
    except Exception as e:  # noqa: BLE001
        out["slice_shape_error"] = repr(e)
    try:
        vis = viewer.window._qt_viewer.canvas.layer_to_visual[layer]
        node = vis.node
        tex = getattr(node, "_texture", None)
        if tex is not None and getattr(tex, "shape", None) is not None:
            out["texture_shape"] = list(tex.shape)
        out["max_texture_size_3d"] = getattr(vis, "MAX_TEXTURE_SIZE_3D", None)
    except Exception as e:  # noqa: BLE001
        out["texture_error"] = repr(e)
    return out


def view_store(args):
    import numpy as np

    res = {"store": args.path, "how": args.how, "errors": []}
    t_start = time.perf_counter()
    import napari
    import vispy
    from qtpy.QtWidgets import QApplication
    res["napari"] = napari.__version__
    res["vispy"] = vispy.__version__
    try:
        import zarr
        import ome_zarr
        import dask
        res["zarr"] = zarr.__version__
        res["ome_zarr"] = ome_zarr.__version__
        res["dask"] = dask.__version__
        from importlib.metadata import version
        res["napari_ome_zarr"] = version("napari-ome-zarr")
        import qtpy
        res["qt"] = f"{qtpy.API_NAME} {qtpy.QT_VERSION}"
    except Exception as e:  # noqa: BLE001
        res["errors"].append(f"versions: {e!r}")
    res["import_s"] = round(time.perf_counter() - t_start, 3)

    t = time.perf_counter()
    viewer = napari.Viewer(show=True)
    QApplication.processEvents()
    res["viewer_create_s"] = round(time.perf_counter() - t, 3)
    res["gl"] = gl_info(viewer)
    res["rss_after_viewer_mib"] = round(rss_now_mib() or 0, 1)

    def camera():
        sc = getattr(viewer, "scene", None)  # napari >= 0.9: viewer.scene.camera
        return sc.camera if sc is not None and hasattr(sc, "camera") else viewer.camera

    def shot(label):
        ts = time.perf_counter()
        img = viewer.screenshot(canvas_only=True, flash=False)
        dt = time.perf_counter() - ts
        return img, dt

    try:
        t0 = time.perf_counter()
        if args.how == "plugin":
            layers = viewer.open(args.path, plugin="napari-ome-zarr")
            layer = layers[0]
        else:
            import dask.array as da
            import zarr
            g = zarr.open_group(args.path, mode="r")
            paths = [d["path"] for d in g.attrs["multiscales"][0]["datasets"]]
            levels = [da.from_zarr(g[p]) for p in paths]
            layer = viewer.add_image(levels, multiscale=True, name="store")
        t_open = time.perf_counter() - t0
        res["open_s"] = round(t_open, 3)
        res["multiscale"] = bool(layer.multiscale)
        res["level_shapes"] = [list(map(int, s)) for s in layer.level_shapes]
        res["data_type"] = type(layer.data[0] if layer.multiscale else layer.data).__name__
        res["data_level_2d"] = int(layer.data_level)
        res["contrast_limits"] = [float(c) for c in layer.contrast_limits]
        res["rendering"] = str(layer.rendering)
        res["scale"] = [float(x) for x in layer.scale]

        t1 = time.perf_counter()
        viewer.dims.ndisplay = 3
        res["set_ndisplay3_s"] = round(time.perf_counter() - t1, 3)
        img, dt_shot = shot("first")
        t_first = time.perf_counter() - t0
        res["first_3d_screenshot_s"] = round(dt_shot, 3)
        res["time_to_first_3d_picture_s"] = round(t_first, 3)
        res["canvas_px"] = list(img.shape[:2])
        res["first_picture_mean"] = round(float(img[..., :3].mean()), 2)
        res["data_level_3d"] = int(layer.data_level)
        res["shape_shown_3d"] = list(map(int, layer.level_shapes[layer.data_level]))
        res.update({f"first_{k}": v for k, v in rendered_shape(layer, viewer).items()})
        res["rss_after_first_3d_mib"] = round(rss_now_mib() or 0, 1)
        if args.save_png:
            from imageio import imwrite
            imwrite(args.save_png, img)

        # camera-only frames: rotate, redraw, time each screenshot
        frames = []
        for k in range(args.frames):
            cam = camera()
            a = list(cam.angles)
            a[1] = a[1] + 15.0
            cam.angles = tuple(a)
            _, dt = shot(f"rot{k}")
            frames.append(round(dt, 3))
        res["rotate_frame_s"] = frames

        # does it refine? zoom in 4x, let events run, look at the level again
        camera().zoom = camera().zoom * 4
        for _ in range(20):
            QApplication.processEvents()
            time.sleep(0.05)
        _, dt = shot("zoom")
        res["zoom4_frame_s"] = round(dt, 3)
        res["data_level_3d_after_zoom4"] = int(layer.data_level)
        camera().zoom = camera().zoom / 4

        if args.lock_level is not None:
            lv = args.lock_level
            sub = {"level": lv, "shape": list(map(int, layer.level_shapes[lv]))}
            try:
                tl = time.perf_counter()
                layer.locked_data_level = lv
                QApplication.processEvents()
                img2, dts = shot("locked")
                sub["time_to_picture_s"] = round(time.perf_counter() - tl, 3)
                sub["screenshot_s"] = round(dts, 3)
                sub["data_level"] = int(layer.data_level)
                sub.update(rendered_shape(layer, viewer))
                fr = []
                for k in range(args.frames):
                    a = list(camera().angles)
                    a[1] = a[1] + 15.0
                    camera().angles = tuple(a)
                    _, dt = shot(f"lrot{k}")
                    fr.append(round(dt, 3))
                sub["rotate_frame_s"] = fr
                sub["picture_mean"] = round(float(img2[..., :3].mean()), 2)
                if args.save_png:
                    from imageio import imwrite
                    imwrite(args.save_png.replace(".png", f"-lock{lv}.png"), img2)
            except Exception as e:  # noqa: BLE001
                import traceback
                sub["error"] = "".join(traceback.format_exception_only(type(e), e)).strip()
                res["errors"].append(f"lock level {lv}: {traceback.format_exc()}")
            sub["rss_mib"] = round(rss_now_mib() or 0, 1)
            res["locked"] = sub
    except Exception as e:  # noqa: BLE001
        import traceback
        res["errors"].append(traceback.format_exc())
        print(traceback.format_exc(), file=sys.stderr)
    res["peak_rss_mib"] = round(rss_peak_mib(), 1)
    try:
        viewer.close()
    except Exception:  # noqa: BLE001
        pass
    return res


def _jd(o):
    if hasattr(o, "tolist"):
        return o.tolist()
    return str(o)


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("path", help="OME-Zarr store (written with --make)")
    ap.add_argument("--make", metavar="Z,Y,X", help="write a synthetic store of this shape")
    ap.add_argument("--chunk", type=int, default=64)
    ap.add_argument("--min-size", type=int, default=64,
                    help="--make: stop the pyramid when the largest axis is <= this")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--how", choices=["plugin", "dask"], default="plugin")
    ap.add_argument("--frames", type=int, default=3, help="camera-only frames to time")
    ap.add_argument("--lock-level", type=int, default=None,
                    help="also time layer.locked_data_level = N in 3D")
    ap.add_argument("--save-png", default=None)
    ap.add_argument("--json", default=None, help="append the result to this JSON list file")
    args = ap.parse_args()

    if args.make:
        shape = [int(s) for s in args.make.split(",")]
        res = make_store(args.path, shape, args.chunk, args.min_size, args.workers)
        res["mode"] = "make"
    else:
        res = view_store(args)
        res["mode"] = "view"
        print(json.dumps(res, indent=1, default=_jd), flush=True)
    res["date"] = time.strftime("%Y-%m-%dT%H:%M:%S")
    res["load"] = list(os.getloadavg())
    if args.json:
        data = []
        if os.path.exists(args.json):
            with open(args.json) as f:
                data = json.load(f)
        data.append(res)
        with open(args.json, "w") as f:
            json.dump(data, f, indent=1, default=_jd)
    # exit without Qt teardown noise deciding the status
    sys.stdout.flush()
    os._exit(1 if res.get("errors") else 0)


if __name__ == "__main__":
    main()
