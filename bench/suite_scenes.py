"""What the benchmark suite measures: scenes, technique configurations, budgets, and the
figures the papers reported (TECHNIQUES.md), in one place so that results.json and
BENCHMARKS.md can say exactly what every row is."""
import os

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DATA = os.environ.get("LUMIVOL_DATA", os.path.join(ROOT, "..", "shared", "data"))

# The light of the shadow rows: a directional light toward (1, −1, 1), world LPS axes.
LIGHT = "1,-1,1"
# Global + ambient renders c·(k_a·I_a + k_d·L) with k_a = 0.2, k_d = 0.7 (Material::default).
# The shadow reference renders c·(I_bias + T(x → light)) (reference.rs with R_Ω = 0), so with
# I_bias = k_a, I_a = 1 (--glp-no-ambient) and I_0 = 1/k_d both integrate the same transport:
# c·(0.2 + T). The comparison then measures the light volume's shadows alone.
GLP_SHADOW_LIGHT = f"dir:{LIGHT}:1,1,1:{1 / 0.7:.6f}"


def scene(name, label, input_args, tf, size, data=None, camera=(30.0, 20.0)):
    """A scene: the volume (a file under DATA or a built-in), τ, image size and camera."""
    return {
        "name": name,
        "label": label,
        "data": data,
        "input_args": list(input_args),
        "tf": tf,
        "size": list(size),
        "step": 0.5,
        "camera": {"azimuth": camera[0], "elevation": camera[1], "fov": 30.0, "distance": "fits the view",
                   **({"roll": camera[2]} if len(camera) > 2 and camera[2] else {})},
    }


def file_scene(name, label, rel, size, tf=None, camera=(30.0, 20.0)):
    path = os.path.join(DATA, rel)
    args = [path] + (["--tf", tf] if tf else [])
    return scene(name, label, args, os.path.relpath(tf, ROOT) if tf else "auto", size, data=rel, camera=camera)


def builtin_scene(name, n, size, preset=None):
    args = ["--builtin", name, "--builtin-size", str(n)] + (["--preset", preset] if preset else [])
    return scene(f"{name}-{n}", f"built-in {name} {n}³", args, preset or f"{name} preset", size, data=f"builtin:{name}:{n}")


BONSAI_TF = os.path.join(HERE, "tf", "bonsai.json")


# The classic volumes beside bonsai and CT_pitch (../shared/data/SOURCES.md), each with the τ the
# CLI picks without --tf (the `auto` preset, from the histogram): (name, label, file, camera, small).
# headsq's header has no orientation and its slices run from the top of the head down (VTK's
# Medical1 example looks at it with view-up (0, 0, −1)): `--roll 180` with elevation −20 shows it
# upright from slightly above; azimuth 210 shows the face three-quarters. The camera is
# (azimuth, elevation[, roll]).
CLASSIC = [
    ("engine", "engine (CT)", os.path.join("ct", "engine.nii.gz"), (30.0, 20.0), False),
    ("heptane", "heptane (simulation)", os.path.join("sim", "heptane.nii.gz"), (30.0, 20.0), False),
    ("headsq", "CT head (headsq, quarter)", os.path.join("ct", "headsq_quarter.nhdr"), (210.0, -20.0, 180.0), True),
    ("mr-head", "MRI head (HeadMRVolume)", os.path.join("mri", "HeadMRVolume.mhd"), (30.0, 20.0), True),
]
# What the data group runs on each: keys of technique_rows (no reference: the budget).
DATA_KEYS = ["phong", "lao-k16-half", "glp-shadow-l16-half"]


def classic_scenes(size, small_only=False):
    return [file_scene(name, label, rel, size, camera=cam) for name, label, rel, cam, small in CLASSIC
            if small or not small_only]


