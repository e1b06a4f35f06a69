//! The atlas on the device: its samples split into up to [`ATLAS_PAGES`] storage buffers of
//! 2ᵏ samples each ([`plan_atlas`]), the block index and the blocks' value ranges; and the
//! partial uploads an [`AtlasUpdate`](lumivol_core::multires::AtlasUpdate) asks for.

use crate::device::Gpu;
use crate::error::GpuError;
use lumivol_core::multires::{Atlas, MultiresVolume};
use lumivol_core::CoreError;

pub use crate::raycast::ATLAS_PAGES;

/// How an atlas is laid out in device buffers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AtlasPlan {
    /// Samples per page, a power of two (the shader splits an index with a shift and a mask).
    pub page_samples: usize,
    /// Pages in use, 1 … [`ATLAS_PAGES`].
    pub pages: usize,
    /// Samples the pages hold together: the atlas and room for it to grow by half, where the
    /// limits allow, so that an update rarely has to re-upload everything.
    pub capacity: usize,
}

impl AtlasPlan {
    /// log2 of [`AtlasPlan::page_samples`].
    pub fn page_shift(&self) -> u32 {
        self.page_samples.trailing_zeros()
    }

    /// Samples page `i` holds (0 for pages not in use).
    pub fn page_len(&self, i: usize) -> usize {
        self.capacity.saturating_sub(i * self.page_samples).min(self.page_samples)
    }
}

/// Plans an atlas of `samples` samples and an index of `blocks` entries for a device whose
/// storage bindings (and buffers) hold at most `max_binding_bytes` each: pages of the largest
/// power of two of samples that fits a binding, at most [`ATLAS_PAGES`] of them. The full
/// resolution volume's 3D texture limit plays no part: a volume too large for a 3D texture
/// renders this way as long as its atlas fits. Fails with [`GpuError::AtlasTooLarge`] when it
/// does not, saying what to lower.
pub fn plan_atlas(samples: usize, blocks: usize, max_binding_bytes: u64) -> Result<AtlasPlan, GpuError> {
    let too_large = |reason: String| GpuError::AtlasTooLarge { samples, reason };
    let max_page = (max_binding_bytes / 4).min(1 << 30);
    if max_page == 0 {
        return Err(too_large(format!("a storage binding holds only {max_binding_bytes} bytes")));
    }
    if blocks as u64 * 8 > max_binding_bytes {
        return Err(too_large(format!(
            "its index of {blocks} blocks takes {} bytes, more than one storage binding \
             ({max_binding_bytes} bytes): use larger blocks",
            blocks * 8
        )));
    }
    let page_samples = 1usize << (63 - max_page.leading_zeros());
    let fits = |c: usize| c.div_ceil(page_samples) <= ATLAS_PAGES;
    let with_room = samples + samples / 2;
    let capacity = if fits(with_room) {
        with_room
    } else if fits(samples) {
        samples
    } else {
        return Err(too_large(format!(
            "it needs {} pages of {page_samples} samples ({max_binding_bytes}-byte storage \
             bindings) and the shader binds {ATLAS_PAGES}: lower the level-of-detail budget",
            samples.div_ceil(page_samples)
        )));
    }
    .max(1);
    Ok(AtlasPlan { page_samples, pages: capacity.div_ceil(page_samples), capacity })
}

/// The atlas's device buffers.
pub(crate) struct AtlasBuffers {
    pub plan: AtlasPlan,
    /// [`ATLAS_PAGES`] buffers: the pages in use, then one-sample dummies.
    pub pages: Vec<wgpu::Buffer>,
    /// `Atlas::index`, two u32 per block.
    pub index: wgpu::Buffer,
    /// `BlockStats::range` per block, for iso skipping.
    pub ranges: wgpu::Buffer,
}

fn buffer(gpu: &Gpu, label: &str, bytes: u64) -> wgpu::Buffer {
    gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: bytes.max(16),
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

impl AtlasBuffers {
    /// The blocks' value ranges of `mr` (τ never changes them).
    pub fn ranges(gpu: &Gpu, mr: &MultiresVolume) -> Result<wgpu::Buffer, GpuError> {
        let ranges: Vec<[f32; 2]> = mr.stats().iter().map(|s| s.range).collect();
        gpu.scoped("GpuMultires::block ranges", || {
            let b = buffer(gpu, "GpuMultires::block_ranges", ranges.len() as u64 * 8);
            gpu.queue.write_buffer(&b, 0, bytemuck::cast_slice(&ranges));
            b
        })
    }

    /// Allocates the pages and the index for `atlas` under `max_binding_bytes` and uploads
    /// both whole, beside `ranges` ([`AtlasBuffers::ranges`]); returns them and the bytes of
    /// samples written.
    pub fn create(
        gpu: &Gpu,
        atlas: &Atlas,
        max_binding_bytes: u64,
        ranges: wgpu::Buffer,
    ) -> Result<(AtlasBuffers, u64), GpuError> {
        let plan = plan_atlas(atlas.data().len(), atlas.index().len(), max_binding_bytes)?;
        let made = gpu.scoped("GpuMultires::atlas buffers", || {
            let pages = (0..ATLAS_PAGES)
                .map(|i| buffer(gpu, "GpuMultires::atlas_page", plan.page_len(i) as u64 * 4))
                .collect();
            let index = buffer(gpu, "GpuMultires::block_index", atlas.index().len() as u64 * 8);
            AtlasBuffers { plan, pages, index, ranges }
        })?;
        let bytes = made.write_samples(gpu, atlas.data(), 0, atlas.data().len())?;
        made.write_index(gpu, atlas)?;
        Ok((made, bytes))
    }

    /// True if samples `[0, len)` fit the pages.
    pub fn holds(&self, len: usize) -> bool {
        len <= self.plan.capacity
    }

    /// Writes `data[start..end]` to the pages it falls in (one write per page touched);
    /// returns the bytes written.
    pub fn write_samples(&self, gpu: &Gpu, data: &[f32], start: usize, end: usize) -> Result<u64, GpuError> {
        if end > data.len() || start > end || !self.holds(end) {
            return Err(CoreError::InvalidParameter(format!(
                "atlas samples {start}..{end} lie outside the atlas ({} samples) or its pages ({})",
                data.len(),
                self.plan.capacity
            ))
            .into());
        }
        let ps = self.plan.page_samples;
        gpu.scoped("GpuMultires::atlas upload", || {
            let mut at = start;
            while at < end {
                let (page, local) = (at / ps, at % ps);
                let until = end.min((page + 1) * ps);
                let bytes = bytemuck::cast_slice(&data[at..until]);
                gpu.queue.write_buffer(&self.pages[page], local as u64 * 4, bytes);
                at = until;
            }
        })?;
        Ok((end - start) as u64 * 4)
    }

    /// Rewrites the block index; returns the bytes written.
    pub fn write_index(&self, gpu: &Gpu, atlas: &Atlas) -> Result<u64, GpuError> {
        gpu.scoped("GpuMultires::index upload", || {
            gpu.queue.write_buffer(&self.index, 0, bytemuck::cast_slice(atlas.index()));
        })?;
        Ok(atlas.index().len() as u64 * 8)
    }
}
