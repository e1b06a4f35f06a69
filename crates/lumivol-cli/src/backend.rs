//! `--backend`: the CPU or the GPU renderer behind the one `Renderer` interface.

use crate::args::BackendArg;
use anyhow::Result;
use lumivol_core::render::Renderer;
use lumivol_core::Volume;
use lumivol_cpu::CpuRenderer;
use lumivol_gpu::GpuRenderer;
use std::sync::Arc;

/// The renderer a run uses (one per run: the variants' sizes do not matter).
#[allow(clippy::large_enum_variant)]
pub enum Backend {
    /// The CPU reference path.
    Cpu(CpuRenderer),
    /// The wgpu path (boxed: it holds many GPU handles).
    Gpu(Box<GpuRenderer>),
}

/// A backend and, for `auto`, why it was chosen (said once the run is done).
pub type Chosen = (Backend, Option<String>);

impl Backend {
    /// Opens the renderer `choice` asks for. `auto` takes a hardware GPU when wgpu finds one,
    /// else the CPU, and says why.
    pub fn open(choice: BackendArg, vol: &Arc<Volume>) -> Result<Chosen> {
        match choice {
            BackendArg::Cpu => Ok((Backend::Cpu(CpuRenderer::new(vol.clone())?), None)),
            BackendArg::Gpu => Ok((Backend::Gpu(Box::new(GpuRenderer::new(vol.clone())?)), None)),
            BackendArg::Auto => {
                let cpu = |why: String| -> Result<Chosen> {
                    Ok((
                        Backend::Cpu(CpuRenderer::new(vol.clone())?),
                        Some(format!("auto chose the CPU: {why}")),
                    ))
                };
                // Ask which adapter wgpu would take before uploading anything to it.
                match lumivol_gpu::probe() {
                    Ok((info, true)) => {
                        cpu(format!("the only GPU adapter is a software one, {info}; --backend gpu uses it"))
                    }
                    Ok(_) => match GpuRenderer::new(vol.clone()) {
                        Ok(g) => {
                            let why = format!("auto chose the GPU: {}", g.adapter_info());
                            Ok((Backend::Gpu(Box::new(g)), Some(why)))
                        }
                        Err(e) => cpu(format!("the GPU cannot take this volume: {e}")),
                    },
                    Err(e) => cpu(e.to_string()),
                }
            }
        }
    }

    /// The renderer.
    pub fn renderer(&mut self) -> &mut dyn Renderer {
        match self {
            Backend::Cpu(r) => r,
            Backend::Gpu(r) => r.as_mut(),
        }
    }

    /// Gives the renderer its illumination volume. When `auto` chose the GPU and the GPU
    /// refuses the volume (over its storage-binding limit), the CPU takes over with τ
    /// `tf`, and `why` says so; with an explicit `--backend gpu` the refusal is the error.
    pub fn set_illumination(
        &mut self,
        choice: BackendArg,
        vol: &Arc<Volume>,
        tf: &lumivol_core::TransferFunction,
        illum: Arc<lumivol_core::illum::IllumVolume>,
        why: &mut Option<String>,
    ) -> Result<()> {
        match self.renderer().set_illumination(Some(illum.clone())) {
            Ok(()) => Ok(()),
            Err(e) if choice == BackendArg::Auto && matches!(self, Backend::Gpu(_)) => {
                let mut cpu = CpuRenderer::new(vol.clone())?;
                cpu.set_transfer_function(tf)?;
                cpu.set_illumination(Some(illum))?;
                *why = Some(format!("auto chose the CPU: the GPU refused the illumination volume ({e})"));
                *self = Backend::Cpu(cpu);
                Ok(())
            }
            Err(e) => Err(e.into()),
        }
    }

    /// Reconstructed samples of the last frame (CPU only).
    pub fn samples(&self) -> Option<u64> {
        match self {
            Backend::Cpu(r) => Some(r.last_stats().samples),
            Backend::Gpu(_) => None,
        }
    }

    /// Fraction of bricks τ leaves non-empty.
    pub fn occupied_fraction(&self) -> f64 {
        match self {
            Backend::Cpu(r) => r.occupied_fraction(),
            Backend::Gpu(r) => r.occupied_fraction(),
        }
    }
}