def technique_rows(quick):
    """(key, label, family, args, reference kind, parameters). Reference kinds: "ambient"
    (I_amb only, headlight: what LAO and DAO approximate), "shadow" (I_bias + exact shadows of
    LIGHT: what the light volume approximates), "global" (0.2·I_amb + exact shadows: global + ambient),
    None (no matching reference)."""
    lao_dirs = [4, 16] if quick else [4, 16, 64]
    rows = [
        ("none", "none (τ colour)", "none", ["--shading", "none"], "ambient", {}),
        ("phong", "Phong, headlight", "Phong", ["--shading", "phong"], "ambient", {"light": "headlight"}),
    ]
    for k in lao_dirs:
        res = "full" if k == 64 else "half"
        rows.append((f"lao-k{k}-{res}", f"LAO K = {k}, {res}", "LAO",
                     ["--shading", "lao", "--lao-directions", str(k), "--lao-resolution", res], "ambient",
                     {"K": k, "R": 16, "M": 16, "a": 1, "resolution": res}))
    rows += [
        ("dao", "DAO, β = 0", "DAO", ["--shading", "dao", "--dao-bleeding", "0", "--no-dao-cache"], "ambient",
         {"r": 16, "b": 8, "j": 16, "m": 2048, "beta": 0, "cache": "off"}),
        ("vicinity", "vicinity × 1 (iso)", "vicinity", ["--mode", "iso", "--shading", "vicinity"], None,
         {"D": 312, "R_v": 16, "iso": "where τ's opacity starts"}),
        ("phong-light", f"Phong, light {LIGHT}", "Phong", ["--shading", "phong", "--light", LIGHT], "shadow",
         {"light": LIGHT}),
    ]
    glp = [(16, "half"), (4, "half")] + ([] if quick else [(16, "full"), (32, "half")])
    for seg, res in glp:
        rows.append((f"glp-shadow-l{seg}-{res}", f"GLP shadows L = {seg}, {res}", "GLP",
                     ["--shading", "glp", "--glp-no-ambient", "--glp-light", GLP_SHADOW_LIGHT,
                      "--glp-segment", str(seg), "--glp-samples", str(seg), "--glp-resolution", res], "shadow",
                     {"L": seg, "M": seg, "resolution": res, "I_a": 1, "I_0": round(1 / 0.7, 6), "light": LIGHT}))
    rows.append(("glp", "GLP global + ambient", "GLP", ["--shading", "glp", "--glp-light", GLP_SHADOW_LIGHT], "global",
                 {"L": 16, "M": 16, "resolution": "half", "LAO": "K = 16, R = 16, half", "light": LIGHT,
                  "I_0": round(1 / 0.7, 6)}))
    # First-order scattering has no Monte Carlo reference here (it would need a second bounce):
    # its row gives the cost.
    rows.append(("glp-scatter", "GLP global + ambient + scattering R_Ω = 8", "GLP",
                 ["--shading", "glp", "--glp-light", GLP_SHADOW_LIGHT, "--glp-scatter-radius", "8"], None,
                 {"L": 16, "M": 16, "resolution": "half", "LAO": "K = 16, R = 16, half", "light": LIGHT,
                  "I_0": round(1 / 0.7, 6), "R_Omega": 8, "K": 16, "M_s": "one per light voxel (4)"}))
    return rows


REFERENCES = {
    "ambient": (["--lao-radius", "16", "--lao-offset", "1", "--lao-bias", "0"],
                {"R": 16, "a": 1, "bias": 0, "emission": True, "light": "none (ambient only)"}),
    "shadow": (["--light", LIGHT, "--lao-radius", "0", "--lao-offset", "0", "--lao-bias", "0.2"],
               {"R": 0, "bias": 0.2, "light": LIGHT, "note": "deterministic: exact shadow rays, no sampling"}),
    # Global + ambient renders c·(k_a·I_a + k_d·L); with I_0 = 1/k_d that is c·(0.2·I_a + T), and
    # the reference with ambient weight k_a integrates the same: c·(0.2·I_amb + T).
    "global": (["--light", LIGHT, "--lao-radius", "16", "--lao-offset", "1", "--lao-bias", "0",
                "--ref-ambient-weight", "0.2"],
               {"R": 16, "a": 1, "bias": 0, "emission": True, "ambient_weight": 0.2, "light": LIGHT}),
}


