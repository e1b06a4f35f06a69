//! Benchmark of the GPU LAO pass (Hernell et al. 2007; TECHNIQUES.md §3; issue 4): the time to
//! add one direction to the LAO volume (R_Ω = 16, M = 16, K = 16) at full and half resolution,
//! for the volume at its own size and halved (256³ and 128³ for bonsai), beside the CPU pass
//! (`lumivol_cpu::illum::lao::LaoPass`, the line sweep) and the CPU's per-voxel formula
//! (`reference_direction`, the same computation as the shader) in the same run. Hernell et al.
//! report 51 ms per direction on a GeForce 8800 Ultra.
//!
//! ```sh
//! cargo run --release -p lumivol-gpu --example gpu_lao_bench -- [VOLUME] [--tf FILE] [--directions N] [--no-formula]
//! ```
//!
//! The volume: the argument, else `../shared/data/ct/bonsai.nii.gz` beside the workspace when it
//! is there, else the built-in Shepp–Logan phantom at 256³; the halved volume averages 2×2×2
//! blocks. τ: `--tf FILE` (lumivol or ParaView JSON), else the `auto` preset. Each pass adds its
//! first `N` directions (default 4) one at a time, as the viewer refines; the figures are each
//! direction's wall time (GPU: dispatch and wait, no readback) and their median, plus the setup
//! (device, upload, pipeline) and one readback. The GPU pass is also timed with its empty-space
//! skipping off, interleaved direction by direction with the other. Prints one JSON line per case, then a table.

use lumivol_core::illum::lao::{directions, LaoParams};
use lumivol_core::illum::Resolution;
use lumivol_core::progress::NoProgress;
use lumivol_core::tf::TfLut;
use lumivol_core::{phantom, presets, TransferFunction, Volume, Voxel, VoxelData};
use lumivol_cpu::illum::lao::{reference_direction, LaoPass};
use lumivol_gpu::illum::lao::GpuLaoPass;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

type Error = Box<dyn std::error::Error>;

fn load(arg: Option<PathBuf>) -> Result<Volume, Error> {
    let default = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ct/bonsai.nii.gz");
    match arg {
        Some(p) => Ok(lumivol_io::load(&p, &Default::default())?),
        None if default.exists() => Ok(lumivol_io::load(&default, &Default::default())?),
        None => Ok(phantom::shepp_logan(256)?),
    }
}

/// The volume at half its size along each axis: the mean of each 2×2×2 block of raw values,
/// rounded back to u8 for u8 data (f32 otherwise), spacing doubled.
fn halved(v: &Volume) -> Result<Volume, Error> {
    let n = v.dims();
    let m = n.map(|d| (d / 2).max(2));
    let mut out = Vec::with_capacity(m.iter().product());
    lumivol_core::with_voxels!(v.data(), d => {
        let raw = |x: usize, y: usize, z: usize| {
            d[v.index(x.min(n[0] - 1), y.min(n[1] - 1), z.min(n[2] - 1))].to_f32()
        };
        for z in 0..m[2] {
            for y in 0..m[1] {
                for x in 0..m[0] {
                    let s: f32 = (0..8).map(|i| raw(2 * x + (i & 1), 2 * y + ((i >> 1) & 1), 2 * z + (i >> 2))).sum();
                    out.push(s / 8.0);
                }
            }
        }
    });
    let data = match v.data() {
        VoxelData::U8(_) => VoxelData::U8(out.iter().map(|&x| x.round() as u8).collect()),
        _ => VoxelData::F32(out.into()),
    };
    let geometry = lumivol_core::Geometry { spacing: v.geometry.spacing * 2.0, ..v.geometry };
    Ok(Volume::new(m, data, geometry)?.with_rescale(v.rescale)?)
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s.get(s.len() / 2).copied().unwrap_or(f64::NAN)
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}

/// One row of the table.
struct Row {
    name: String,
    gpu_median: f64,
    plain_median: f64,
    cpu_median: f64,
    formula: Option<f64>,
}

