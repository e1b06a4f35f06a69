//! Benchmark of the CPU vicinity pass (Stewart 2003; TECHNIQUES.md §1; issue 9).
//!
//! `cargo run --release -p lumivol-cpu --example vicinity_bench [VOLUME] [--threads N] [--quick]`
//!
//! The volume: the argument, else `../shared/data/ct/bonsai.nii.gz` beside the workspace (256³
//! u8), read with `lumivol_io::load` and the default options. Times the full 312-direction set
//! (the best of two runs: this machine's timings swing by up to 2× from run to run) and the
//! 1272-direction set (`--quick`: skips it), and reports the time per direction (a set's time
//! over its D, one-off costs included), the peak resident memory, and Stewart's figures beside
//! them (2.8 s per direction for a 256×256×203 skull, 312 directions in 14.3 min, 1272 in
//! 59 min). Prints one JSON line.
//!
//! A set's time over its D is an amortised figure. The marginal cost of a direction
//! (`slope`): the least-squares line through the best times against D of every set timed,
//! those above and the smaller sets of `--ds` (default 32,96; each the best of two runs): its
//! slope is what one more direction costs, its intercept the one-off cost.

use lumivol_core::illum::vicinity::{VicinityParams, DIRECTIONS_LARGE, DIRECTIONS_SMALL};
use lumivol_core::progress::NoProgress;
use lumivol_core::Volume;
use lumivol_cpu::illum::vicinity;
use std::path::PathBuf;
use std::time::Instant;

use lumivol_io::memory::peak_rss_mib;

/// Seconds of the best of `runs` vicinity passes with `d` directions, and the mean V.
fn time_set(vol: &Volume, d: usize, runs: usize) -> Result<(f64, f64), Box<dyn std::error::Error>> {
    let params = VicinityParams { directions: d, ..VicinityParams::default() };
    let (mut best, mut mean) = (f64::INFINITY, 0.0);
    for _ in 0..runs {
        let t = Instant::now();
        let v = vicinity::compute(vol, &params, &NoProgress)?;
        best = best.min(t.elapsed().as_secs_f64());
        mean = v.data.iter().map(|&x| x as f64).sum::<f64>() / v.data.len().max(1) as f64;
    }
    Ok((best, mean))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let mut input = None;
    let mut quick = false;
    let mut extra: Vec<usize> = vec![32, 96];
    while let Some(a) = args.next() {
        match a.as_str() {
            "--threads" => {
                let n: usize = args.next().ok_or("--threads needs a number")?.parse()?;
                rayon::ThreadPoolBuilder::new().num_threads(n).build_global()?;
            }
            "--quick" => quick = true,
            "--ds" => {
                let v = args.next().ok_or("--ds needs a list such as 32,96")?;
                extra = v.split(',').map(str::parse).collect::<Result<_, _>>()?;
            }
            _ => input = Some(PathBuf::from(a)),
        }
    }
    let path = input.unwrap_or_else(|| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/ct/bonsai.nii.gz")
    });
    let t = Instant::now();
    let vol: Volume = lumivol_io::load(&path, &lumivol_io::ReadOptions::default())?;
    let load_s = t.elapsed().as_secs_f64();
    let d = vol.dims();
    let mut fields = vec![
        format!(
            "\"input\":{:?}",
            path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default()
        ),
        format!("\"dims\":[{},{},{}]", d[0], d[1], d[2]),
        format!("\"type\":\"{}\"", vol.scalar_type().name()),
        format!("\"threads\":{}", rayon::current_num_threads()),
        format!("\"radius\":{}", VicinityParams::default().radius),
        format!("\"load_s\":{load_s:.3}"),
    ];
    let sets: &[(usize, usize)] =
        if quick { &[(DIRECTIONS_SMALL, 2)] } else { &[(DIRECTIONS_SMALL, 2), (DIRECTIONS_LARGE, 1)] };
    let mut points = vec![];
    for &(dirs, runs) in sets {
        let (s, mean) = time_set(&vol, dirs, runs)?;
        points.push((dirs as f64, s * 1e3));
        fields.push(format!("\"d{dirs}_s\":{s:.3}"));
        fields.push(format!("\"d{dirs}_ms_per_direction\":{:.2}", s * 1e3 / dirs as f64));
        fields.push(format!("\"d{dirs}_mean_v\":{mean:.4}"));
    }
    for &dirs in &extra {
        let (s, _) = time_set(&vol, dirs, 2)?;
        points.push((dirs as f64, s * 1e3));
    }
    // The least-squares line t = slope·D + intercept.
    let n = points.len() as f64;
    let (md, mt) = (points.iter().map(|p| p.0).sum::<f64>() / n, points.iter().map(|p| p.1).sum::<f64>() / n);
    let cov: f64 = points.iter().map(|p| (p.0 - md) * (p.1 - mt)).sum();
    let var: f64 = points.iter().map(|p| (p.0 - md).powi(2)).sum();
    let slope = if var > 0.0 { cov / var } else { f64::NAN };
    let list: Vec<String> = points.iter().map(|(d, t)| format!("[{d},{t:.1}]")).collect();
    fields.push(format!(
        "\"slope\":{{\"d_ms\":[{}],\"ms_per_direction\":{slope:.2},\"intercept_ms\":{:.1}}}",
        list.join(","),
        mt - slope * md
    ));
    fields.push(format!("\"peak_rss_mib\":{:.1}", peak_rss_mib()));
    fields.push("\"paper\":{\"s_per_direction\":2.8,\"d312_min\":14.3,\"d1272_min\":59.0}".into());
    println!("{{{}}}", fields.join(","));
    Ok(())
}
