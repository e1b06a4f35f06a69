"""From results.json to the gallery, the plots and the generated blocks of BENCHMARKS.md."""
import os
import shutil
import statistics

import suite_md as M
import suite_scenes as S

ROOT = S.ROOT
SUITE = "## The benchmark suite"
DATA = "### The classic volumes"
GALLERY_KEYS = {
    "techniques": ["none", "phong", "lao-k16-half", "dao", "vicinity", "glp", "ref:ambient", "ref:shadow", "ref:global"],
    "head": ["phong", "lao-k16-half", "glp", "ref:ambient"],
    "data": ["lao-k16-half", "glp-shadow-l16-half"],
}


def _params(p):
    return ", ".join(f"{k} = {v}" for k, v in p.items()) if p else ""


def _psnr(r):
    v = r.get("psnr_db")
    return None if v is None else M.fmt_db(v)


def gallery_items(results):
    """(scene name, scene label, key, holder) of each picture the gallery shows, in its order:
    GALLERY_KEYS of every scene of every group (a group's rows may hold several scenes); the
    holder is the row, or for a "ref:" key the group's reference of that kind."""
    for g, keys in GALLERY_KEYS.items():
        data = results["groups"].get(g)
        if not data:
            continue
        scenes = {}
        for r in data.get("rows", []):
            scenes.setdefault(r["scene"]["name"], r["scene"]["label"])
        for name, label in (scenes.items() or [(g, data.get("scene", g))]):
            rows = {r["key"]: r for r in data.get("rows", []) if r["scene"]["name"] == name}
            for k in keys:
                holder = data.get("references", {}).get(k[4:]) if k.startswith("ref:") else rows.get(k)
                if holder is not None:
                    yield name, label, k, holder


def gallery(results, su):
    """Copies each technique's picture and the references into the gallery folder."""
    os.makedirs(su.gallery_dir, exist_ok=True)
    for name, _, k, holder in list(gallery_items(results)):
        src = holder.get("png")
        dst = os.path.join(su.gallery_dir, f"{name}-{k.replace('ref:', 'reference-')}.png")
        if src and os.path.exists(src):
            shutil.copyfile(src, dst)
        if os.path.exists(dst):
            holder["gallery"] = os.path.relpath(dst, ROOT)
    for data in results["groups"].values():
        for r in data.get("rows", []):
            r.pop("png", None)


def run_block(results):
    lr = results["last_run"]
    m, git = lr["machine"], lr["git"]
    cached = any(ref.get("cached") for g in results["groups"].values() for ref in g.get("references", {}).values())
    lines = [
        f"Last run: {lr['date']}, commit `{git['commit'][:10]}`{' (uncommitted changes)' if git['dirty'] else ''}, "
        f"`{' '.join(['python3 bench/suite.py'] + lr['argv'])}`, {lr.get('elapsed_s', 0) / 60:.1f} min"
        + (" (reference pictures marked \"cached\" below came from the cache; computing them adds their times)."
           if cached else "."),
        f"Machine: {m['cpu']}, {m['cores']} cores, {m['memory_gib']} GiB, {m['os']} (kernel {m['kernel']}), "
        f"{m['rustc']}; load average {m['load_at_start'][0]:.1f} at the start, "
        f"{lr.get('load_at_end', [0])[0]:.1f} at the end (other builds share the machine: timings swing up to 2×).",
        f"Budget: {lr['frames']} camera-only frames per row (best and median), the reference at {lr['spp']} spp "
        f"(the CT head's at {results['groups'].get('head', {}).get('spp', '—')}) "
        "(cached by scene, parameters and the reference's source, so reruns skip it). Every group records its own "
        "date, commit and load in `bench/results.json`; groups rerun with `--only` replace theirs there.",
    ]
    per = [f"{name} {g['run']['date'][:16].replace('T', ' ')} (`{g['run']['git']['commit'][:10]}`, load "
           f"{g['run']['load'][0]:.1f}, {g.get('elapsed_s', 0):.0f} s)" for name, g in results["groups"].items() if "run" in g]
    if per:
        lines.append("Groups, as last run: " + "; ".join(per) + ".")
    if lr.get("errors"):
        lines.append("**Failed steps in the last run:** " + "; ".join(e.splitlines()[0] for e in lr["errors"]))
    return "\n\n".join(lines)


