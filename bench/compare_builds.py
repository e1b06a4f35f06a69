#!/usr/bin/env python3
"""Two builds of lumivol side by side: the same scenes rendered alternately by each binary, in
one run (this machine's timings swing by up to 2x between runs, so only side by side counts).

    python3 bench/compare_builds.py OLD_BINARY NEW_BINARY [--rounds 3] [--out results.json]

For every scene it reports, per binary, the best camera-only frame (`render_min_ms` of
`--timings`) and each illumination pass's time (`illum_ms`, `glp_ms`, DAO's preprocessing),
best over the rounds, and the ratio new / old. Scenes: bonsai 256^3 at 512^2, step 0.5, the
benchmark's transfer function, CPU backend: unshaded, Phong, isosurface, LAO K = 16, GLP
global + ambient, DAO (fresh preprocessing), vicinity D = 312.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.environ.get("LUMIVOL_DATA", os.path.join(ROOT, "..", "shared", "data"))
BONSAI = os.path.join(DATA, "ct", "bonsai.nii.gz")
TF = os.path.join(ROOT, "bench", "tf", "bonsai.json")
BASE = [BONSAI, "--tf", TF, "--size", "512x512", "--step", "0.5", "--backend", "cpu", "--timings"]

SCENES = {
    "none": ["--shading", "none", "--repeat", "6"],
    "phong": ["--shading", "phong", "--repeat", "6"],
    "iso": ["--mode", "iso", "--iso", "60", "--repeat", "6"],
    "lao": ["--shading", "lao", "--lao-directions", "16", "--lao-backend", "cpu", "--repeat", "3"],
    "glp": ["--shading", "glp", "--glp-light", "dir:1,-1,1", "--glp-backend", "cpu", "--lao-backend", "cpu", "--repeat", "3"],
    "dao": ["--shading", "dao", "--no-dao-cache", "--repeat", "2"],
    "vicinity": ["--mode", "iso", "--iso", "60", "--shading", "vicinity", "--repeat", "2"],
}


def run(binary, scene, out_png):
    cmd = [binary, "render"] + BASE + SCENES[scene] + ["--out", out_png]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{p.stderr}")
    line = next(l for l in p.stdout.splitlines() if l.strip().startswith("{"))
    t = json.loads(line)
    dao = t.get("dao") or {}
    return {
        "frame_ms": t["render_min_ms"],
        "illum_ms": t.get("illum_ms") or 0.0,
        "glp_ms": t.get("glp_ms"),
        "dao_precompute_ms": dao.get("precompute_ms"),
    }


def best(rows, key):
    vals = [r[key] for r in rows if r.get(key) is not None]
    return min(vals) if vals else None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--out", help="write the results as JSON here")
    a = ap.parse_args()
    if not os.path.exists(BONSAI):
        sys.exit(f"bonsai not found at {BONSAI} (set LUMIVOL_DATA)")
    scenes = a.scenes.split(",")
    rows = {s: {"old": [], "new": []} for s in scenes}
    tmp = tempfile.mkdtemp()
    pictures_equal = {}
    for r in range(a.rounds):
        for s in scenes:
            # Alternate which goes first, so neither always runs on a warmer machine.
            order = ["old", "new"] if r % 2 == 0 else ["new", "old"]
            for which in order:
                png = os.path.join(tmp, f"{s}-{which}.png")
                rows[s][which].append(run(getattr(a, which), s, png))
            with open(os.path.join(tmp, f"{s}-old.png"), "rb") as f1, open(os.path.join(tmp, f"{s}-new.png"), "rb") as f2:
                pictures_equal[s] = f1.read() == f2.read()
        print(f"round {r + 1}/{a.rounds} done", file=sys.stderr)
    load = os.getloadavg()[0]
    commit = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    result = {"old": a.old, "new": a.new, "repo_commit": commit, "date": time.strftime("%Y-%m-%d %H:%M"),
              "machine": f"{os.cpu_count()} cores", "scene": " ".join(BASE), "rounds": a.rounds,
              "load_1min": load, "scenes": {}}
    print(f"| scene | frame old ms | frame new ms | new/old | passes old ms | passes new ms | new/old | same picture |")
    print("|---|---|---|---|---|---|---|---|")
    for s in scenes:
        fo, fn = best(rows[s]["old"], "frame_ms"), best(rows[s]["new"], "frame_ms")
        io_, in_ = best(rows[s]["old"], "illum_ms"), best(rows[s]["new"], "illum_ms")
        ratio = lambda n, o: f"{n / o:.2f}" if o else "–"
        print(f"| {s} | {fo:.1f} | {fn:.1f} | {ratio(fn, fo)} | {io_:.0f} | {in_:.0f} | {ratio(in_, io_)} | {'yes' if pictures_equal[s] else 'no'} |")
        result["scenes"][s] = {"old": rows[s]["old"], "new": rows[s]["new"], "same_picture": pictures_equal[s]}
    print(f"(best of {a.rounds} rounds each, alternating; load average {load:.2f})")
    if a.out:
        with open(a.out, "w") as f:
            json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
