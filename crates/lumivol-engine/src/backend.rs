//! The backend policy, written once: where a frame or a pass runs, and the reason the user is
//! told.
//!
//! `auto` takes a hardware GPU when wgpu finds one, else the CPU: on a software adapter
//! (lavapipe, llvmpipe, WARP) the CPU paths are the faster ones by far (an 800×600 Phong frame
//! of a 128³ volume took lavapipe 4.2 s and the CPU 0.3 s on 2 cores; the CPU's LAO sweep is
//! ~100× faster than lavapipe's per-voxel pass). `cpu` and `gpu` are taken as asked (`gpu`
//! uses a software adapter too). The same rule serves the ray caster and every pass.

use std::sync::OnceLock;

/// Where the user asked something to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackendRequest {
    /// A hardware GPU when wgpu finds one, else the CPU.
    #[default]
    Auto,
    /// The CPU.
    Cpu,
    /// The GPU, on whatever adapter wgpu finds (a software one too).
    Gpu,
}

lumivol_core::named_enum!(
    BackendRequest,
    "backend",
    [(BackendRequest::Auto, "auto"), (BackendRequest::Cpu, "cpu"), (BackendRequest::Gpu, "gpu")]
);

/// Where something runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Device {
    /// The CPU backend (`lumivol-cpu`).
    Cpu,
    /// The wgpu backend (`lumivol-gpu`).
    Gpu,
}

/// What wgpu would give: the adapter's description and whether it is a software one, or why
/// there is none.
pub type Adapter = std::result::Result<(String, bool), String>;

/// The adapter wgpu takes, asked once per process (opening no device).
pub fn adapter() -> &'static Adapter {
    static PROBE: OnceLock<Adapter> = OnceLock::new();
    PROBE.get_or_init(|| lumivol_gpu::probe().map_err(|e| e.to_string()))
}

/// A decision: where `what` runs and, for `auto`, why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Choice {
    /// Where it runs.
    pub device: Device,
    /// Why, for `auto` (said to the user once the work is done); `None` when it was asked.
    pub reason: Option<String>,
}

/// The policy: where `what` ("the frame", "the LAO pass", …) runs for `request`, given what
/// wgpu offers (`adapter`, from [`adapter()`] or a stand-in in tests).
pub fn choose(request: BackendRequest, what: &str, adapter: &Adapter) -> Choice {
    let on = |device, reason: String| Choice { device, reason: Some(reason) };
    match request {
        BackendRequest::Cpu => Choice { device: Device::Cpu, reason: None },
        BackendRequest::Gpu => Choice { device: Device::Gpu, reason: None },
        BackendRequest::Auto => match adapter {
            Ok((info, false)) => on(Device::Gpu, format!("auto chose the GPU for {what}: {info}")),
            Ok((info, true)) => on(
                Device::Cpu,
                format!("auto chose the CPU for {what}: the only GPU adapter is a software one, {info}; --backend gpu uses it"),
            ),
            Err(e) => on(Device::Cpu, format!("auto chose the CPU for {what}: {e}")),
        },
    }
}

/// The reason given when `auto` took the GPU for `what` but the GPU failed with `error`, and
/// the CPU does it instead.
pub fn fallback_reason(what: &str, error: &dyn std::fmt::Display) -> String {
    format!("auto chose the CPU for {what}: the GPU failed ({error})")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rule, on stand-in adapters: a hardware GPU is taken by `auto`, a software one and
    /// none are not; explicit requests are kept and need no reason.
    #[test]
    fn auto_takes_hardware_gpus_only() {
        let hw: Adapter = Ok(("NVIDIA H100 (Vulkan, DiscreteGpu)".into(), false));
        let sw: Adapter = Ok(("llvmpipe (Vulkan, Cpu)".into(), true));
        let none: Adapter = Err("no GPU adapter found".into());
        assert_eq!(choose(BackendRequest::Auto, "the frame", &hw).device, Device::Gpu);
        let c = choose(BackendRequest::Auto, "the frame", &sw);
        assert_eq!(c.device, Device::Cpu);
        assert!(c.reason.as_deref().unwrap().contains("software"), "{c:?}");
        let c = choose(BackendRequest::Auto, "the LAO pass", &none);
        assert_eq!(c.device, Device::Cpu);
        assert!(c.reason.as_deref().unwrap().contains("the LAO pass: no GPU adapter found"), "{c:?}");
        for a in [&hw, &sw, &none] {
            assert_eq!(choose(BackendRequest::Cpu, "x", a), Choice { device: Device::Cpu, reason: None });
            assert_eq!(choose(BackendRequest::Gpu, "x", a), Choice { device: Device::Gpu, reason: None });
        }
        assert_eq!("gpu".parse::<BackendRequest>().unwrap(), BackendRequest::Gpu);
        assert!("tpu".parse::<BackendRequest>().unwrap_err().to_string().contains("auto, cpu, gpu"));
    }
}
