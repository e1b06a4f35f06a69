//! Benchmark of the CPU DAO pass (Ropinski et al. 2008; TECHNIQUES.md §2; issue 8) on a real CT
//! of the paper's size: histogram generation, code-book training and assignment, peak memory,
//! and the modulation + expansion per τ change, beside the paper's figures (Visible Human
//! head 256×256×147, r = 16: 10.26 min of histograms, 61.6 min of training, 9408 MB).
//!
//! `cargo run --release -p lumivol-cpu --example dao_bench [VOLUME] [--radius R] [--bits B]
//! [--packed J] [--words M] [--threads N]`
//!
//! The volume: the argument, else `../shared/data/ct/CT_AVM.nii.gz` beside the workspace, else
//! the built-in Shepp–Logan phantom at 256³. τ: the `auto` preset, shifted across the value
//! range for 10 τ changes (the median time is reported). Prints a table and one JSON line.

use lumivol_core::illum::dao::DaoParams;
use lumivol_core::progress::{NoProgress, Progress};
use lumivol_core::tf::TfLut;
use lumivol_core::{phantom, presets, TransferFunction, Volume};
use lumivol_cpu::illum::dao::modulate::env_terms;
use lumivol_cpu::illum::dao::{cache_key, histograms, reference_histogram, DaoPrecomp, Packing};
use lumivol_io::memory::peak_rss_mib;
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

/// Records the seconds of every progress stage (histograms, code book, assignment).
#[derive(Default)]
struct StageTimes(Mutex<Vec<(String, Instant, f64)>>);
impl Progress for StageTimes {
    fn start(&self, label: &str, _total: u64) {
        if let Ok(mut v) = self.0.lock() {
            v.push((label.to_string(), Instant::now(), f64::NAN));
        }
    }
    fn finish(&self) {
        if let Ok(mut v) = self.0.lock() {
            if let Some(last) = v.last_mut() {
                last.2 = last.1.elapsed().as_secs_f64();
            }
        }
    }
}
impl StageTimes {
    fn get(&self, label: &str) -> f64 {
        self.0.lock().ok().and_then(|v| v.iter().find(|s| s.0 == label).map(|s| s.2)).unwrap_or(f64::NAN)
    }
}

fn load(arg: Option<PathBuf>) -> Result<Volume, Box<dyn std::error::Error>> {
    let default = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ct/CT_AVM.nii.gz");
    match arg {
        Some(p) => Ok(lumivol_io::load(&p, &Default::default())?),
        None if default.exists() => Ok(lumivol_io::load(&default, &Default::default())?),
        None => Ok(phantom::shepp_logan(256)?),
    }
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s.get(s.len() / 2).copied().unwrap_or(f64::NAN)
}

