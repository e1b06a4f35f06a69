//! Illumination passes on the GPU: compute-shader ports of `lumivol_cpu::illum`, with the same
//! function names and step comments in Rust and WGSL.
//!
//! The parameters of each pass live in `lumivol_core::illum`; the CPU pass is the readable
//! specification its GPU port is tested against. Passes: [`lao`] (local ambient occlusion,
//! Hernell et al. 2007) and [`glp`] (global light propagation, Hernell et al. 2008).
//!
//! A pass opens its own device and uploads the volume itself (as [`crate::GpuRenderer`] does);
//! what it gives back is an [`lumivol_core::illum::IllumVolume`] read back to the host, exactly
//! the layout the CPU pass produces.

pub mod glp;
mod glp_shader;
pub mod lao;
mod lao_shader;
mod plumbing;