def techniques_block(data):
    refs = data["references"]
    rows = []
    for r in data["rows"]:
        rows.append([r["label"], _params(r["params"]), M.fmt_s(r["precompute_ms"]),
                     f"{M.fmt_s(r['frame_min_ms'])} / {M.fmt_s(r['frame_median_ms'])}", f"{r['peak_rss_mib']:.0f} MiB",
                     r.get("reference"), _psnr(r), None if r.get("ssim") is None else f"{r['ssim']:.3f}"])
    sc = data["rows"][0]["scene"] if data["rows"] else {}
    head = (f"**{data['scene']}**, `{sc.get('tf')}`, {sc.get('size', ['?'])[0]}×{sc.get('size', ['?', '?'])[1]}, "
            f"step {sc.get('step')}, camera azimuth {sc.get('camera', {}).get('azimuth')}°, elevation "
            f"{sc.get('camera', {}).get('elevation')}°, CPU, 2 threads. Precomputation = brick grid, τ "
            "classification and normals + the technique's illumination volume; the frame reuses them (a camera move).")
    t = M.table(["technique", "parameters", "precomputation", "frame best / median", "peak memory", "reference",
                 "PSNR", "SSIM"], rows)
    notes = []
    amb = refs.get("ambient")
    if amb:
        n = amb.get("noise", {})
        est = n.get("estimated_psnr_vs_truth_db")
        notes.append(f"- *ambient* reference: Monte Carlo, ambient light over all directions within R_Ω = 16 (a = 1, "
                     f"no bias, τ's emission), {amb['spp']} spp, {M.fmt_s(amb['render_ms'])}"
                     f"{' when it was computed (cached since)' if amb.get('cached') else ''}; what LAO and DAO approximate, and Phong's ambient "
                     "stands in for."
                     + (f" Its own noise: an independent {n['spp']}-spp estimate is at {M.fmt_db(n['psnr_db'])} from it, "
                        f"so it is ≈ {est:.1f} dB from the truth: errors near that are noise." if est else ""))
    sh = refs.get("shadow")
    if sh:
        notes.append(f"- *shadow* reference: c·(0.2 + T(x → light)) with exact shadow rays toward ({S.LIGHT}), no "
                     f"sampling, {M.fmt_s(sh['render_ms'])}{' when it was computed (cached since)' if sh.get('cached') else ''}. The GLP shadow rows "
                     "render the same transport (`--glp-no-ambient`, I_0 = 1/k_d: c·(k_a + k_d·I_0·L)), so their error "
                     "is the light volume's; Phong with the same light shows what local lighting misses.")
    gl = refs.get("global")
    if gl:
        notes.append(f"- *global* reference: c·(0.2·I_amb + T(x → light)), the ambient integral above weighted by "
                     f"k_a = 0.2 (`--ref-ambient-weight 0.2`) plus exact shadows toward ({S.LIGHT}), {gl['spp']} spp, "
                     f"{M.fmt_s(gl['render_ms'])}{' when it was computed (cached since)' if gl.get('cached') else ''}. "
                     "GLP global + ambient with I_0 = 1/k_d renders the same transport: c·(k_a·I_a + k_d·I_0·L).")
    notes.append("- No reference: vicinity shading (an isosurface; the reference composites DVR) and GLP's first-order "
                 "scattering (the reference has no second bounce of light); their rows give the cost.")
    cmds = "\n".join(f"    {r['cmd']}" for r in data["rows"])
    refcmds = "\n".join(f"    {v['cmd']}" for v in refs.values())
    return "\n".join([head, "", t, "", *notes, "", "<details><summary>commands</summary>", "", refcmds, cmds, "",
                      "</details>"])


