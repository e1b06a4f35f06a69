//! Benchmark of LAO on the multiresolution volume (issue 17): the full-resolution sweep pass
//! and the block pass side by side on the 128³ ao-scene (B = 16, interblock interpolation) at
//! 4:1, 8:1 and 16:1, with the block LAO's error against the full-resolution LAO (the block
//! values reconstructed at every voxel), over all voxels and where τ makes the data visible.
//!
//! `cargo run --release -p lumivol-cpu --example lao_blocks_bench [--size N] [--threads N] [--uniform]`
//!
//! `--uniform` also times [`March::Uniform`] (every sample in every block).

use lumivol_core::illum::lao::LaoParams;
use lumivol_core::illum::Resolution;
use lumivol_core::multires::{select, Atlas, BlockSize, Interblock, LodBudget};
use lumivol_core::progress::NoProgress;
use lumivol_core::tf::TfLut;
use lumivol_core::{phantom, presets, VoxelData};
use lumivol_cpu::illum::lao;
use lumivol_cpu::multires::{self, lao_blocks_with, March, MultiresSampler};
use std::sync::Arc;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (mut size, mut uniform) = (128usize, false);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--threads" => {
                let n: usize = args.next().ok_or("--threads needs a number")?.parse()?;
                rayon::ThreadPoolBuilder::new().num_threads(n).build_global()?;
            }
            "--size" => size = args.next().ok_or("--size needs a number")?.parse()?,
            "--uniform" => uniform = true,
            _ => return Err(format!("unknown argument {a}").into()),
        }
    }
    let name = "ao-scene";
    phantom::Builtin::parse(name).ok_or("no ao-scene phantom")?;
    let vol = Arc::new(phantom::ao_scene(size)?);
    let tf = presets::preset(name, &vol.histogram(256)).ok_or("no ao-scene preset")?;
    let lut = TfLut::for_volume(&tf, &vol)?;
    let p = LaoParams { resolution: Resolution::Full, ..LaoParams::default() };
    println!(
        "{name} {size}³, K = {}, M = {}, R = {}, {} threads",
        p.directions,
        p.samples,
        p.radius,
        rayon::current_num_threads()
    );
    let t0 = Instant::now();
    let full = lao::compute(vol.clone(), &lut, &p, &NoProgress)?;
    let t_full = t0.elapsed().as_secs_f64();
    println!("full-resolution sweep pass: {t_full:.3} s");
    let mr = multires::build(vol.clone(), BlockSize::B16, &NoProgress)?;
    let visible: Vec<bool> = match vol.data() {
        VoxelData::U8(d) => d.iter().map(|&v| lut.rgba[lut.index(v as f32)][3] > 0.0).collect(),
        _ => return Err("ao_scene is u8".into()),
    };
    let d = vol.dims();
    let marches: &[March] = if uniform { &[March::Adaptive, March::Uniform] } else { &[March::Adaptive] };
    for ratio in [4.0, 8.0, 16.0] {
        let sel = select(&mr, &lut, LodBudget::Ratio(ratio), Interblock::Blend)?;
        let atlas = Atlas::new(&mr, &sel, Interblock::Blend)?;
        for &march in marches {
            let t0 = Instant::now();
            let blocks = lao_blocks_with(&mr, &atlas, &lut, &p, march, &NoProgress)?;
            let t = t0.elapsed().as_secs_f64();
            let s = MultiresSampler::with_data(mr.layout(), &atlas, &blocks);
            let (mut sum, mut max, mut vsum, mut vmax, mut vn) = (0f64, 0f64, 0f64, 0f64, 0usize);
            for (i, &vis) in visible.iter().enumerate() {
                let q = [(i % d[0]) as f32, ((i / d[0]) % d[1]) as f32, (i / (d[0] * d[1])) as f32];
                let e = (s.sample(q) - full.data[i]).abs() as f64;
                sum += e;
                max = max.max(e);
                if vis {
                    vsum += e;
                    vmax = vmax.max(e);
                    vn += 1;
                }
            }
            println!(
                "{ratio:>4}:1 {march:?}: {} atlas samples ({:.1}:1), levels {:?}; block pass {t:.3} s \
                 ({:.2}× faster than full); |Δ| all mean {:.4} max {max:.3}, visible mean {:.4} max {vmax:.3}",
                atlas.live_samples(),
                vol.voxel_count() as f64 / atlas.live_samples() as f64,
                sel.per_level,
                t_full / t,
                sum / vol.voxel_count() as f64,
                vsum / vn.max(1) as f64,
            );
        }
    }
    Ok(())
}
