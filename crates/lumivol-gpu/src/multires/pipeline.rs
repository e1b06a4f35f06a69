//! The multiresolution caster's shader module, bind group layouts and pipelines (one per mode
//! and shading model, the WGSL override constants `MODE` and `SHADING`, compiled on first use).
//!
//! Group 0 is a subset of frame.wgsl's scene group (the frame uniforms, the τ tables, the
//! blocks' value ranges in `brick_ranges`, the illumination volume; no 3D texture), group 1
//! the output (as the full-resolution caster's), group 2 the atlas (multires.wgsl).

use super::atlas::AtlasBuffers;
use super::{multires_source, ATLAS_PAGES};
use crate::device::Gpu;
use crate::error::GpuError;
use crate::raycast::storage_entry;
use lumivol_core::CoreError;
use std::collections::HashMap;

/// Storage buffers one invocation binds: τ, ranges, illumination, colour, depth, index, pages.
const STORAGE_BINDINGS: u32 = 6 + ATLAS_PAGES as u32;

fn uniform_entry(binding: u32) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

pub(crate) struct MultiresPipelines {
    module: wgpu::ShaderModule,
    layout: wgpu::PipelineLayout,
    pub scene_layout: wgpu::BindGroupLayout,
    pub output_layout: wgpu::BindGroupLayout,
    pub blocks_layout: wgpu::BindGroupLayout,
    pipelines: HashMap<(u32, u32), wgpu::ComputePipeline>,
}

impl MultiresPipelines {
    pub fn new(gpu: &Gpu) -> Result<MultiresPipelines, GpuError> {
        let allowed = gpu.limits.max_storage_buffers_per_shader_stage;
        if allowed < STORAGE_BINDINGS {
            return Err(CoreError::InvalidParameter(format!(
                "the multiresolution ray caster binds {STORAGE_BINDINGS} storage buffers and this \
                 device allows {allowed} per shader stage"
            ))
            .into());
        }
        gpu.scoped("MultiresPipelines::new", || {
            let d = &gpu.device;
            let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("GpuMultires::shader"),
                source: wgpu::ShaderSource::Wgsl(multires_source().into()),
            });
            let layout = |label, entries: &[wgpu::BindGroupLayoutEntry]| {
                d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor { label: Some(label), entries })
            };
            let scene_layout = layout(
                "GpuMultires::scene_layout",
                &[uniform_entry(0), storage_entry(2, true), storage_entry(3, true), storage_entry(5, true)],
            );
            let output_layout =
                layout("GpuMultires::output_layout", &[storage_entry(0, false), storage_entry(1, false)]);
            let mut blocks = vec![uniform_entry(0)];
            blocks.extend((1..=1 + ATLAS_PAGES as u32).map(|b| storage_entry(b, true)));
            let blocks_layout = layout("GpuMultires::blocks_layout", &blocks);
            let pipeline_layout = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("GpuMultires::pipeline_layout"),
                bind_group_layouts: &[Some(&scene_layout), Some(&output_layout), Some(&blocks_layout)],
                immediate_size: 0,
            });
            MultiresPipelines {
                module,
                layout: pipeline_layout,
                scene_layout,
                output_layout,
                blocks_layout,
                pipelines: HashMap::new(),
            }
        })
    }

    /// The pipeline of `mode` (`MODE_*`) and `shading` (`SHADING_*`), compiled on first use.
    pub fn pipeline(
        &mut self,
        gpu: &Gpu,
        mode: u32,
        shading: u32,
    ) -> Result<wgpu::ComputePipeline, GpuError> {
        if let Some(p) = self.pipelines.get(&(mode, shading)) {
            return Ok(p.clone());
        }
        let label = format!("GpuMultires::pipeline(mode {mode}, shading {shading})");
        let p = gpu.scoped(&label, || {
            gpu.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(&label),
                layout: Some(&self.layout),
                module: &self.module,
                entry_point: Some("main"),
                compilation_options: wgpu::PipelineCompilationOptions {
                    constants: &[("MODE", mode as f64), ("SHADING", shading as f64)],
                    zero_initialize_workgroup_memory: false,
                },
                cache: None,
            })
        })?;
        self.pipelines.insert((mode, shading), p.clone());
        Ok(p)
    }
}

fn entry(binding: u32, b: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry { binding, resource: b.as_entire_binding() }
}

/// Group 0: frame uniforms (0), τ tables (2), block ranges (3), illumination (5).
pub(crate) fn scene_group(
    gpu: &Gpu,
    pipes: &MultiresPipelines,
    [frame, lut, ranges, illum]: [&wgpu::Buffer; 4],
) -> Result<wgpu::BindGroup, GpuError> {
    gpu.scoped("GpuMultires::scene_bind_group", || {
        gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("GpuMultires::scene_bind_group"),
            layout: &pipes.scene_layout,
            entries: &[entry(0, frame), entry(2, lut), entry(3, ranges), entry(5, illum)],
        })
    })
}

/// Group 2: multires uniforms (0), block index (1), atlas pages (2 …).
pub(crate) fn blocks_group(
    gpu: &Gpu,
    pipes: &MultiresPipelines,
    uniforms: &wgpu::Buffer,
    b: &AtlasBuffers,
) -> Result<wgpu::BindGroup, GpuError> {
    gpu.scoped("GpuMultires::blocks_bind_group", || {
        let mut entries = vec![entry(0, uniforms), entry(1, &b.index)];
        entries.extend(b.pages.iter().enumerate().map(|(i, p)| entry(2 + i as u32, p)));
        gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("GpuMultires::blocks_bind_group"),
            layout: &pipes.blocks_layout,
            entries: &entries,
        })
    })
}