def papers_block(data):
    rows = {r["key"]: r for r in data["rows"]}
    out = []
    for what, (key, field), theirs, who in S.PAPERS:
        r = rows.get(key)
        if r is None:
            ours = None
        elif field == "per_direction":
            ours = M.fmt_s(r.get("per_direction_ms"))
        elif field == "glp":
            ours = M.fmt_s(r.get("glp_ms"))
        else:
            ours = M.fmt_s(r["precompute_ms"])
        out.append([what, ours, theirs, who])
    return (f"Ours: {data['scene']}, 2-core CPU, this run; theirs: the papers' GPUs (or CPUs of their time) "
            "and data (TECHNIQUES.md), so the columns are not the same work.\n\n"
            + M.table(["", "lumivol (this run)", "paper", "paper's setting"], out))


def _by(rows, key, n):
    for r in rows:
        if r["key"] == key and r["n"] == n:
            return r
    return None


def _pf(r):
    return None if r is None else f"{M.fmt_s(r['precompute_ms'])} / {M.fmt_s(r['frame_min_ms'])}"


def volume_block(data):
    rows = data["rows"]
    ns = sorted({r["n"] for r in rows})
    out = []
    for n in ns:
        mem = max(r["peak_rss_mib"] for r in rows if r["n"] == n)
        out.append([f"{n}³", _pf(_by(rows, "phong", n)), _pf(_by(rows, "lao-k16-half", n)), _pf(_by(rows, "glp", n)),
                    _pf(_by(rows, "dao", n)), _pf(_by(rows, "vicinity", n)), f"{mem:.0f} MiB"])
    sc = rows[0]["scene"] if rows else {"size": ["?", "?"]}
    return (f"Built-in Shepp–Logan phantom N³ (u8, its preset τ), {sc['size'][0]}×{sc['size'][1]}, step 0.5; "
            "precomputation / best camera-only frame of 3. To keep the suite in its budget DAO and vicinity run up to "
            f"{max((r['n'] for r in rows if r['key'] == 'dao'), default='—')}³ (bonsai's 256³ figures are above), and "
            "at 512³, where generating the phantom alone takes 30 s or more, only global + ambient.\n\n"
            + M.table(["volume", "Phong", "LAO K = 16, half", "GLP global + ambient", "DAO", "vicinity (312)",
                       "peak memory (largest)"], out)
            + "\n\n![time against volume size](docs/img/bench/volume.png)")


def image_block(data):
    rows = data["rows"]
    ns = sorted({r["n"] for r in rows})
    keys = [("none", "none"), ("phong", "Phong"), ("lao-k16-half", "LAO K = 16, half"), ("glp", "GLP global + ambient")]
    out = []
    for n in ns:
        cells = []
        for k, _ in keys:
            r = _by(rows, k, n)
            cells.append(None if r is None else f"{M.fmt_s(r['frame_min_ms'])} / {M.fmt_s(r['frame_median_ms'])}")
        out.append([f"{n}²"] + cells)
    sc = rows[0]["scene"] if rows else {}
    return (f"{sc.get('label')}, `{sc.get('tf')}`, step 0.5: camera-only frame, best / median of 3 "
            "(the illumination volumes do not depend on the image size).\n\n"
            + M.table(["image"] + [label for _, label in keys], out)
            + "\n\n![time against image size](docs/img/bench/image.png)")


