#!/usr/bin/env python3
"""lumivol's benchmark suite: one command that builds the release binary, runs every
benchmark, writes bench/results.json and rewrites the generated parts of BENCHMARKS.md
(the blocks between `<!-- suite:NAME -->` markers; the prose around them is kept), the plots
in docs/img/bench/ and the gallery in docs/img/gallery/.

    python3 bench/suite.py                      # everything (≤ 25 min on the 2-core machine)
    python3 bench/suite.py --only techniques,vtk  # some groups, merged into results.json
    python3 bench/suite.py --quick              # small built-in volumes: checks the harness
                                                # (bench/results-quick.json, BENCHMARKS.md untouched)

Groups: techniques (every technique on bonsai at 512²: precomputation, camera-only frame,
peak memory, PSNR/SSIM against the Monte Carlo reference), head (the CT head for the gallery),
data (Phong, LAO and GLP shadows on engine, heptane, a CT and an MRI head, no reference), volume (built-in Shepp–Logan 64³…512³), image (bonsai at 256²…1024²), vtk (VTK's CPU ray
caster, bench/compare_vtk.py), vtk-glp (VTK's volumetric shadows, bench/compare_glp.py).

Needs: cargo, and for the VTK groups and the plots VTK and matplotlib in --vtk-python
(bench/README.md). If this Python lacks matplotlib the script re-runs itself under
--vtk-python. A failed step is recorded in results.json, the rest goes on, and the exit
status is 1.
"""
import argparse
import datetime
import hashlib
import json
import os
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import suite_scenes as S  # noqa: E402

ROOT, HERE = S.ROOT, S.HERE
GROUPS = ["techniques", "head", "data", "volume", "image", "vtk", "vtk-glp"]
VTK_PYTHON = "/var/tmp/vtk-venv/bin/python"


class StepError(Exception):
    """A benchmark step failed: its command and the end of its stderr."""


def log(msg):
    print(f"[suite {time.strftime('%H:%M:%S')}] {msg}", flush=True)


def rel(p):
    """A path as results.json records it: relative to the repository when inside it."""
    p = os.path.abspath(p)
    return os.path.relpath(p, ROOT) if p.startswith(os.path.dirname(ROOT) + os.sep) else p


def run(cmd, timeout=1200, env=None):
    """Runs cmd; returns stdout. Raises StepError with the command and stderr's end."""
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env, cwd=ROOT)
    except FileNotFoundError as e:
        raise StepError(f"{cmd[0]}: not found ({e})") from None
    except subprocess.TimeoutExpired:
        raise StepError(f"timed out after {timeout} s: {shlex.join(cmd)}") from None
    if p.returncode != 0:
        tail = "\n".join(p.stderr.strip().splitlines()[-5:])
        raise StepError(f"exit {p.returncode}: {shlex.join(cmd)}\n{tail}")
    return p.stdout


def run_json(cmd, timeout=1200):
    out = run(cmd, timeout).strip().splitlines()
    for line in reversed(out):
        if line.startswith("{"):
            return json.loads(line)
    raise StepError(f"no JSON line in the output of {shlex.join(cmd)}")


def machine():
    def first(path, key):
        try:
            with open(path) as f:
                for line in f:
                    if line.startswith(key):
                        return line.split(":", 1)[1].strip() if ":" in line else line.split("=", 1)[1].strip().strip('"')
        except OSError:
            return None
        return None

    mem = first("/proc/meminfo", "MemTotal")
    try:
        rustc = subprocess.run(["rustc", "--version"], capture_output=True, text=True).stdout.strip()
    except OSError:
        rustc = None
    return {
        "cpu": first("/proc/cpuinfo", "model name") or platform.processor(),
        "cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "memory_gib": round(int(mem.split()[0]) / 2**20, 1) if mem else None,
        "os": first("/etc/os-release", "PRETTY_NAME=") or platform.platform(),
        "kernel": platform.release(),
        "rustc": rustc,
        "python": platform.python_version(),
        "load_at_start": os.getloadavg(),
    }


