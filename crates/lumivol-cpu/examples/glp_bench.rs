//! Benchmark of the CPU global light propagation pass (Hernell et al. 2008; TECHNIQUES.md §5;
//! issue 5): the seed's table on our machine, the light-volume computation time for segment
//! lengths 4, 8, 16, 32 and light volumes of 32³, 64³, 128³, 256³, beside Hernell's
//! milliseconds (on their 2008 GPU, for a 512³ volume in a multiresolution representation
//! reduced 8.9:1, at a 1024² viewport: not the same work, a point of reference), and the error of each segment length against the full-resolution
//! shadow-ray reference (`glp::reference`) on a 64³ light grid.
//!
//! `cargo run --release -p lumivol-cpu --example glp_bench [VOLUME] [--tf FILE] [--threads N]
//! [--sizes 32,64,128,256] [--samples-per-voxel S] [--upsample F] [--light-change [--gather]]`
//!
//! `--upsample F` resamples the volume trilinearly to F times its voxels per axis (the same box,
//! the same voxel type; `lumivol_core::resample`): the seed's 512³ case from bonsai 256³ with F = 2 (no 512³ CT is in ../shared/data).
//!
//! `--light-change` measures instead what a light change costs (issue 5): the light volume at
//! the default half-resolution grid with L = 16, M = 16, the light toward (1, −1, 1), first
//! without and then with first-order scattering (R_Ω = 8, K = 16, the CLI's
//! `--glp-scatter-radius 8`) by rows with M_s = 16, 8 and 4 (one sample per light voxel, the
//! CLI's default), median of 3 runs; with `--gather`, also the per-voxel gather with M_s = 16
//! (`glp::scattering_reference`, one run) and the rows' errors against it.
//!
//! The volume: the argument, else `../shared/data/ct/bonsai.nii.gz` beside the workspace when it
//! is there, else the built-in Shepp–Logan phantom at 256³. τ: `--tf FILE`, else
//! `bench/tf/bonsai.json` (the benchmark scene), else the `auto` preset. One white directional
//! light toward (0.5, −0.3, 0.8); `M = S·L` samples per segment (S = 1 by default: one sample
//! per voxel). Times are the median of 3 runs for light grids up to 64³, one run above.

use lumivol_core::grid::BrickGrid;
use lumivol_core::illum::glp::{GlpLight, GlpParams, GlpScattering};
use lumivol_core::illum::Resolution;
use lumivol_core::progress::NoProgress;
use lumivol_core::tf::TfLut;
use lumivol_core::{phantom, presets, TransferFunction, Volume};
use lumivol_cpu::illum::glp;
use lumivol_io::memory::peak_rss_mib;
use std::path::PathBuf;
use std::time::Instant;

/// Hernell et al. 2008 (the EG 2009 tutorial's table), ms: rows L = 4, 8, 16, 32; columns
/// 32³, 64³, 128³, 256³.
const HERNELL_MS: [[u32; 4]; 4] =
    [[261, 267, 439, 1428], [284, 297, 373, 552], [331, 339, 380, 641], [436, 439, 463, 862]];
const SEGMENTS: [usize; 4] = [4, 8, 16, 32];
const SIZES: [usize; 4] = [32, 64, 128, 256];

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn load(arg: Option<PathBuf>) -> Result<Volume, Box<dyn std::error::Error>> {
    let default = workspace().join("../shared/data/ct/bonsai.nii.gz");
    match arg {
        Some(p) => Ok(lumivol_io::load(&p, &Default::default())?),
        None if default.exists() => Ok(lumivol_io::load(&default, &Default::default())?),
        None => Ok(phantom::shepp_logan(256)?),
    }
}