def data_block(data):
    """The classic volumes: one line per volume and technique, no reference."""
    rows, seen = [], set()
    cams = {(r["scene"]["camera"]["azimuth"], r["scene"]["camera"]["elevation"]) for r in data["rows"]}
    for r in data["rows"]:
        sc = r["scene"]
        first = sc["name"] not in seen
        seen.add(sc["name"])
        what = sc["label"] + (f" (az {sc['camera']['azimuth']}°, el {sc['camera']['elevation']}°)" if len(cams) > 1 else "")
        dims = "×".join(str(d) for d in sc["dims"]) + f" {sc.get('type')}" if sc.get("dims") else None
        rows.append([what if first else "", f"`{sc['data']}`" if first else "", dims if first else "", r["label"],
                     M.fmt_s(r["precompute_ms"]), f"{M.fmt_s(r['frame_min_ms'])} / {M.fmt_s(r['frame_median_ms'])}",
                     f"{r['peak_rss_mib']:.0f} MiB"])
    sc = data["rows"][0]["scene"] if data["rows"] else {"size": ["?", "?"], "tf": "auto", "step": 0.5}
    cam = (f", camera azimuth {next(iter(cams))[0]}°, elevation {next(iter(cams))[1]}°" if len(cams) == 1 else "")
    head = (f"Files in `../shared/data` (SOURCES.md there), τ `{sc['tf']}` (what `lumivol render` picks without "
            f"`--tf`: from the histogram), {sc['size'][0]}×{sc['size'][1]}, step {sc['step']}{cam}, CPU, 2 threads; "
            "the techniques as in the bonsai table (GLP shadows: light toward "
            f"({S.LIGHT}), no ambient). Precomputation and frame as there; no reference (its Monte Carlo "
            "render per volume is over the suite's budget).")
    cmds = "\n".join(f"    {r['cmd']}" for r in data["rows"])
    return "\n".join([head, "", M.table(["volume", "file", "dims, type", "technique", "precomputation",
                                          "frame best / median", "peak memory"], rows),
                      "", "<details><summary>commands</summary>", "", cmds, "", "</details>"])


def vtk_block(data):
    raw = data["raw"]
    out = []
    for shade, label in (("off", "none"), ("on", "Phong")):
        lum = [ms / 1e3 for r in raw if r.get("shade") == shade and "render_ms" in r for ms in r["render_ms"]]
        vtk = [s for r in raw if r.get("shade") == shade and "frames_s" in r for s in r["frames_s"]]
        lm = [r["peak_rss_mib"] for r in raw if r.get("shade") == shade and "peak_rss_mib" in r]
        vm = [r["peak_rss_mb"] for r in raw if r.get("shade") == shade and "peak_rss_mb" in r]
        sm = [r["samples"] for r in raw if r.get("shade") == shade and "samples" in r]
        if not lum or not vtk:
            continue
        lb, lmed, vb, vmed = min(lum), statistics.median(lum), min(vtk), statistics.median(vtk)
        out.append([label, f"{lb:.3f} / {lmed:.3f}", f"{vb:.3f} / {vmed:.3f}", f"{vb / lb:.1f}× / {vmed / lmed:.1f}×",
                    f"{sm[0] / lb / 1e6:.0f} M", f"{max(lm):.0f} / {max(vm):.0f}"])
    ver = next((r.get("vtk_version") for r in raw if r.get("tool") == "vtk"), "?")
    rounds = len([r for r in raw if r.get("tool") == "vtk"]) // 2
    git = data["run"].get("git") or {}
    return (f"Generated by the suite (`{data['cmd']}`): {rounds} rounds alternating the two, VTK {ver}, "
            f"{data['run']['date']}, commit {git.get('commit', '?')[:7]}, load {data['run']['load'][0]:.1f}.\n\n"
            + M.table(["shading", "lumivol best / median (s)", "VTK best / median (s)", "VTK ÷ lumivol, best / median",
                       "lumivol samples/s", "peak RSS lumivol / VTK (MiB)"], out))