fn bench(
    vol: &Arc<Volume>,
    tf: &TransferFunction,
    res: Resolution,
    n: usize,
    formula: bool,
) -> Result<Row, Error> {
    let lut = TfLut::for_volume(tf, vol)?;
    let params = LaoParams { resolution: res, ..LaoParams::default() };
    let t = Instant::now();
    let mut gpu = GpuLaoPass::new(vol.clone(), &lut, params)?;
    let setup_ms = ms(t);
    // The same pass without empty-space skipping, its directions interleaved with the other's
    // so that both see the same machine load.
    let mut plain = GpuLaoPass::new(vol.clone(), &lut, params)?;
    plain.set_empty_space_skipping(false)?;
    let (mut gpu_ms, mut plain_ms) = (vec![], vec![]);
    for _ in 0..n {
        let t = Instant::now();
        gpu.add_directions(1, &NoProgress)?;
        gpu_ms.push(ms(t));
        let t = Instant::now();
        plain.add_directions(1, &NoProgress)?;
        plain_ms.push(ms(t));
    }
    let t = Instant::now();
    let lao = gpu.volume()?;
    let readback_ms = ms(t);
    let mut cpu = LaoPass::new(vol.clone(), &lut, params)?;
    let mut cpu_ms = vec![];
    for _ in 0..n {
        let t = Instant::now();
        cpu.add_directions(1, &NoProgress)?;
        cpu_ms.push(ms(t));
    }
    let formula_ms = if formula {
        let t = Instant::now();
        reference_direction(vol, &lut, &params, directions(1)[0].0)?;
        Some(ms(t))
    } else {
        None
    };
    let d = vol.dims();
    let g = gpu.dims();
    let list = |v: &[f64]| v.iter().map(|t| format!("{t:.1}")).collect::<Vec<_>>().join(",");
    let name = format!("{}x{}x{} {}", d[0], d[1], d[2], res.name());
    println!(
        "{{\"case\":\"{name}\",\"adapter\":{:?},\"lao_dims\":[{},{},{}],\"gpu_setup_ms\":{setup_ms:.1},\
         \"gpu_direction_ms\":[{}],\"gpu_direction_median_ms\":{:.1},\"gpu_inert_fraction\":{:.3},\
         \"gpu_no_skip_direction_ms\":[{}],\"gpu_readback_ms\":{readback_ms:.1},\
         \"gpu_pass_mib\":{:.1},\"cpu_direction_ms\":[{}],\"cpu_direction_median_ms\":{:.1},\
         \"cpu_formula_direction_ms\":{},\"lao_volume_mib\":{:.1}}}",
        gpu.adapter_info(),
        g[0],
        g[1],
        g[2],
        list(&gpu_ms),
        median(&gpu_ms),
        gpu.inert_fraction(),
        list(&plain_ms),
        gpu.byte_size() as f64 / 1048576.0,
        list(&cpu_ms),
        median(&cpu_ms),
        formula_ms.map_or("null".into(), |t| format!("{t:.1}")),
        lao.byte_size() as f64 / 1048576.0,
    );
    Ok(Row {
        name,
        gpu_median: median(&gpu_ms),
        plain_median: median(&plain_ms),
        cpu_median: median(&cpu_ms),
        formula: formula_ms,
    })
}

fn main() -> Result<(), Error> {
    let mut args = std::env::args().skip(1);
    let (mut input, mut tf_path, mut n, mut formula) = (None, None, 4usize, true);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--tf" => tf_path = Some(args.next().ok_or("--tf needs a file")?),
            "--directions" => n = args.next().ok_or("--directions needs a number")?.parse()?,
            "--no-formula" => formula = false,
            _ => input = Some(PathBuf::from(a)),
        }
    }
    let vol = Arc::new(load(input)?);
    let tf = match tf_path {
        Some(p) => TransferFunction::from_any_json(&std::fs::read_to_string(p)?)?,
        None => presets::auto(&vol.histogram(256)),
    };
    let small = Arc::new(halved(&vol)?);
    let mut rows = vec![];
    for v in [&small, &vol] {
        for res in [Resolution::Full, Resolution::Half] {
            rows.push(bench(v, &tf, res, n, formula)?);
        }
    }
    println!(
        "\n| volume, LAO resolution | GPU pass, ms/direction | GPU, no skipping | CPU pass (sweep) | CPU per-voxel formula |"
    );
    println!("|---|---|---|---|---|");
    for r in rows {
        let f = r.formula.map_or("–".into(), |t| format!("{t:.0}"));
        println!("| {} | {:.0} | {:.0} | {:.0} | {f} |", r.name, r.gpu_median, r.plain_median, r.cpu_median);
    }
    Ok(())
}