fn transfer_function(
    arg: Option<PathBuf>,
    vol: &Volume,
) -> Result<TransferFunction, Box<dyn std::error::Error>> {
    let default = workspace().join("bench/tf/bonsai.json");
    let path = arg.or_else(|| (vol.name.contains("bonsai") && default.exists()).then_some(default));
    match path {
        Some(p) => Ok(TransferFunction::from_any_json(&std::fs::read_to_string(p)?)?),
        None => Ok(presets::auto(&vol.histogram(256))),
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

fn params(segment: usize, samples_per_voxel: usize, size: usize) -> GlpParams {
    GlpParams {
        lights: vec![GlpLight::directional([0.5, -0.3, 0.8])],
        segment_length: segment as f64,
        samples: samples_per_voxel * segment,
        resolution: Resolution::Full,
        light_dims: Some([size; 3]),
        scattering: None,
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (mut input, mut tf_path, mut sizes, mut spv) = (None, None, SIZES.to_vec(), 1usize);
    let (mut light_change, mut gather, mut upsample) = (false, false, 1usize);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--threads" => {
                let n: usize = args.next().ok_or("--threads needs a number")?.parse()?;
                rayon::ThreadPoolBuilder::new().num_threads(n).build_global()?;
            }
            "--tf" => tf_path = Some(PathBuf::from(args.next().ok_or("--tf needs a file")?)),
            "--sizes" => {
                let s = args.next().ok_or("--sizes needs a list")?;
                sizes = s.split(',').map(|x| x.parse()).collect::<Result<_, _>>()?;
            }
            "--samples-per-voxel" => {
                spv = args.next().ok_or("--samples-per-voxel needs a number")?.parse()?
            }
            "--light-change" => light_change = true,
            "--upsample" => upsample = args.next().ok_or("--upsample needs a factor")?.parse()?,
            "--gather" => gather = true,
            _ => input = Some(PathBuf::from(a)),
        }
    }
    let vol = lumivol_core::resample::upsampled(load(input)?, upsample)?;
    let tf = transfer_function(tf_path, &vol)?;
    let lut = TfLut::for_volume(&tf, &vol)?;
    let d = vol.dims();
    println!(
        "GLP light-volume computation, {} {}x{}x{}, τ {:?}, {} threads, M = {spv}·L, one directional light; \
         ms (Hernell 2008 on the GPU in parentheses)\n",
        vol.name,
        d[0],
        d[1],
        d[2],
        tf.name,
        rayon::current_num_threads()
    );
    let s = Instant::now();
    let grid = BrickGrid::new(&vol);
    println!(
        "Brick grid (built once per volume, `glp::compute_with_grid`; `glp::compute` builds it each call): {:.0} ms\n",
        s.elapsed().as_secs_f64() * 1e3
    );
    if light_change {
        return light_change_bench(&vol, &grid, &lut, gather);
    }
    let header: Vec<String> = sizes.iter().map(|s| format!("{s}³")).collect();
    println!("| segment length (voxels) | {} |", header.join(" | "));
    println!("|---|{}", "---|".repeat(sizes.len()));
    for (row, &len) in SEGMENTS.iter().enumerate() {
        let mut cells = vec![];
        for &size in &sizes {
            let p = params(len, spv, size);
            let reps = if size <= 64 { 3 } else { 1 };
            let mut t = vec![];
            for _ in 0..reps {
                let s = Instant::now();
                let v = glp::compute_with_grid(&vol, &grid, &lut, &p, &NoProgress)?;
                t.push(s.elapsed().as_secs_f64() * 1e3);
                std::hint::black_box(v);
            }
            let col = SIZES.iter().position(|&s| s == size);
            let theirs = col.map_or(String::new(), |c| format!(" ({})", HERNELL_MS[row][c]));
            cells.push(format!("{:.0}{theirs}", median(&mut t)));
        }
        println!("| {len} | {} |", cells.join(" | "));
    }

    // The error against the full-resolution shadow rays, on a 64³ light grid.
    let size = 64;
    let s = Instant::now();
    let r = glp::reference(&vol, &lut, &params(4, spv, size))?;
    let ref_ms = s.elapsed().as_secs_f64() * 1e3;
    let mean_light = r.data.iter().map(|&x| x as f64).sum::<f64>() / r.data.len() as f64;
    println!(
        "\nError against the reference (per-voxel shadow rays, step {} voxel, {size}³ light grid, {ref_ms:.0} ms; \
         mean light {mean_light:.3} of I_0 = 1):\n",
        glp::REFERENCE_STEP
    );
    println!("| segment length (voxels) | mean abs error | 99th percentile | largest |");
    println!("|---|---|---|---|");
    for &len in &SEGMENTS {
        let v = glp::compute(&vol, &lut, &params(len, spv, size), &NoProgress)?;
        let mut e: Vec<f32> = v.data.iter().zip(&r.data).map(|(a, b)| (a - b).abs()).collect();
        let mean = e.iter().map(|&x| x as f64).sum::<f64>() / e.len() as f64;
        e.sort_by(f32::total_cmp);
        let p99 = e[((e.len() - 1) as f64 * 0.99) as usize];
        println!("| {len} | {mean:.4} | {p99:.4} | {:.4} |", e[e.len() - 1]);
    }
    println!("\npeak RSS {:.0} MiB", peak_rss_mib());
    Ok(())
}