def vtk_glp_block(data):
    cols, vtk = {}, {"first": [], "camera": [], "light": []}
    for run in data["runs"]:
        # glp_frames' lines: each figure measured in one session (compare_glp.py's docstring).
        lum = [r for r in run["raw"] if "first_ms" in r]
        vt = [r for r in run["raw"] if r.get("tool") == "vtk"]
        cam = [r for r in vt if r.get("vary", "camera") == "camera"]
        lit = [r for r in vt if r.get("vary") == "light"]
        if not lum:
            continue
        cols[run["scatter"]] = {
            "first": min(r["first_ms"] for r in lum) / 1e3,
            "camera": min(r["camera_min_ms"] for r in lum) / 1e3,
            "light": min(r["light_min_ms"] for r in lum) / 1e3,
        }
        vtk["first"] += [r["warmup_s"] for r in cam]
        vtk["camera"] += [r["min_s"] for r in cam]
        vtk["light"] += [r["min_s"] for r in lit]
    out = []
    for what, label in (("first", "first frame"), ("camera", "camera-only frame"), ("light", "light change + frame")):
        v = min(vtk[what]) if vtk[what] else None
        cells = []
        for sc in sorted(cols):
            t = cols[sc][what]
            cells.append(f"{t:.3f} s" + (f" ({v / t:.1f}× faster)" if v and v >= t else f" ({v / t:.2f}×: slower)" if v else ""))
        out.append([label] + cells + [None if v is None else f"{v:.3f} s"])
    heads = [("lumivol, shadows" if sc == 0 else f"lumivol, shadows + scattering R_Ω = {sc}") for sc in sorted(cols)]
    sc = data["scene"]
    git = data["run"].get("git") or {}
    return (f"Generated by the suite: `{data['runs'][0]['cmd']}` and the same with `--scatter 8`; "
            f"{os.path.basename(sc['data'])}, {sc['size']}, light toward ({sc['light']}), {data['run']['date']}, "
            f"commit {git.get('commit', '?')[:7]}, load {data['run']['load'][0]:.1f}.\n\n"
            + M.table([f"{sc['size']}, {os.path.basename(sc['data']).split('.')[0]}"] + heads + ["VTK (best)"], out))


def gallery_block(results):
    cells = []
    for _, label, k, h in gallery_items(results):
        if not h.get("gallery"):
            continue
        if k.startswith("ref:"):
            what = "exact shadows" if k == "ref:shadow" else f"{h['spp']} spp"
            cells.append((h["gallery"], f"{label}: the {k[4:]} reference ({what}, "
                                        f"{M.fmt_s(h['render_ms'])}{', cached' if h.get('cached') else ''})"))
        else:
            err = f", {_psnr(h)} / SSIM {h['ssim']:.3f} vs the {h['reference']} reference" if h.get("psnr_db") else ""
            cells.append((h["gallery"], f"{label}: {h['label']} ({M.fmt_s(h['precompute_ms'])} + "
                                        f"{M.fmt_s(h['frame_min_ms'])}{err})"))
    lines = ["Each technique on the same view, rendered by the suite's techniques, head and data groups (commands in "
             "the tables' details, results.json).", "", "| | | | |", "|---|---|---|---|"]
    for i in range(0, len(cells), 4):
        chunk = cells[i:i + 4] + [("", "")] * (4 - len(cells[i:i + 4]))
        lines.append("| " + " | ".join(f"![{os.path.basename(p)}]({p})" if p else "" for p, c in chunk) + " |")
        lines.append("| " + " | ".join(c for _, c in chunk) + " |")
    return "\n".join(lines)


def publish(results, su, plots, write_md, md_path):
    gallery(results, su)
    if plots:
        import suite_plots
        suite_plots.plot_all(results, su.plots_dir)
    if not write_md:
        return
    g = results["groups"]
    blocks = [("suite-run", run_block(results), SUITE)]
    if "techniques" in g:
        blocks += [("suite-techniques", techniques_block(g["techniques"])
                    + "\n\n![error against time](docs/img/bench/error_time.png)", SUITE),
                   ("suite-papers", papers_block(g["techniques"]), SUITE)]
    if "volume" in g:
        blocks.append(("suite-volume", volume_block(g["volume"]), SUITE))
    if "image" in g:
        blocks.append(("suite-image", image_block(g["image"]), SUITE))
    if "vtk" in g:
        blocks.append(("vtk", vtk_block(g["vtk"]), "## Foundation: the CPU ray caster against VTK"))
    if "vtk-glp" in g:
        blocks.append(("vtk-glp", vtk_glp_block(g["vtk-glp"]), "### Against VTK's volumetric shadows"))
    if "data" in g:
        blocks.append(("suite-data", data_block(g["data"]), DATA))
    if any(k in g for k in GALLERY_KEYS):
        blocks.append(("gallery", gallery_block(results), "## Gallery"))
    with open(md_path) as f:
        text = f.read()
    new = M.replace_blocks(text, blocks)
    with open(md_path + ".tmp", "w") as f:
        f.write(new)
    os.replace(md_path + ".tmp", md_path)
