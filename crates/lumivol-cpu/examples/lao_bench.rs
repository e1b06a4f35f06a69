//! Benchmark of the CPU LAO pass (TECHNIQUES.md §3; issue 4): the time to add one direction to
//! the LAO volume of a 256³ volume at full resolution with R_Ω = 16 and M = 16 (Hernell et al.
//! report 51 ms per direction on a GeForce 8800 Ultra), the time for the full K = 16 set, the
//! same at half and quarter resolution, and the memory.
//!
//! `cargo run --release -p lumivol-cpu --example lao_bench [VOLUME] [--threads N]`
//!
//! The volume: the argument, else `../shared/data/ct/bonsai.nii.gz` beside the workspace when it
//! is there, else the built-in Shepp–Logan phantom at 256³. τ: the `auto` preset (for bonsai,
//! air transparent), and for the `full_dense` figures a τ with opacity everywhere, so that no
//! row of the sweep is empty space (the worst case). Prints one JSON line; the per-direction
//! figures are each direction's time and their median (the cost depends on the direction's
//! dominant axis).

use lumivol_core::illum::lao::LaoParams;
use lumivol_core::illum::Resolution;
use lumivol_core::progress::NoProgress;
use lumivol_core::tf::TfLut;
use lumivol_core::{phantom, presets, TransferFunction, Volume};
use lumivol_cpu::illum::lao::{self, LaoPass};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use lumivol_io::memory::peak_rss_mib;

fn load(arg: Option<PathBuf>) -> Result<Volume, Box<dyn std::error::Error>> {
    let default = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ct/bonsai.nii.gz");
    match arg {
        Some(p) => Ok(lumivol_io::load(&p, &Default::default())?),
        None if default.exists() => Ok(lumivol_io::load(&default, &Default::default())?),
        None => Ok(phantom::shepp_logan(256)?),
    }
}

/// Median of the times (ms) of adding each of the first `n` directions one at a time.
fn per_direction_ms(pass: &mut LaoPass, n: usize) -> Result<Vec<f64>, Box<dyn std::error::Error>> {
    let mut t = vec![];
    for _ in 0..n {
        let s = Instant::now();
        pass.add_directions(1, &NoProgress)?;
        t.push(s.elapsed().as_secs_f64() * 1e3);
    }
    Ok(t)
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s.get(s.len() / 2).copied().unwrap_or(f64::NAN)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let mut input = None;
    while let Some(a) = args.next() {
        if a == "--threads" {
            let n: usize = args.next().ok_or("--threads needs a number")?.parse()?;
            rayon::ThreadPoolBuilder::new().num_threads(n).build_global()?;
        } else {
            input = Some(PathBuf::from(a));
        }
    }
    let vol = Arc::new(load(input)?);
    let tf = presets::auto(&vol.histogram(256));
    let lut = TfLut::new(&tf, vol.raw_range(), vol.rescale, vol.value_range())?;
    let d = vol.dims();
    let mut fields = vec![
        format!("\"input\":{:?}", vol.name),
        format!("\"dims\":[{},{},{}]", d[0], d[1], d[2]),
        format!("\"threads\":{}", rayon::current_num_threads()),
        "\"radius\":16,\"samples\":16,\"directions\":16".to_string(),
    ];
    let r = vol.value_range();
    let dense_tf = TransferFunction { opacity: vec![[r.min, 0.02], [r.max, 0.6]], ..tf.clone() };
    let dense = TfLut::new(&dense_tf, vol.raw_range(), vol.rescale, r)?;
    for (name, res, lut) in [
        ("full", Resolution::Full, &lut),
        ("full_dense", Resolution::Full, &dense),
        ("half", Resolution::Half, &lut),
        ("quarter", Resolution::Quarter, &lut),
    ] {
        let params = LaoParams { resolution: res, ..LaoParams::default() };
        // One direction at a time, as the viewer refines.
        let mut pass = LaoPass::new(vol.clone(), lut, params)?;
        let times = per_direction_ms(&mut pass, 16)?;
        // The whole set, as the CLI computes it (a fresh pass, the volume at the end).
        let t = Instant::now();
        let lao_vol = lao::compute(vol.clone(), lut, &params, &NoProgress)?;
        let all_ms = t.elapsed().as_secs_f64() * 1e3;
        let g = pass.dims();
        let list: Vec<String> = times.iter().map(|t| format!("{t:.1}")).collect();
        fields.push(format!(
            "\"{}\":{{\"lao_dims\":[{},{},{}],\"direction_ms\":[{}],\"direction_median_ms\":{:.1},\
             \"k16_ms\":{:.1},\"pass_mib\":{:.1},\"lao_volume_mib\":{:.1}}}",
            name,
            g[0],
            g[1],
            g[2],
            list.join(","),
            median(&times),
            all_ms,
            pass.byte_size() as f64 / 1048576.0,
            lao_vol.byte_size() as f64 / 1048576.0,
        ));
    }
    fields.push(format!("\"data_mib\":{:.1}", vol.byte_size() as f64 / 1048576.0));
    fields.push(format!("\"peak_rss_mib\":{:.1}", peak_rss_mib()));
    println!("{{{}}}", fields.join(","));
    Ok(())
}
