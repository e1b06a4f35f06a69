//! Opening a headless device, and turning wgpu's asynchronous errors into [`GpuError`]s.
//!
//! wgpu reports validation and out-of-memory errors asynchronously; its default handler for
//! the ones nobody catches panics. Here every operation that can fail runs inside
//! [`Gpu::scoped`] (an out-of-memory and a validation error scope), an uncaught error is
//! stored instead of panicking, and a lost device is remembered and reported on the next call.

use crate::error::GpuError;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// A device and its queue, with what the adapter said about itself.
pub(crate) struct Gpu {
    pub device: wgpu::Device,
    pub queue: wgpu::Queue,
    pub info: wgpu::AdapterInfo,
    pub limits: wgpu::Limits,
    pub features: wgpu::Features,
    /// Set by the device-lost callback.
    lost: Arc<Mutex<Option<String>>>,
    /// The first error no scope caught (should never happen; kept rather than panicking).
    uncaptured: Arc<Mutex<Option<String>>>,
    /// Bytes of every buffer mapped for reading ([`Gpu::map_read`]).
    read_back: AtomicU64,
    /// Volume textures uploaded ([`crate::upload::upload_volume`]).
    uploads: AtomicU64,
    /// Compute pipelines made once per device, by name, with their bind group layout
    /// ([`Gpu::cached_pipeline`]).
    pipelines: Mutex<HashMap<&'static str, (wgpu::BindGroupLayout, wgpu::ComputePipeline)>>,
}

/// `"name (backend, device type)"`.
pub(crate) fn describe(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type)
}

/// A headless instance over the platform's primary backends (`wgpu::Backends::PRIMARY`: Vulkan
/// on Linux and Windows, Metal on macOS, DX12 on Windows; never GL), or those `WGPU_BACKEND`
/// names; the other options from the environment too (`WGPU_DEBUG`, `WGPU_VALIDATION`, …).
fn instance() -> wgpu::Instance {
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
    desc.backends = wgpu::Backends::PRIMARY;
    wgpu::Instance::new(desc.with_env())
}

/// The adapter wgpu would choose, without opening a device or uploading anything: its
/// description and whether it is a software rasteriser.
pub fn probe() -> Result<(String, bool), GpuError> {
    let instance = instance();
    let adapter = pollster::block_on(wgpu::util::initialize_adapter_from_env_or_default(&instance, None))
        .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
    let info = adapter.get_info();
    Ok((describe(&info), info.device_type == wgpu::DeviceType::Cpu))
}

impl Gpu {
    /// Requests an adapter with no surface (backends and power preference may be set with
    /// `WGPU_BACKEND`, `WGPU_POWER_PREF`, `WGPU_ADAPTER_NAME`) and opens a device with the
    /// adapter's own limits and, where it has them, 16-bit normalised textures and timestamp
    /// queries.
    pub fn open(label: &str) -> Result<Gpu, GpuError> {
        let instance = instance();
        let adapter = pollster::block_on(wgpu::util::initialize_adapter_from_env_or_default(&instance, None))
            .map_err(|e| GpuError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let wanted = wgpu::Features::TEXTURE_FORMAT_16BIT_NORM | wgpu::Features::TIMESTAMP_QUERY;
        let features = adapter.features() & wanted;
        let limits = adapter.limits();
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some(label),
            required_features: features,
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| GpuError::RequestDevice(e.to_string()))?;
        let lost = Arc::new(Mutex::new(None));
        let l = lost.clone();
        device.set_device_lost_callback(move |reason, msg| {
            if let Ok(mut g) = l.lock() {
                *g = Some(format!("{reason:?}: {msg}"));
            }
        });
        let uncaptured = Arc::new(Mutex::new(None));
        let u = uncaptured.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut g) = u.lock() {
                g.get_or_insert_with(|| e.to_string());
            }
        }));
        Ok(Gpu {
            device,
            queue,
            info,
            limits,
            features,
            lost,
            uncaptured,
            read_back: AtomicU64::new(0),
            uploads: AtomicU64::new(0),
            pipelines: Mutex::new(HashMap::new()),
        })
    }

    /// Fails if the device was lost or an error escaped every scope.
    pub fn check(&self) -> Result<(), GpuError> {
        if let Some(m) = self.lost.lock().ok().and_then(|g| g.clone()) {
            return Err(GpuError::DeviceLost(m));
        }
        if let Some(m) = self.uncaptured.lock().ok().and_then(|mut g| g.take()) {
            return Err(GpuError::Validation { what: "an earlier operation".into(), message: m });
        }
        Ok(())
    }

    /// Runs `f` inside an out-of-memory and a validation error scope, and returns the first
    /// error either caught as a [`GpuError`] naming `what`.
    pub fn scoped<T>(&self, what: &str, f: impl FnOnce() -> T) -> Result<T, GpuError> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let out = f();
        // Scopes pop in reverse order of their push.
        let v = pollster::block_on(validation.pop());
        let o = pollster::block_on(oom.pop());
        if let Some(e) = v {
            return Err(GpuError::Validation { what: what.into(), message: e.to_string() });
        }
        if let Some(e) = o {
            return Err(GpuError::OutOfMemory { what: what.into(), message: e.to_string() });
        }
        self.check()?;
        Ok(out)
    }

    /// Total bytes of the buffers mapped for reading so far.
    pub fn bytes_read_back(&self) -> u64 {
        self.read_back.load(Ordering::Relaxed)
    }

    /// Volume textures uploaded so far.
    pub fn volume_uploads(&self) -> u64 {
        self.uploads.load(Ordering::Relaxed)
    }

    /// Counts one volume texture upload.
    pub fn count_volume_upload(&self) {
        self.uploads.fetch_add(1, Ordering::Relaxed);
    }

    /// The compute pipeline named `name` and its bind group layout (group 0), made by `make`
    /// (inside an error scope) the first time this device asks for it, then shared.
    pub fn cached_pipeline(
        &self,
        name: &'static str,
        make: impl FnOnce(&wgpu::Device) -> (wgpu::BindGroupLayout, wgpu::ComputePipeline),
    ) -> Result<(wgpu::BindGroupLayout, wgpu::ComputePipeline), GpuError> {
        let poisoned = || GpuError::Validation {
            what: name.into(),
            message: "the pipeline cache's lock was poisoned by a panic".into(),
        };
        if let Some(p) = self.pipelines.lock().map_err(|_| poisoned())?.get(name) {
            return Ok(p.clone());
        }
        let made = self.scoped(name, || make(&self.device))?;
        self.pipelines.lock().map_err(|_| poisoned())?.insert(name, made.clone());
        Ok(made)
    }

    /// Maps `buffer` (MAP_READ) and waits for it, counting its size in
    /// [`Gpu::bytes_read_back`]; the caller reads and unmaps it.
    pub fn map_read(&self, buffer: &wgpu::Buffer) -> Result<(), GpuError> {
        self.read_back.fetch_add(buffer.size(), Ordering::Relaxed);
        let (tx, rx) = std::sync::mpsc::channel();
        buffer.slice(..).map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Readback(e.to_string()))?;
        self.check()?;
        match rx.recv() {
            Ok(Ok(())) => Ok(()),
            Ok(Err(e)) => Err(GpuError::Readback(e.to_string())),
            Err(_) => Err(GpuError::Readback("the map callback never ran".into())),
        }
    }
}