def git_state():
    def g(*a):
        return subprocess.run(["git", *a], capture_output=True, text=True, cwd=ROOT).stdout.strip()

    dirty = [line for line in g("status", "--porcelain").splitlines() if line]
    return {"commit": g("rev-parse", "HEAD"), "branch": g("rev-parse", "--abbrev-ref", "HEAD"),
            "dirty": bool(dirty), "dirty_files": [line[3:] for line in dirty][:20]}


def file_hash(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


class Suite:
    def __init__(self, a):
        self.a = a
        self.quick = a.quick
        self.cfg = S.config(a.quick)
        if a.frames:
            self.cfg["frames"] = a.frames
        if a.spp:
            self.cfg["spp"] = a.spp
        target = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
        self.lumivol = a.lumivol or os.path.join(target, "release", "lumivol")
        self.work = tempfile.mkdtemp(prefix="lumivol-suite-")
        self.cache = a.cache_dir
        os.makedirs(self.cache, exist_ok=True)
        out = a.artefacts or (os.path.join(self.cache, "quick") if a.quick else os.path.join(ROOT, "docs", "img"))
        self.plots_dir = os.path.join(out, "bench")
        self.gallery_dir = os.path.join(out, "gallery")
        self.errors = []

    # --- running lumivol ---------------------------------------------------------------
    def render(self, scene, args, out, frames=None, size=None):
        w, h = size or scene["size"]
        cmd = [self.lumivol, "render", *scene["input_args"], "--size", f"{w}x{h}", "--step", str(scene["step"]),
               "--azimuth", str(scene["camera"]["azimuth"]), "--elevation", str(scene["camera"]["elevation"]),
               *(["--roll", str(scene["camera"]["roll"])] if "roll" in scene["camera"] else []),
               "--backend", "cpu", "--timings", "--repeat", str(frames or self.cfg["frames"]), "--out", out, *args]
        j = run_json(cmd)
        return cmd, j

    def compare(self, img, ref):
        return run_json([self.lumivol, "compare", img, ref])

    def reference(self, scene, kind, spp, seed=1):
        """The reference picture of `scene`, cached by everything that determines it."""
        args, params = S.REFERENCES[kind]
        if kind == "shadow":
            spp = 1  # no random sampling without ambient light
        args = args + ["--shading", "reference", "--spp", str(spp), "--seed", str(seed)]
        key = {
            "scene": {k: scene[k] for k in ("data", "tf", "size", "step", "camera")},
            "data_sha256": file_hash(scene["input_args"][0]) if scene["data"] and not scene["data"].startswith("builtin:") else None,
            "tf_sha256": file_hash(scene["input_args"][2]) if "--tf" in scene["input_args"] else None,
            "reference_rs": file_hash(os.path.join(ROOT, "crates", "lumivol-cpu", "src", "reference.rs")),
            "args": args,
        }
        digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:20]
        png = os.path.join(self.cache, f"ref-{scene['name']}-{kind}-{spp}spp-s{seed}-{digest}.png")
        meta = png[:-4] + ".json"
        if os.path.exists(png) and os.path.exists(meta):
            with open(meta) as f:
                m = json.load(f)
            m["cached"] = True
            return png, m
        tmp = png + f".tmp{os.getpid()}.png"
        cmd, j = self.render(scene, args, tmp, frames=1)
        os.replace(tmp, png)
        m = {"cmd": shlex.join(cmd), "render_ms": j["render_ms"][0], "spp": spp, "seed": seed, "kind": kind,
             "params": params, "key": key, "cached": False, "peak_rss_mib": j.get("peak_rss_mib")}
        with open(meta, "w") as f:
            json.dump(m, f, indent=1)
        return png, m

    # --- groups --------------------------------------------------------------------------
    def row(self, scene, key, label, family, args, params, out, frames=None, size=None):
        cmd, j = self.render(scene, args, out, frames, size)
        frames_ms = j["render_ms"]
        return {
            "key": key, "label": label, "family": family, "scene": self.scene_record(scene, j, size),
            "params": params, "cmd": shlex.join(rel(c) if os.path.isabs(c) else c for c in cmd),
            "load_ms": j["load_ms"], "preprocess_ms": j["preprocess_ms"], "illum_ms": j.get("illum_ms", 0.0),
            "glp_ms": j.get("glp_ms"), "dao": j.get("dao"),
            "precompute_ms": j["preprocess_ms"] + (j.get("illum_ms") or 0.0),
            "frame_min_ms": min(frames_ms), "frame_median_ms": sorted(frames_ms)[len(frames_ms) // 2],
            "frames_ms": frames_ms, "peak_rss_mib": j["peak_rss_mib"], "samples": j.get("samples"),
            "renderer": j.get("renderer"),
        }

    def scene_record(self, scene, j, size=None):
        r = {k: scene[k] for k in ("name", "label", "data", "tf", "step", "camera")}
        r["size"] = list(size or scene["size"])
        r["dims"] = j.get("dims")
        r["type"] = j.get("type")
        return r

    def techniques(self, scene, group, with_refs=True, keys=None, spp=None):
        rows, refs = [], {}
        spp = spp or self.cfg["spp"]
        todo = [t for t in S.technique_rows(self.quick) if not keys or t[0] in keys]
        if with_refs:
            for kind in sorted({t[4] for t in todo if t[4]}):
                png, m = self.reference(scene, kind, spp)
                refs[kind] = {"png": png, **m}
                log(f"{group}: reference {kind}: {'cached' if m['cached'] else '%.1f s' % (m['render_ms'] / 1e3)}")
        if "ambient" in refs and not keys:
            # The reference's own noise: an independent estimate at spp/4 against it. The
            # difference's variance is (4 + 1)·σ²/spp, so the reference's PSNR against the
            # truth is that PSNR + 10·log10(5) dB.
            noisy, nm = self.reference(scene, "ambient", max(1, spp // 4), seed=2)
            c = self.compare(noisy, refs["ambient"]["png"])
            refs["ambient"]["noise"] = {"spp": nm["spp"], "psnr_db": c["psnr_db"], "ssim": c["ssim"],
                                        "estimated_psnr_vs_truth_db": None if c["psnr_db"] == "inf" else c["psnr_db"] + 6.99}
        for key, label, family, args, ref, params in todo:
            out = os.path.join(self.work, f"{group}-{scene['name']}-{key}.png")
            try:
                r = self.row(scene, key, label, family, args, params, out)
                r["png"] = out
                if ref and ref in refs:
                    c = self.compare(out, refs[ref]["png"])
                    r["reference"] = ref
                    r["psnr_db"], r["ssim"], r["rmse"] = c["psnr_db"], c["ssim"], c["rmse"]
            except StepError as e:
                self.fail(f"{group}/{scene['name']}/{key}", e)
                continue
            if key.startswith("lao"):
                r["per_direction_ms"] = r["illum_ms"] / params["K"]
            if key == "vicinity":
                r["per_direction_ms"] = r["illum_ms"] / params["D"]
            log(f"{group} ({scene['name']}): {label}: precompute {r['precompute_ms']:.0f} ms, frame {r['frame_min_ms']:.0f} ms"
                + (f", PSNR {r['psnr_db']:.1f} dB" if isinstance(r.get("psnr_db"), float) else ""))
            rows.append(r)
        return {"scene": scene["label"], "spp": spp, "references": refs, "rows": rows}

    def group_techniques(self):
        return self.techniques(self.cfg["main"], "techniques")

    def group_head(self):
        keys = {"phong", "lao-k16-half", "glp"}
        spp = self.cfg["head_spp"] if not self.a.spp else self.a.spp
        return self.techniques(self.cfg["head"], "head", keys=keys, spp=spp)

    def group_data(self):
        """The classic volumes (S.CLASSIC) with the τ the CLI picks itself: a few techniques each,
        timed, no reference (computing one per volume is over the suite's budget)."""
        rows, scenes = [], []
        for sc in self.cfg["data"]:
            if not os.path.exists(sc["input_args"][0]):
                self.fail(f"data/{sc['name']}", StepError(f"missing {sc['input_args'][0]} (see ../shared/data/SOURCES.md)"))
                continue
            got = self.techniques(sc, "data", with_refs=False, keys=set(S.DATA_KEYS))
            rows += got["rows"]
            scenes.append(sc["label"])
        return {"scenes": scenes, "rows": rows}

    def group_volume(self):
        rows = []
        for n in self.cfg["volumes"]:
            sc = S.builtin_scene("shepp-logan", n, self.cfg["volume_image"])
            todo = [("phong", "Phong", ["--shading", "phong"]),
                    ("lao-k16-half", "LAO K = 16, half", ["--shading", "lao"]),
                    ("glp", "GLP global + ambient", ["--shading", "glp", "--glp-light", "dir:" + S.LIGHT])]
            if n > self.cfg["volume_all"]:
                todo = todo[2:]
            if n <= self.cfg["volume_big"]:
                todo += [("dao", "DAO", ["--shading", "dao", "--no-dao-cache"]),
                         ("vicinity", "vicinity (iso)", ["--mode", "iso", "--shading", "vicinity"])]
            for key, label, args in todo:
                try:
                    r = self.row(sc, key, label, label.split()[0], args, {}, os.path.join(self.work, "v.png"), frames=3)
                except StepError as e:
                    self.fail(f"volume/{n}/{key}", e)
                    continue
                r["n"] = n
                log(f"volume {n}³ {label}: precompute {r['precompute_ms']:.0f} ms, frame {r['frame_min_ms']:.0f} ms, "
                    f"{r['peak_rss_mib']:.0f} MiB")
                rows.append(r)
        return {"rows": rows}

    def group_image(self):
        rows = []
        sc = self.cfg["image_scene"]
        for n in self.cfg["images"]:
            for key, label, args in [("none", "none", ["--shading", "none"]), ("phong", "Phong", ["--shading", "phong"]),
                                     ("lao-k16-half", "LAO K = 16, half", ["--shading", "lao"]),
                                     ("glp", "GLP global + ambient", ["--shading", "glp", "--glp-light", "dir:" + S.LIGHT])]:
                try:
                    r = self.row(sc, key, label, label.split()[0], args, {}, os.path.join(self.work, "i.png"),
                                 frames=3, size=(n, n))
                except StepError as e:
                    self.fail(f"image/{n}/{key}", e)
                    continue
                r["n"] = n
                log(f"image {n}² {label}: frame {r['frame_min_ms']:.0f} ms")
                rows.append(r)
        return {"rows": rows}

    def vtk_common(self):
        v = self.cfg["vtk"]
        if not os.path.exists(self.a.vtk_python):
            raise StepError(f"no VTK Python at {self.a.vtk_python}: install VTK as bench/README.md says "
                            "(python3 -m venv /var/tmp/vtk-venv && /var/tmp/vtk-venv/bin/pip install vtk), "
                            "or pass --vtk-python")
        if not os.path.exists(v["volume"]):
            raise StepError(f"VTK comparison volume missing: {v['volume']} (see ../shared/data/SOURCES.md)")
        return v, ["--volume", v["volume"], "--tf", S.BONSAI_TF, "--size", v["size"], "--lumivol", self.lumivol,
                   "--vtk-python", self.a.vtk_python]

    def group_vtk(self):
        v, common = self.vtk_common()
        raw = os.path.join(self.work, "vtk.jsonl")
        cmd = [sys.executable, os.path.join(HERE, "compare_vtk.py"), *common, "--rounds", str(v["rounds"]),
               "--frames", str(v["frames"]), "--json", raw]
        table = run(cmd, timeout=1800)
        with open(raw) as f:
            lines = [json.loads(line) for line in f if line.strip()]
        return {"cmd": shlex.join(rel(c) for c in cmd), "table": table, "raw": lines,
                "scene": {"data": rel(v["volume"]), "tf": rel(S.BONSAI_TF), "size": v["size"], "step": 0.5,
                          "camera": {"azimuth": 30, "elevation": 20, "fov": 30}}}

    def group_vtk_glp(self):
        v, common = self.vtk_common()
        out = {"runs": []}
        for scatter in ("0", "8"):
            raw = os.path.join(self.work, f"vtk-glp-{scatter}.jsonl")
            cmd = [sys.executable, os.path.join(HERE, "compare_glp.py"), *common, "--rounds", "1",
                   "--frames", "2" if not self.quick else "1", "--scatter", scatter, "--pictures", self.work,
                   "--json", raw]
            table = run(cmd, timeout=1800)
            with open(raw) as f:
                lines = [json.loads(line) for line in f if line.strip()]
            out["runs"].append({"scatter": int(scatter), "cmd": shlex.join(rel(c) for c in cmd), "table": table,
                                "raw": lines})
        out["scene"] = {"data": rel(v["volume"]), "tf": rel(S.BONSAI_TF), "size": v["size"], "light": S.LIGHT}
        return out

    def fail(self, what, e):
        msg = f"{what}: {e}"
        log("FAILED " + msg)
        self.errors.append(msg)


def build(a):
    # The CLI, and the engine's glp_frames example that compare_glp.py times.
    for cmd in (["cargo", "build", "--release", "-p", "lumivol-cli"],
                ["cargo", "build", "--release", "-p", "lumivol-engine", "--example", "glp_frames"]):
        log("building: " + shlex.join(cmd))
        p = subprocess.run(cmd, cwd=ROOT)
        if p.returncode != 0:
            raise StepError(f"exit {p.returncode}: {shlex.join(cmd)}")


def ensure_matplotlib(a):
    """Re-runs the suite under --vtk-python when this Python lacks matplotlib."""
    try:
        import matplotlib  # noqa: F401
        return True
    except ImportError:
        pass
    if os.path.exists(a.vtk_python) and os.path.abspath(sys.executable) != os.path.abspath(a.vtk_python) \
            and not os.environ.get("LUMIVOL_SUITE_REEXEC"):
        log(f"matplotlib is missing here: re-running under {a.vtk_python}")
        os.environ["LUMIVOL_SUITE_REEXEC"] = "1"
        os.execv(a.vtk_python, [a.vtk_python, os.path.abspath(__file__), *sys.argv[1:]])
    py = a.vtk_python if os.path.exists(a.vtk_python) else sys.executable
    log(f"matplotlib is missing: plots are skipped (a failed step). Install it with `{py} -m pip install matplotlib`")
    return False


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--only", help="comma-separated groups: " + ",".join(GROUPS))
    p.add_argument("--quick", action="store_true", help="small built-in volumes, few frames: checks the harness")
    p.add_argument("--write-md", action="store_true", help="with --quick: rewrite BENCHMARKS.md anyway")
    p.add_argument("--no-build", action="store_true", help="use the release binary as it is")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--report-only", action="store_true",
                   help="run nothing: rewrite BENCHMARKS.md, the plots and the gallery from the results file")
    p.add_argument("--frames", type=int, help="timed frames per row (default 5; --quick 2)")
    p.add_argument("--spp", type=int, help="reference samples per view sample (default 64; --quick 4)")
    p.add_argument("--results", help="results file (default bench/results.json; --quick bench/results-quick.json)")
    p.add_argument("--lumivol", help="the lumivol binary (default $CARGO_TARGET_DIR/release/lumivol)")
    p.add_argument("--vtk-python", default=VTK_PYTHON)
    p.add_argument("--cache-dir", default=os.path.join(os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")),
                                                       "lumivol", "bench"), help="reference pictures, reused across runs")
    p.add_argument("--artefacts", help="folder for bench/ plots and gallery/ (default docs/img; --quick the cache)")
    p.add_argument("--benchmarks-md", default=os.path.join(ROOT, "BENCHMARKS.md"))
    a = p.parse_args(argv)
    groups = GROUPS if not a.only else [g.strip() for g in a.only.split(",") if g.strip()]
    if a.report_only:
        groups, a.no_build = [], True
    bad = [g for g in groups if g not in GROUPS]
    if bad:
        p.error(f"unknown group(s) {', '.join(bad)}; choose from {', '.join(GROUPS)}")
    plots = not a.no_plots and ensure_matplotlib(a)
    results_path = a.results or os.path.join(HERE, "results-quick.json" if a.quick else "results.json")
    t0 = time.time()
    su = Suite(a)
    if not a.no_plots and not plots:
        su.fail("plots", StepError("matplotlib is missing (see above)"))
    log(f"{'quick' if a.quick else 'full'} suite: groups {', '.join(groups)}; {su.cfg['frames']} frames per row, "
        f"reference {su.cfg['spp']} spp, the head {su.cfg['head_spp']} (cached in {su.cache}); results → {rel(results_path)}")
    if not a.no_build:
        try:
            build(a)
        except StepError as e:
            su.fail("build", e)
    if not os.path.exists(su.lumivol):
        su.fail("build", StepError(f"no lumivol binary at {su.lumivol}"))
        groups = []

    results = {}
    if os.path.exists(results_path):
        try:
            with open(results_path) as f:
                results = json.load(f)
        except (OSError, ValueError) as e:
            log(f"cannot read {results_path} ({e}): starting a new one")
    results.setdefault("groups", {})
    run_info = {"date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                "machine": machine(), "git": git_state(), "quick": a.quick, "argv": sys.argv[1:],
                "frames": su.cfg["frames"], "spp": su.cfg["spp"], "lumivol": rel(su.lumivol)}
    if a.report_only and "last_run" in results:
        run_info = results["last_run"]
    results["last_run"] = run_info
    for g in groups:
        tg = time.time()
        log(f"group {g} …")
        try:
            data = getattr(su, "group_" + g.replace("-", "_"))()
        except StepError as e:
            su.fail(g, e)
            continue
        data["elapsed_s"] = round(time.time() - tg, 1)
        data["run"] = {k: run_info[k] for k in ("date", "git", "frames", "spp")}
        data["run"]["load"] = os.getloadavg()
        results["groups"][g] = data
        log(f"group {g}: {data['elapsed_s']:.0f} s")
        write_json(results_path, results)
    if not a.report_only:
        run_info["elapsed_s"] = round(time.time() - t0, 1)
        run_info["load_at_end"] = os.getloadavg()
        run_info["errors"] = su.errors

    import suite_report as R
    try:
        R.publish(results, su, plots=plots, write_md=(not a.quick) or a.write_md, md_path=a.benchmarks_md)
    except Exception as e:  # a failed report must not lose the measurements
        su.fail("report", StepError(f"{type(e).__name__}: {e}"))
        run_info["errors"] = su.errors
    write_json(results_path, results)
    shutil.rmtree(su.work, ignore_errors=True)
    log(f"done in {run_info['elapsed_s'] / 60:.1f} min; results in {rel(results_path)}"
        + (f"; {len(su.errors)} failed step(s):\n  " + "\n  ".join(su.errors) if su.errors else ""))
    return 1 if su.errors else 0


def write_json(path, results):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(results, f, indent=1, sort_keys=False)
        f.write("\n")
    os.replace(tmp, path)


if __name__ == "__main__":
    sys.exit(main())
