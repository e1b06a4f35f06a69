//! The wgpu plumbing the illumination passes share: shader modules made of a generated prelude
//! and WGSL files, and the bind group entries of compute passes.

/// A shader module's source: `prelude` (the constants Rust and WGSL share), then each file
/// under a `// ---- name ----` line.
pub(crate) fn module_source(prelude: String, files: &[(&str, &str)]) -> String {
    files.iter().fold(prelude, |mut s, (name, text)| {
        s.push_str(&format!("// ---- {name} ----\n"));
        s.push_str(text);
        s
    })
}

/// A compute-stage bind group layout entry.
pub(crate) fn layout_entry(binding: u32, ty: wgpu::BindingType) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry { binding, visibility: wgpu::ShaderStages::COMPUTE, ty, count: None }
}

/// A storage buffer binding type.
pub(crate) fn storage(read_only: bool) -> wgpu::BindingType {
    wgpu::BindingType::Buffer {
        ty: wgpu::BufferBindingType::Storage { read_only },
        has_dynamic_offset: false,
        min_binding_size: None,
    }
}

/// A whole buffer bound at `binding`.
pub(crate) fn entry(binding: u32, buf: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry { binding, resource: buf.as_entire_binding() }
}

/// `size` bytes of `buf` from `offset` bound at `binding`.
pub(crate) fn part(binding: u32, buf: &wgpu::Buffer, offset: u64, size: u64) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry {
        binding,
        resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
            buffer: buf,
            offset,
            size: wgpu::BufferSize::new(size),
        }),
    }
}
