//! Illumination passes on the GPU: compute-shader ports of `lumivol_cpu::illum`, with the same
//! function names and step comments in Rust and WGSL.
//!
//! The parameters of each pass live in `lumivol_core::illum`; the CPU pass is the readable
//! specification its GPU port is tested against. Passes: [`lao`] (local ambient occlusion,
//! Hernell et al. 2007) and [`glp`] (global light propagation, Hernell et al. 2008), and
//! [`global_ambient_on_gpu`] which puts the two side by side for "global + ambient" shading.
//!
//! A pass built `with_volume` shares the [`crate::GpuContext`]'s device and the
//! [`crate::GpuVolume`]'s texture (no device opened, no upload); `new` opens a context of its
//! own and uploads the volume itself. What it gives back is either a [`crate::GpuIllum`] that
//! stays on the device for the ray caster ([`lao::GpuLaoPass::illum_on_gpu`],
//! [`glp::GpuGlpPass::compute_on_gpu`]) or an [`lumivol_core::illum::IllumVolume`] read back to
//! the host, exactly the layout the CPU pass produces.

mod ambient;
pub mod glp;
mod glp_shader;
pub mod lao;
mod lao_shader;
mod plumbing;
pub mod resident;

pub use ambient::global_ambient_on_gpu;
