//! Times the GPU ray caster: renders N frames of one volume and prints one JSON line.
//!
//! ```sh
//! cargo run --release -p lumivol-gpu --example gpu_bench -- ../shared/data/ct/bonsai.nii.gz \
//!     --tf bench/tf/bonsai.json --size 512x512 --frames 5
//! cargo run --release -p lumivol-gpu --example gpu_bench -- builtin:shepp-logan:128
//! ```
//!
//! Options: `--tf FILE` (lumivol or ParaView JSON; default a grey ramp), `--size WxH` [512x512],
//! `--frames N` [5, after one untimed warm-up], `--step S` [0.5], `--mode dvr|iso|mip` [dvr],
//! `--shading phong|none` [phong], `--iso V` [0], `--backend gpu|cpu` [gpu: the CPU reference
//! on the same scene, with central-difference gradients like the GPU, for a side-by-side
//! figure]. Camera: azimuth 30°, elevation 20°, the volume fitting the view
//! (bench/vtk_render.py's defaults). GPU frame times include the readback.

use lumivol_core::camera::{Camera, Orbit};
use lumivol_core::phantom::Builtin;
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Gradient, Mode, RenderParams, Renderer, Shading};
use lumivol_core::tf::{TfSpace, TransferFunction};
use lumivol_core::Volume;
use lumivol_gpu::GpuRenderer;
use std::sync::Arc;
use std::time::Instant;

/// The renderer timed.
enum Backend {
    Cpu(Box<lumivol_cpu::CpuRenderer>),
    Gpu(Box<GpuRenderer>),
}

impl Backend {
    fn renderer(&mut self) -> &mut dyn Renderer {
        match self {
            Backend::Cpu(c) => c.as_mut(),
            Backend::Gpu(g) => g.as_mut(),
        }
    }
}

fn load(input: &str) -> Result<Volume, String> {
    if let Some(spec) = input.strip_prefix("builtin:") {
        let (name, n) = spec.split_once(':').unwrap_or((spec, "128"));
        let b = Builtin::parse(name).ok_or_else(|| format!("unknown built-in {name:?}"))?;
        let n = n.parse().map_err(|_| format!("bad size {n:?}"))?;
        return b.generate(n).map_err(|e| e.to_string());
    }
    lumivol_io::load(std::path::Path::new(input), &Default::default()).map_err(|e| e.to_string())
}

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut input = "builtin:shepp-logan:128".to_string();
    let (mut tf_path, mut size, mut frames, mut step) = (None, (512, 512), 5usize, 0.5);
    let (mut mode, mut shading, mut iso) = (Mode::Dvr, Shading::Phong, 0.0);
    let mut cpu = false;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || it.next().cloned().ok_or_else(|| format!("{a} needs a value"));
        match a.as_str() {
            "--tf" => tf_path = Some(value()?),
            "--size" => {
                let v = value()?;
                let (w, h) = v.split_once('x').ok_or("--size takes WxH")?;
                size = (w.parse().map_err(|_| "bad width")?, h.parse().map_err(|_| "bad height")?);
            }
            "--frames" => frames = value()?.parse().map_err(|_| "bad --frames")?,
            "--step" => step = value()?.parse().map_err(|_| "bad --step")?,
            "--iso" => iso = value()?.parse().map_err(|_| "bad --iso")?,
            "--backend" => {
                cpu = match value()?.as_str() {
                    "gpu" => false,
                    "cpu" => true,
                    b => return Err(format!("unknown backend {b}")),
                }
            }
            "--mode" => {
                mode = match value()?.as_str() {
                    "dvr" => Mode::Dvr,
                    "iso" => Mode::Iso,
                    "mip" => Mode::Mip,
                    m => return Err(format!("unknown mode {m}")),
                }
            }
            "--shading" => {
                shading = match value()?.as_str() {
                    "phong" => Shading::Phong,
                    "none" => Shading::None,
                    s => return Err(format!("unknown shading {s}")),
                }
            }
            s if s.starts_with("--") => return Err(format!("unknown option {s}")),
            s => input = s.to_string(),
        }
    }
    let vol = Arc::new(load(&input)?);
    let tf = match &tf_path {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("{p}: {e}"))?;
            TransferFunction::from_any_json(&text).map_err(|e| format!("{p}: {e}"))?
        }
        None => TransferFunction {
            name: "grey-ramp".into(),
            space: TfSpace::Normalized,
            color: vec![[0.0, 1.0, 1.0, 1.0]],
            opacity: vec![[0.0, 0.0], [1.0, 0.5]],
            emission: vec![],
        },
    };
    let t = Instant::now();
    let mut r = if cpu {
        Backend::Cpu(Box::new(lumivol_cpu::CpuRenderer::new(vol.clone()).map_err(|e| e.to_string())?))
    } else {
        Backend::Gpu(Box::new(GpuRenderer::new(vol.clone()).map_err(|e| e.to_string())?))
    };
    let (adapter, format) = match &r {
        Backend::Cpu(c) => (c.name(), "none".to_string()),
        Backend::Gpu(g) => (g.adapter_info(), format!("{:?}", g.texture_plan().format)),
    };
    let setup_ms = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    r.renderer().set_transfer_function(&tf).map_err(|e| e.to_string())?;
    let tf_ms = t.elapsed().as_secs_f64() * 1e3;
    let (lo, hi) = vol.world_bounds();
    let cam = Camera::orbit(
        &Orbit::default(),
        vol.world_center(),
        (hi - lo).length() * 0.5,
        size.0 as f64 / size.1 as f64,
    );
    let gradient = Gradient::Central;
    let p = RenderParams {
        width: size.0,
        height: size.1,
        step,
        mode,
        shading,
        iso,
        gradient,
        ..Default::default()
    };
    let t = Instant::now();
    r.renderer().render(&cam, &p, &NoProgress).map_err(|e| e.to_string())?;
    let first_ms = t.elapsed().as_secs_f64() * 1e3;
    let mut ms = Vec::with_capacity(frames);
    let mut gpu_ms = Vec::with_capacity(frames);
    for _ in 0..frames {
        let t = Instant::now();
        r.renderer().render(&cam, &p, &NoProgress).map_err(|e| e.to_string())?;
        ms.push(t.elapsed().as_secs_f64() * 1e3);
        // The GPU-only time of the frame, from timestamp queries (None on the CPU backend or
        // where the device has none).
        gpu_ms.extend(if let Backend::Gpu(g) = &r { g.last_gpu_ms() } else { None });
    }
    let mut sorted = ms.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(f64::NAN);
    let line = serde_json::json!({
        "tool": if cpu { "lumivol-cpu" } else { "lumivol-gpu" },
        "adapter": adapter,
        "volume": vol.name,
        "dims": vol.dims(),
        "scalar_type": vol.scalar_type().name(),
        "texture_format": format,
        "size": [size.0, size.1],
        "step": step,
        "mode": format!("{mode:?}").to_lowercase(),
        "shading": format!("{shading:?}").to_lowercase(),
        "setup_ms": setup_ms,
        "tf_ms": tf_ms,
        "first_frame_ms": first_ms,
        "frame_ms": ms,
        "median_ms": median,
        "gpu_only_ms": if gpu_ms.len() == frames && frames > 0 { serde_json::json!(gpu_ms) } else { serde_json::Value::Null },
    });
    println!("{line}");
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("gpu_bench: {e}");
        std::process::exit(1);
    }
}
