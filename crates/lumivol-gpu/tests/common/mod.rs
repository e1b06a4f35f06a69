//! Helpers shared by the GPU tests: opening the renderer (failing under CI when there is no
//! adapter, skipping loudly elsewhere) and image metrics.

#![allow(dead_code)]

use lumivol_core::metrics::{self, Rgb};
use lumivol_core::render::Image;
use lumivol_core::Volume;
use lumivol_gpu::{GpuError, GpuRenderer};
use std::sync::Arc;

/// `r`'s value, or `None` (after printing "SKIPPED (no GPU adapter)") when the machine has no
/// adapter. With `CI` set a missing adapter fails the test instead, so CI never passes by
/// skipping the GPU; any other error fails the test.
pub fn skip_without_adapter<T>(r: Result<T, GpuError>, test: &str) -> Option<T> {
    match r {
        Ok(v) => Some(v),
        Err(GpuError::NoAdapter(m)) => {
            assert!(
                std::env::var_os("CI").is_none(),
                "{test}: no GPU adapter under CI ({m}); install mesa-vulkan-drivers (lavapipe)"
            );
            eprintln!("SKIPPED (no GPU adapter) {test}: {m}");
            None
        }
        Err(e) => panic!("{test}: {e}"),
    }
}

/// A GPU renderer for `vol` ([`skip_without_adapter`]).
pub fn gpu_renderer(vol: &Arc<Volume>, test: &str) -> Option<GpuRenderer> {
    skip_without_adapter(GpuRenderer::new(vol.clone()), test)
}

/// Agreement of two images.
#[derive(Debug, Clone, Copy)]
pub struct Diff {
    /// PSNR over RGB, peak 1 (`lumivol_core::metrics`; infinite when identical).
    pub psnr: f64,
    /// Largest per-channel difference, alpha included.
    pub max: f32,
    /// Pixels with some channel off by more than 1/255.
    pub over_8bit: usize,
    /// Pixels where one image has a depth and the other has none.
    pub depth_presence: usize,
}

/// Compares `a` (reference) and `b`.
pub fn diff(a: &Image, b: &Image) -> Diff {
    assert_eq!((a.width, a.height), (b.width, b.height));
    let mut max = 0f32;
    let mut over = 0;
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        let mut m = 0f32;
        for i in 0..4 {
            let d = (p[i] - q[i]).abs();
            m = m.max(if d.is_nan() { f32::INFINITY } else { d });
        }
        max = max.max(m);
        over += (m > 1.0 / 255.0) as usize;
    }
    let rgb = |i: &Image| Rgb {
        width: i.width,
        height: i.height,
        pixels: i.pixels.iter().map(|p| [p[0], p[1], p[2]]).collect(),
    };
    let psnr = metrics::compare(&rgb(b), &rgb(a)).expect("images of one size").psnr;
    let depth_presence = a.depth.iter().zip(&b.depth).filter(|(x, y)| x.is_finite() != y.is_finite()).count();
    Diff { psnr, max, over_8bit: over, depth_presence }
}

/// A GPU context ([`skip_without_adapter`]).
pub fn gpu_context(test: &str) -> Option<lumivol_gpu::GpuContext> {
    skip_without_adapter(lumivol_gpu::GpuContext::open(), test)
}