/// The cost of a light change (see the module docs): direct light alone, with scattering by
/// rows, and (with `gather`) by the per-voxel gather, with the rows' error against it.
fn light_change_bench(
    vol: &Volume,
    grid: &BrickGrid,
    lut: &TfLut,
    gather: bool,
) -> Result<(), Box<dyn std::error::Error>> {
    let direct = GlpParams { lights: vec![GlpLight::directional([1.0, -1.0, 1.0])], ..Default::default() };
    let scattering = GlpScattering { radius: 8.0, ..Default::default() };
    let with = GlpParams { scattering: Some(scattering), ..direct.clone() };
    let g = direct.grid_dims(vol.dims())?;
    println!(
        "Light change: light grid {}x{}x{}, L = 16, M = 16, scattering {scattering:?}\n",
        g[0], g[1], g[2]
    );
    let time =
        |p: &GlpParams| -> Result<(f64, lumivol_core::illum::IllumVolume), Box<dyn std::error::Error>> {
            let mut t = vec![];
            let mut last = None;
            for _ in 0..3 {
                let s = Instant::now();
                last = Some(glp::compute_with_grid(vol, grid, lut, p, &NoProgress)?);
                t.push(s.elapsed().as_secs_f64() * 1e3);
            }
            Ok((median(&mut t), last.ok_or("no run")?))
        };
    let (direct_ms, direct_light) = time(&direct)?;
    println!("| step | ms |");
    println!("|---|---|");
    println!("| direct light (shadows) | {direct_ms:.0} |");
    // M_s = 16, half way, and one sample per light voxel (the CLI's default, M_s = 4 here).
    let mut runs = vec![];
    for m in [16usize, 8, 4] {
        let p = GlpParams { scattering: Some(GlpScattering { samples: m, ..scattering }), ..direct.clone() };
        let (ms, v) = time(&p)?;
        println!("| direct + scattering by rows, M_s = {m} | {ms:.0} |");
        runs.push((m, v));
    }
    if gather {
        let s = Instant::now();
        let gathered = glp::scattering_reference(vol, lut, &with, &direct_light)?;
        let gather_ms = s.elapsed().as_secs_f64() * 1e3;
        println!(
            "| scattering by the per-voxel gather alone, M_s = 16 (`scattering_reference`, 1 run) | {gather_ms:.0} |"
        );
        let mean_is = gathered.data.iter().zip(&direct_light.data).map(|(a, b)| (a - b) as f64).sum::<f64>()
            / gathered.data.len() as f64;
        println!("\nAgainst the per-voxel gather with M_s = 16 (mean I_s {mean_is:.3}):\n");
        println!("| scattering | mean abs error | 99th percentile | largest |");
        println!("|---|---|---|---|");
        for (m, v) in &runs {
            let mut e: Vec<f32> = v.data.iter().zip(&gathered.data).map(|(a, b)| (a - b).abs()).collect();
            let mean = e.iter().map(|&x| x as f64).sum::<f64>() / e.len() as f64;
            e.sort_by(f32::total_cmp);
            let p99 = e[((e.len() - 1) as f64 * 0.99) as usize];
            println!("| rows, M_s = {m} | {mean:.5} | {p99:.5} | {:.5} |", e[e.len() - 1]);
        }
    }
    println!("\npeak RSS {:.0} MiB", peak_rss_mib());
    Ok(())
}