def config(quick):
    """Budget: what each group runs. The full suite is sized for ≤ 25 min on the 2-core
    development machine (measured: see BENCHMARKS.md's suite section)."""
    if quick:
        return {
            "frames": 2, "spp": 4, "head_spp": 4,
            "main": builtin_scene("ao-scene", 40, (96, 96)),
            "head": builtin_scene("shepp-logan", 40, (96, 96)),
            "volumes": [24, 32, 48], "volume_image": (64, 64), "volume_big": 32, "volume_all": 32,
            "images": [48, 96], "image_scene": builtin_scene("ao-scene", 32, (0, 0)),
            "vtk": {"volume": os.path.join(DATA, "sim", "fuel.nii.gz"), "size": "96x96", "rounds": 1, "frames": 1},
            "data": classic_scenes((96, 96), small_only=True),
        }
    return {
        # The reference at 512²: bonsai 64 spp took 8.6 min (+ 2.3 min for the 16-spp noise check,
        # 1.8 min for the shadow reference) under load ≈ 11; the CT head 11.7 min at 64 spp, so
        # it gets 16 (≈ 3 min).
        "frames": 5, "spp": 64, "head_spp": 16,
        "main": file_scene("bonsai", "bonsai 256³ (CT)", os.path.join("ct", "bonsai.nii.gz"), (512, 512), BONSAI_TF),
        "head": file_scene("ct-head", "CT head (CT_pitch)", os.path.join("ct", "CT_pitch.nii.gz"), (512, 512),
                           camera=(0.0, 10.0)),
        # 512³: generating the built-in phantom alone takes 30 s (3 min under load), so only
        # global + ambient (LAO + light volume + frame) runs there.
        "volumes": [64, 128, 256, 512], "volume_image": (512, 512), "volume_big": 128, "volume_all": 256,
        "images": [256, 512, 1024],
        "image_scene": file_scene("bonsai", "bonsai 256³ (CT)", os.path.join("ct", "bonsai.nii.gz"), (0, 0), BONSAI_TF),
        "vtk": {"volume": os.path.join(DATA, "ct", "bonsai.nii.gz"), "size": "512x512", "rounds": 2, "frames": 4},
        "data": classic_scenes((512, 512)),
    }


# The figures the papers reported (TECHNIQUES.md), set beside ours in BENCHMARKS.md:
# (what, our row key and how to read it, the paper's figure, the paper and its setting).
PAPERS = [
    # Ours per direction: the pass's time over its directions (amortised, one-off costs
    # included); the marginal cost, the slope over K or D, is in bench/runs/cpu_passes-*.txt.
    ("LAO: one direction of the LAO volume (amortised: the K = 64 full-resolution pass ÷ 64)",
     ("lao-k64-full", "per_direction"), "51 ms",
     "Hernell et al. 2007, GeForce 8800 Ultra"),
    ("Vicinity shading: one direction (amortised: the 312-direction pass ÷ 312)", ("vicinity", "per_direction"),
     "2.8 s",
     "Stewart 2003, 256×256×203 skull"),
    ("Vicinity shading: 312 directions", ("vicinity", "precompute"), "14.3 min", "Stewart 2003"),
    ("DAO: preprocessing (histograms + clustering)", ("dao", "precompute"), "71.9 min",
     "Ropinski et al. 2008, 256×256×147 head, r = 16"),
    ("GLP: light volume, L = 4, 128³ (ours half: 129³)", ("glp-shadow-l4-half", "glp"), "439 ms",
     "Hernell et al. 2008, GPU, 1024²"),
    ("GLP: light volume, L = 16, 128³ (ours half: 129³)", ("glp-shadow-l16-half", "glp"), "380 ms",
     "Hernell et al. 2008"),
    ("GLP: light volume, L = 16, 256³ (ours full)", ("glp-shadow-l16-full", "glp"), "641 ms",
     "Hernell et al. 2008"),
    ("GLP: light volume, L = 32, 128³ (ours half: 129³)", ("glp-shadow-l32-half", "glp"), "463 ms",
     "Hernell et al. 2008"),
]
