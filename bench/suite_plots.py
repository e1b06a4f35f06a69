"""The suite's plots (matplotlib, small PNGs): error against time for each technique, time
against volume size, time against image size."""
import math
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import NullFormatter, ScalarFormatter  # noqa: E402

COLOURS = {"none": "#888888", "Phong": "#1f77b4", "LAO": "#2ca02c", "DAO": "#9467bd", "GLP": "#d62728",
           "vicinity": "#8c564b"}
DPI = 80


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def error_time(data, path):
    """PSNR against the reference over precomputation + one camera-only frame."""
    refs = [k for k in ("ambient", "shadow", "global") if any(r.get("reference") == k for r in data["rows"])]
    fig, axes = plt.subplots(1, max(len(refs), 1), figsize=(4.5 * max(len(refs), 1), 3.8), sharey=False, squeeze=False)
    for ax, ref in zip(axes[0], refs):
        placed = []
        for r in data["rows"]:
            if r.get("reference") != ref or not isinstance(r.get("psnr_db"), (int, float)):
                continue
            t = (r["precompute_ms"] + r["frame_min_ms"]) / 1e3
            ax.scatter([t], [r["psnr_db"]], color=COLOURS.get(r["family"], "k"), s=30)
            # Labels of points close together are stacked instead of drawn over each other.
            near = sum(1 for pt, py in placed if abs(math.log10(t / pt)) < 0.3 and abs(r["psnr_db"] - py) < 2)
            placed.append((t, r["psnr_db"]))
            ax.annotate(r["label"], (t, r["psnr_db"]), fontsize=7, xytext=(4, 2 - 9 * near),
                        textcoords="offset points")
        ax.margins(x=0.35, y=0.1)
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        noise = data["references"].get(ref, {}).get("noise", {}).get("estimated_psnr_vs_truth_db")
        if noise:
            ax.axhline(noise, color="k", lw=0.6, ls=":")
            ax.text(0.02, noise, " the reference's own noise", fontsize=7, va="bottom",
                    transform=ax.get_yaxis_transform())
        ax.set_xlabel("precomputation + one frame (s)")
        ax.set_ylabel("PSNR against the reference (dB)")
        ax.set_title(f"{data['scene']}: {ref} reference", fontsize=9)
        ax.grid(True, which="both", lw=0.3)
    _save(fig, path)


def volume(data, path):
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    keys = sorted({(r["key"], r["label"], r["family"]) for r in data["rows"]})
    for key, label, fam in keys:
        rows = sorted((r for r in data["rows"] if r["key"] == key), key=lambda r: r["n"])
        ns = [r["n"] for r in rows]
        c = COLOURS.get(fam, "k")
        if any(r["precompute_ms"] > 1 for r in rows):
            axes[0].plot(ns, [r["precompute_ms"] / 1e3 for r in rows], "o-", color=c, label=label, ms=3)
        axes[1].plot(ns, [r["frame_min_ms"] / 1e3 for r in rows], "o-", color=c, label=label, ms=3)
    ns = sorted({r["n"] for r in data["rows"]})
    for ax, what in zip(axes, ("precomputation", "camera-only frame")):
        ax.set_xscale("log", base=2)
        ax.set_xticks(ns)
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_yscale("log")
        ax.set_xlabel("volume edge N (N³ voxels)")
        ax.set_ylabel(what + " (s)")
        ax.grid(True, which="both", lw=0.3)
        ax.legend(fontsize=7)
    axes[0].set_title("built-in Shepp–Logan N³", fontsize=9)
    _save(fig, path)


def image(data, path):
    fig, ax = plt.subplots(figsize=(5, 3.6))
    for key, label, fam in sorted({(r["key"], r["label"], r["family"]) for r in data["rows"]}):
        rows = sorted((r for r in data["rows"] if r["key"] == key), key=lambda r: r["n"])
        ax.plot([r["n"] ** 2 / 1e6 for r in rows], [r["frame_min_ms"] / 1e3 for r in rows], "o-",
                color=COLOURS.get(fam, "k"), label=label, ms=3)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("image size (megapixels)")
    ax.set_ylabel("camera-only frame (s)")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=7)
    _save(fig, path)


def plot_all(results, folder):
    os.makedirs(folder, exist_ok=True)
    g = results["groups"]
    if "techniques" in g:
        error_time(g["techniques"], os.path.join(folder, "error_time.png"))
    if "volume" in g:
        volume(g["volume"], os.path.join(folder, "volume.png"))
    if "image" in g:
        image(g["image"], os.path.join(folder, "image.png"))
