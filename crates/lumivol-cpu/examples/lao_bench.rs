//! Benchmark of the CPU LAO pass (TECHNIQUES.md §3; issue 4): the time to add one direction to
//! the LAO volume of a 256³ volume at full resolution with R_Ω = 16 and M = 16 (Hernell et al.
//! report 51 ms per direction on a GeForce 8800 Ultra), the time for the full K = 16 set, the
//! same at half and quarter resolution, the memory, and the marginal cost of a direction.
//!
//! `cargo run --release -p lumivol-cpu --example lao_bench [VOLUME] [--tf FILE] [--threads N]
//! [--ks 4,8,16,32,64]`
//!
//! The volume: the argument, else `../shared/data/ct/bonsai.nii.gz` beside the workspace when it
//! is there, else the built-in Shepp–Logan phantom at 256³. τ: `--tf FILE` (lumivol JSON, e.g.
//! bench/tf/bonsai.json), else the `auto` preset (for bonsai, air transparent); for the
//! `full_dense` figures a τ with opacity everywhere, so that no row of the sweep is empty space
//! (the worst case). Prints one JSON line; the per-direction figures are each direction's time
//! and their median (the cost depends on the direction's dominant axis).
//!
//! The marginal cost (`slope`): the whole pass (`lao::compute`, as the CLI runs it) for each K
//! of `--ks`, at full and half resolution, and the least-squares line through time against K:
//! its slope is what one more direction costs, its intercept the one-off cost (the τ's
//! classification, the volume at the end). A K = 64 pass's time over 64 (the amortised figure)
//! is slope + intercept / 64.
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

/// The least-squares line `t = slope·k + intercept` through the points (k, t).
fn line(ks: &[usize], ts: &[f64]) -> (f64, f64) {
    let n = ks.len() as f64;
    let mk = ks.iter().map(|&k| k as f64).sum::<f64>() / n;
    let mt = ts.iter().sum::<f64>() / n;
    let cov: f64 = ks.iter().zip(ts).map(|(&k, t)| (k as f64 - mk) * (t - mt)).sum();
    let var: f64 = ks.iter().map(|&k| (k as f64 - mk).powi(2)).sum();
    let slope = if var > 0.0 { cov / var } else { f64::NAN };
    (slope, mt - slope * mk)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (mut input, mut tf_path, mut ks) = (None, None, vec![4, 8, 16, 32, 64]);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--threads" => {
                let n: usize = args.next().ok_or("--threads needs a number")?.parse()?;
                rayon::ThreadPoolBuilder::new().num_threads(n).build_global()?;
            }
            "--tf" => tf_path = Some(PathBuf::from(args.next().ok_or("--tf needs a file")?)),
            "--ks" => {
                let v = args.next().ok_or("--ks needs a list such as 4,8,16,32")?;
                ks = v.split(',').map(str::parse).collect::<Result<_, _>>()?;
            }
            _ => input = Some(PathBuf::from(a)),
        }
    }
    let vol = Arc::new(load(input)?);
    let tf = match &tf_path {
        Some(p) => TransferFunction::from_json_str(&std::fs::read_to_string(p)?)?,
        None => presets::auto(&vol.histogram(256)),
    };
    let lut = TfLut::new(&tf, vol.raw_range(), vol.rescale, vol.value_range())?;
    let d = vol.dims();
    let mut fields = vec![
        format!("\"input\":{:?}", vol.name),
        format!("\"dims\":[{},{},{}]", d[0], d[1], d[2]),
        format!("\"threads\":{}", rayon::current_num_threads()),
        format!("\"tf\":{:?}", tf_path.as_ref().map_or("auto".into(), |p| p.display().to_string())),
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
    // The marginal cost of a direction: whole passes for each K, a line through them.
    for (name, res) in [("full", Resolution::Full), ("half", Resolution::Half)] {
        let mut ms = vec![];
        for &k in &ks {
            let params = LaoParams { resolution: res, directions: k, ..LaoParams::default() };
            let t = Instant::now();
            lao::compute(vol.clone(), &lut, &params, &NoProgress)?;
            ms.push(t.elapsed().as_secs_f64() * 1e3);
        }
        let (slope, intercept) = line(&ks, &ms);
        let pairs: Vec<String> = ks.iter().zip(&ms).map(|(k, t)| format!("[{k},{t:.1}]")).collect();
        fields.push(format!(
            "\"slope_{name}\":{{\"k_ms\":[{}],\"ms_per_direction\":{slope:.2},\"intercept_ms\":{intercept:.1}}}",
            pairs.join(",")
        ));
    }
    fields.push(format!("\"data_mib\":{:.1}", vol.byte_size() as f64 / 1048576.0));
    fields.push(format!("\"peak_rss_mib\":{:.1}", peak_rss_mib()));
    println!("{{{}}}", fields.join(","));
    Ok(())
}