fn secs(t: Instant) -> f64 {
    t.elapsed().as_secs_f64()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let mut input = None;
    let mut params = DaoParams::default();
    while let Some(a) = args.next() {
        let mut num = || -> Result<f64, Box<dyn std::error::Error>> {
            Ok(args.next().ok_or(format!("{a} needs a number"))?.parse::<f64>()?)
        };
        match a.as_str() {
            "--threads" => rayon::ThreadPoolBuilder::new().num_threads(num()? as usize).build_global()?,
            "--radius" => params.radius = num()?,
            "--bits" => params.bits = num()? as u32,
            "--packed" => params.packed_bins = num()? as usize,
            "--words" => params.code_words = num()? as usize,
            _ => input = Some(PathBuf::from(a)),
        }
    }
    params.validate()?;
    let t = Instant::now();
    let vol = load(input)?;
    let load_s = secs(t);
    let d = vol.dims();
    let rss_loaded = peak_rss_mib();

    // The preprocessing, stage by stage (what `precompute` does).
    let t = Instant::now();
    let key = cache_key(&vol, &params)?;
    let checksum_s = secs(t);
    let t = Instant::now();
    let packing = Packing::new(&vol, &params)?;
    let packing_s = secs(t);
    // The direct alternative: the loop over the sphere per voxel (what the paper streamed),
    // timed on 2000 voxels and extrapolated to all of them on every thread.
    let t = Instant::now();
    let probes = 2000;
    for k in 0..probes {
        let p = [(k * 37 + 3) % d[0], (k * 53 + 5) % d[1], (k * 71 + 7) % d[2]];
        std::hint::black_box(reference_histogram(&vol, p, &params)?);
    }
    let direct_s = secs(t) / probes as f64 * vol.voxel_count() as f64 / rayon::current_num_threads() as f64;
    let t = Instant::now();
    let hist = histograms(&vol, &params, &packing, &NoProgress)?;
    let hist_s = secs(t);
    let rss_hist = peak_rss_mib();
    let t = Instant::now();
    let stages = StageTimes::default();
    let pre = DaoPrecomp::from_histograms(&vol, &params, key, packing, &hist, &stages)?;
    let vq_s = secs(t);
    let (train_s, assign_s) = (stages.get("DAO code book"), stages.get("DAO assignment"));
    let rss_vq = peak_rss_mib();
    let qerr = pre.quantisation_error(&hist);

    // τ changes: the auto preset shifted across the range.
    let base = presets::auto(&vol.histogram(256));
    let r = vol.value_range();
    let luts: Vec<TfLut> = (0..10)
        .map(|k| {
            let shift = (k as f64 - 5.0) * 0.02 * (r.max - r.min);
            let tf = TransferFunction {
                opacity: base.opacity.iter().map(|p| [p[0] + shift, p[1]]).collect(),
                color: base.color.iter().map(|p| [p[0] + shift, p[1], p[2], p[3]]).collect(),
                ..base.clone()
            };
            TfLut::for_volume(&tf, &vol)
        })
        .collect::<Result<_, _>>()?;
    let (mut table_ms, mut fresh_ms, mut reuse_ms) = (vec![], vec![], vec![]);
    let mut out = pre.ambient_volume(&luts[0])?;
    for l in &luts {
        let t = Instant::now();
        let _ = pre.cluster_table(l)?;
        table_ms.push(secs(t) * 1e3);
        let t = Instant::now();
        let v = pre.ambient_volume(l)?;
        fresh_ms.push(secs(t) * 1e3);
        drop(v);
        let t = Instant::now();
        pre.ambient_volume_into(l, &mut out)?;
        reuse_ms.push(secs(t) * 1e3);
    }
    // The clustering's error in O_env and E_env against every voxel's own histogram, τ = auto.
    let terms = pre.bin_terms(&luts[5])?;
    let table = pre.cluster_table(&luts[5])?;
    let (mut e_o, mut e_e, mut max_o) = (0.0f64, 0.0f64, 0.0f64);
    for (i, &id) in pre.ids().iter().enumerate() {
        let exact = env_terms(&terms, &hist.fractions(i));
        let c = table[id as usize];
        let d = (exact[3] - c[3]).abs() as f64;
        e_o += d;
        max_o = max_o.max(d);
        e_e += (0..3).map(|k| (exact[k] - c[k]).abs() as f64).sum::<f64>() / 3.0;
    }
    let v = pre.ids().len() as f64;
    drop(hist);

    // The cache file.
    let path = std::env::temp_dir().join(format!("dao_bench_{}.dao", std::process::id()));
    let t = Instant::now();
    pre.save(&path)?;
    let save_s = secs(t);
    let t = Instant::now();
    let back = DaoPrecomp::load(&path, &key)?.ok_or("cache miss on the key just written")?;
    let load_cache_s = secs(t);
    let bytes = std::fs::metadata(&path)?.len();
    std::fs::remove_file(&path)?;
    assert_eq!(back.ids(), pre.ids());

    let threads = rayon::current_num_threads();
    let table_med = median(&table_ms);
    let fresh_med = median(&fresh_ms);
    let reuse_med = median(&reuse_ms);
    println!(
        "DAO on {:?}, {}×{}×{}, r = {}, b = {}, j = {} (packed), m = {} ({} clusters), {} threads",
        vol.name,
        d[0],
        d[1],
        d[2],
        params.radius,
        params.bits,
        pre.packed_bins(),
        params.code_words,
        pre.clusters(),
        threads
    );
    println!("| | lumivol (this run) | Ropinski et al. 2008 (Visible Human 256×256×147, r = 16) |");
    println!("|---|---|---|");
    println!("| local histograms | {hist_s:.2} s (+ packing {packing_s:.2} s, checksum {checksum_s:.2} s) | 10.26 min |");
    println!("| (direct loop over the sphere, extrapolated from 2000 voxels) | {direct_s:.0} s | — |");
    println!("| code-book training + assignment | {vq_s:.2} s ({train_s:.2} + {assign_s:.2}) | 61.6 min |");
    println!("| preprocessing in all | {:.2} s | 71.9 min |", hist_s + packing_s + checksum_s + vq_s);
    println!(
        "| peak memory | {:.0} MiB (volume loaded {rss_loaded:.0}, after histograms {rss_hist:.0}) | 9408 MB of histograms |",
        rss_vq
    );
    println!("| code book | {:.2} MB | 0.5 MB |", pre.code_book().len() as f64 * 4.0 / 1e6);
    println!("| τ change: cluster table | {table_med:.3} ms | — |");
    println!("| τ change: table + expansion to voxels (new volume) | {fresh_med:.1} ms | — |");
    println!("| τ change: table + expansion (reused volume) | {reuse_med:.1} ms | — |");
    println!(
        "| cache file | {:.1} MB, save {:.2} s, load {:.2} s | — |",
        bytes as f64 / 1e6,
        save_s,
        load_cache_s
    );
    println!(
        "| clustering error | mean sq. {qerr:.2e}; O_env mean {:.2e} max {max_o:.2e}; E_env mean {:.2e} | — |",
        e_o / v,
        e_e / v
    );
    println!(
        "{{\"input\":{:?},\"dims\":[{},{},{}],\"threads\":{threads},\"radius\":{},\"bits\":{},\"packed\":{},\"words\":{},\
         \"clusters\":{},\"load_s\":{load_s:.2},\"checksum_s\":{checksum_s:.3},\"packing_s\":{packing_s:.3},\
         \"histograms_s\":{hist_s:.2},\"direct_extrapolated_s\":{direct_s:.0},\"vq_s\":{vq_s:.2},\"train_s\":{train_s:.2},\"assign_s\":{assign_s:.2},\"peak_rss_mib\":{rss_vq:.0},\"table_ms\":{table_med:.3},\
         \"tau_change_ms\":{fresh_med:.1},\"tau_change_reuse_ms\":{reuse_med:.1},\"qerr\":{qerr:.3e},\
         \"o_env_mean_err\":{:.3e},\"o_env_max_err\":{max_o:.3e},\"e_env_mean_err\":{:.3e},\"cache_mb\":{:.1}}}",
        vol.name,
        d[0],
        d[1],
        d[2],
        params.radius,
        params.bits,
        pre.packed_bins(),
        params.code_words,
        pre.clusters(),
        e_o / v,
        e_e / v,
        bytes as f64 / 1e6
    );
    Ok(())
}
