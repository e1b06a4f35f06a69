//! Benchmark of the GPU global light propagation pass (Hernell et al. 2008; TECHNIQUES.md §5;
//! issue 5): the seed's table, the light-volume computation time for segment lengths 4, 8, 16,
//! 32 and light volumes of 32³ … 256³, on whatever adapter wgpu finds, beside the CPU pass
//! (`lumivol_cpu::illum::glp::compute_with_grid`) in the same run and Hernell's milliseconds
//! (their 2008 GPU, a 512³ volume reduced 8.9:1 in a multiresolution representation: a point of
//! reference, not the same work).
//!
//! ```sh
//! cargo run --release -p lumivol-gpu --example gpu_glp_bench -- [VOLUME] [--tf FILE] [--sizes 32,64,128] [--no-cpu] [--upsample F]
//! ```
//!
//! The volume: the argument, else `../shared/data/ct/bonsai.nii.gz` beside the workspace when it
//! is there, else the built-in Shepp–Logan phantom at 256³; `--upsample F` resamples it to F
//! times its voxels per axis (`lumivol_core::resample`: the seed's 512³ from bonsai with F = 2). τ: `--tf FILE`, else
//! `bench/tf/bonsai.json` for the bonsai, else the `auto` preset. One white directional light
//! toward (0.5, −0.3, 0.8), `M = L` (one sample per voxel), as `glp_bench`. Per case: the setup
//! (device, upload, pipelines; once per pass), the light volume's computation (dispatches,
//! waits and the readback; median of 3 runs up to 64³, one run above), the CPU pass's time and
//! the largest GPU−CPU difference. One JSON line per case, then a table.

use lumivol_core::grid::BrickGrid;
use lumivol_core::illum::glp::{GlpLight, GlpParams};
use lumivol_core::illum::Resolution;
use lumivol_core::progress::NoProgress;
use lumivol_core::tf::TfLut;
use lumivol_core::{phantom, presets, TransferFunction, Volume};
use lumivol_cpu::illum::glp as cpu_glp;
use lumivol_gpu::illum::glp::GpuGlpPass;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

type Error = Box<dyn std::error::Error>;

/// Hernell et al. 2008 (the EG 2009 tutorial's table), ms: rows L = 4, 8, 16, 32; columns
/// 32³, 64³, 128³, 256³.
const HERNELL_MS: [[u32; 4]; 4] =
    [[261, 267, 439, 1428], [284, 297, 373, 552], [331, 339, 380, 641], [436, 439, 463, 862]];
const SEGMENTS: [usize; 4] = [4, 8, 16, 32];
const SIZES: [usize; 4] = [32, 64, 128, 256];

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn load(arg: Option<PathBuf>) -> Result<Volume, Error> {
    let default = workspace().join("../shared/data/ct/bonsai.nii.gz");
    match arg {
        Some(p) => Ok(lumivol_io::load(&p, &Default::default())?),
        None if default.exists() => Ok(lumivol_io::load(&default, &Default::default())?),
        None => Ok(phantom::shepp_logan(256)?),
    }
}

fn transfer_function(arg: Option<PathBuf>, vol: &Volume) -> Result<TransferFunction, Error> {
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

fn params(segment: usize, size: usize) -> GlpParams {
    GlpParams {
        lights: vec![GlpLight::directional([0.5, -0.3, 0.8])],
        segment_length: segment as f64,
        samples: segment,
        resolution: Resolution::Full,
        light_dims: Some([size; 3]),
        scattering: None,
    }
}

fn ms(s: Instant) -> f64 {
    s.elapsed().as_secs_f64() * 1e3
}

fn main() -> Result<(), Error> {
    let mut args = std::env::args().skip(1);
    let (mut input, mut tf_path, mut sizes, mut with_cpu) = (None, None, SIZES.to_vec(), true);
    let mut upsample = 1usize;
    while let Some(a) = args.next() {
        match a.as_str() {
            "--tf" => tf_path = Some(PathBuf::from(args.next().ok_or("--tf needs a file")?)),
            "--sizes" => {
                let s = args.next().ok_or("--sizes needs a list")?;
                sizes = s.split(',').map(|x| x.parse()).collect::<Result<_, _>>()?;
            }
            "--no-cpu" => with_cpu = false,
            "--upsample" => upsample = args.next().ok_or("--upsample needs a factor")?.parse()?,
            _ => input = Some(PathBuf::from(a)),
        }
    }
    let vol = Arc::new(lumivol_core::resample::upsampled(load(input)?, upsample)?);
    let tf = transfer_function(tf_path, &vol)?;
    let lut = TfLut::for_volume(&tf, &vol)?;
    let grid = BrickGrid::new(&vol);
    let d = vol.dims();
    let mut rows = vec![vec![String::new(); sizes.len()]; SEGMENTS.len()];
    let mut adapter = String::new();
    for (col, &size) in sizes.iter().enumerate() {
        for (row, &len) in SEGMENTS.iter().enumerate() {
            let p = params(len, size);
            let s = Instant::now();
            let pass = GpuGlpPass::new(vol.clone(), &lut, p.clone())?;
            let setup_ms = ms(s);
            adapter = pass.adapter_info();
            let reps = if size <= 64 { 3 } else { 1 };
            let (mut t, mut last) = (vec![], None);
            for _ in 0..reps {
                let s = Instant::now();
                last = Some(pass.compute(&NoProgress)?);
                t.push(ms(s));
            }
            let gpu_ms = median(&mut t);
            let (cpu_ms, max_diff) = match (with_cpu, &last) {
                (true, Some(g)) => {
                    let s = Instant::now();
                    let c = cpu_glp::compute_with_grid(&vol, &grid, &lut, &p, &NoProgress)?;
                    let cpu_ms = ms(s);
                    let max = g.data.iter().zip(&c.data).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
                    (Some(cpu_ms), Some(max))
                }
                _ => (None, None),
            };
            let line = serde_json::json!({
                "volume": vol.name, "dims": d, "tf": tf.name, "adapter": adapter,
                "segment": len, "samples": len, "light_grid": size,
                "setup_ms": setup_ms, "gpu_ms": gpu_ms, "runs": reps, "cpu_ms": cpu_ms,
                "max_gpu_cpu_diff": max_diff,
                "hernell_ms": SIZES.iter().position(|&s| s == size).map(|c| HERNELL_MS[row][c]),
            });
            println!("{line}");
            let cpu = cpu_ms.map_or(String::new(), |c| format!(" / {c:.0}"));
            let theirs = SIZES
                .iter()
                .position(|&s| s == size)
                .map_or(String::new(), |c| format!(" ({})", HERNELL_MS[row][c]));
            rows[row][col] = format!("{gpu_ms:.0}{cpu}{theirs}");
        }
    }
    println!(
        "\nGLP light volume on {adapter}, {} {}x{}x{}, τ {:?}, M = L, one directional light; ms GPU{} (Hernell 2008)\n",
        vol.name,
        d[0],
        d[1],
        d[2],
        tf.name,
        if with_cpu { " / CPU" } else { "" }
    );
    let header: Vec<String> = sizes.iter().map(|s| format!("{s}³")).collect();
    println!("| segment length (voxels) | {} |", header.join(" | "));
    println!("|---|{}", "---|".repeat(sizes.len()));
    for (row, &len) in SEGMENTS.iter().enumerate() {
        println!("| {len} | {} |", rows[row].join(" | "));
    }
    Ok(())
}
