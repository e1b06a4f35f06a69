//! Every WGSL file of the crate, with its generated prelude, parses and validates with naga
//! (the front end wgpu compiles it with): shader errors are caught here without a GPU.

use lumivol_gpu::raycast::{prelude, raycast_source, RAYCAST_FILES, WORKGROUP_SIZE};
use lumivol_gpu::uniforms::FrameUniforms;
use lumivol_gpu::wgsl_sources;
use std::mem::{offset_of, size_of};

/// Parses and validates `source`, returning naga's report on failure.
fn validate(name: &str, source: &str) -> Result<naga::Module, String> {
    let module =
        naga::front::wgsl::parse_str(source).map_err(|e| e.emit_to_string_with_path(source, name))?;
    naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::default())
        .validate(&module)
        .map_err(|e| e.emit_to_string_with_path(source, name))?;
    Ok(module)
}

#[test]
fn every_wgsl_file_validates_with_its_prelude() {
    let modules = wgsl_sources();
    let mut failures = Vec::new();
    for (name, _, source) in &modules {
        if let Err(report) = validate(name, source) {
            failures.push(report);
        }
    }
    assert!(failures.is_empty(), "WGSL errors:\n{}", failures.join("\n"));
    // Every .wgsl file in src/ is part of a validated module: none escapes the check.
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut seen = 0;
    for entry in std::fs::read_dir(&src).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "wgsl") {
            let file = path.file_name().unwrap().to_string_lossy().into_owned();
            assert!(
                modules.iter().any(|(_, files, _)| files.contains(&file.as_str())),
                "{file} is in no module"
            );
            seen += 1;
        }
    }
    let mut distinct: Vec<&str> = modules.iter().flat_map(|(_, files, _)| files.iter().copied()).collect();
    distinct.sort_unstable();
    distinct.dedup();
    assert_eq!(seen, distinct.len());
}

#[test]
fn the_shader_uses_the_prelude_constants_and_does_not_redefine_them() {
    // Without the prelude the module must not compile: the constants live in Rust only.
    let bare: String = RAYCAST_FILES.iter().map(|(_, text)| *text).collect();
    assert!(naga::front::wgsl::parse_str(&bare).is_err(), "the shader compiles without the prelude");
    for line in prelude().lines().filter(|l| l.starts_with("const ")) {
        let name = line["const ".len()..].split(':').next().unwrap_or_default();
        assert!(!bare.contains(&format!("const {name}")), "{name} is defined in WGSL too");
    }
    // The compute entry point's workgroup size is the Rust constant.
    let module = validate("raycast", &raycast_source()).unwrap();
    let main = module.entry_points.iter().find(|e| e.name == "main").expect("entry point main");
    assert_eq!(main.workgroup_size, [WORKGROUP_SIZE, WORKGROUP_SIZE, 1]);
}

#[test]
fn a_broken_shader_is_reported() {
    // The check itself can fail: a type error in an otherwise valid source is caught.
    let broken = raycast_source().replace("let v000 = voxel(b);", "let v000: u32 = voxel(b);");
    assert_ne!(broken, raycast_source());
    assert!(validate("broken", &broken).is_err());
}

/// `(name, offset)` of the named fields of `FrameUniforms`.
macro_rules! offsets {
    ($($f:ident),* $(,)?) => { vec![$((stringify!($f), offset_of!(FrameUniforms, $f))),*] };
}

#[test]
fn frame_uniforms_match_the_wgsl_struct_member_by_member() {
    let module = validate("raycast", &raycast_source()).unwrap();
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    let (handle, ty) =
        module.types.iter().find(|(_, t)| t.name.as_deref() == Some("Frame")).expect("struct Frame");
    let naga::TypeInner::Struct { members, span } = &ty.inner else { panic!("Frame is not a struct") };
    assert_eq!(*span as usize, size_of::<FrameUniforms>(), "struct size");
    assert_eq!(layouter[handle].size as usize, size_of::<FrameUniforms>());
    let rust = offsets!(
        eye_index,
        forward_world,
        right_world,
        up_world,
        forward_index,
        right_index,
        up_index,
        grad_to_world_x,
        grad_to_world_y,
        grad_to_world_z,
        to_light,
        box_max,
        background,
        material,
        iso_color,
        occupied_lo,
        occupied_hi,
        illum_scale,
        illum_dims,
        width,
        height,
        row0,
        rows,
        skip,
        ortho,
        grid_x,
        grid_y,
        grid_z,
        fine_word_offset,
        fine_x,
        fine_y,
        fine_z,
        raw_round,
        dt,
        step_vox,
        ert,
        raw_iso,
        iso_sign,
        raw_scale,
        lut_raw_min,
        lut_scale,
        clip_count,
        clip_planes,
    );
    let wgsl: Vec<(&str, usize)> = members
        .iter()
        .filter_map(|m| m.name.as_deref().filter(|n| !n.starts_with('_')).map(|n| (n, m.offset as usize)))
        .collect();
    assert_eq!(wgsl, rust, "WGSL members (left) and Rust fields (right) differ in name, order or offset");
}

// ---- The multiresolution caster (src/multires.wgsl) ----

use lumivol_gpu::multires::{multires_source, MultiresUniforms, MULTIRES_FILES};

#[test]
fn the_multires_shader_validates_and_uses_the_prelude() {
    let module = validate("multires", &multires_source()).unwrap_or_else(|r| panic!("{r}"));
    let main = module.entry_points.iter().find(|e| e.name == "main").expect("entry point main");
    assert_eq!(main.workgroup_size, [WORKGROUP_SIZE, WORKGROUP_SIZE, 1]);
    let bare: String = MULTIRES_FILES.iter().map(|(_, text)| *text).collect();
    assert!(naga::front::wgsl::parse_str(&bare).is_err(), "the shader compiles without the prelude");
    for line in prelude().lines().filter(|l| l.starts_with("const ")) {
        let name = line["const ".len()..].split(':').next().unwrap_or_default();
        assert!(!bare.contains(&format!("const {name}")), "{name} is defined in WGSL too");
    }
    // The CPU sampler's and ray caster's functions are there under their names.
    for f in [
        "block_of",
        "level_of",
        "sample",
        "sample_multires",
        "sample_block",
        "gradient",
        "march_dvr",
        "march_iso",
        "march_mip",
        "shade",
        "block_exit",
        "stride",
    ] {
        assert!(module.functions.iter().any(|(_, g)| g.name.as_deref() == Some(f)), "no fn {f}");
    }
}

#[test]
fn multires_uniforms_match_the_wgsl_struct_member_by_member() {
    let module = validate("multires", &multires_source()).unwrap();
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    let (handle, ty) =
        module.types.iter().find(|(_, t)| t.name.as_deref() == Some("Multires")).expect("struct Multires");
    let naga::TypeInner::Struct { members, span } = &ty.inner else { panic!("Multires is not a struct") };
    assert_eq!(*span as usize, size_of::<MultiresUniforms>(), "struct size");
    assert_eq!(layouter[handle].size as usize, size_of::<MultiresUniforms>());
    let rust = vec![
        ("dims", offset_of!(MultiresUniforms, dims)),
        ("grid", offset_of!(MultiresUniforms, grid)),
        ("interblock", offset_of!(MultiresUniforms, interblock)),
        ("adaptive", offset_of!(MultiresUniforms, adaptive)),
        ("page_shift", offset_of!(MultiresUniforms, page_shift)),
    ];
    let wgsl: Vec<(&str, usize)> = members
        .iter()
        .filter_map(|m| m.name.as_deref().filter(|n| !n.starts_with('_')).map(|n| (n, m.offset as usize)))
        .collect();
    assert_eq!(wgsl, rust);
}

// ---- The LAO pass (src/illum/lao.wgsl) ----

use lumivol_gpu::illum::glp::{self as gpu_glp, GlpUniforms, GLP_FILES, GLP_WORKGROUP};
use lumivol_gpu::illum::lao::{self as gpu_lao, LaoUniforms, LAO_FILES, LAO_WORKGROUP};

#[test]
fn the_lao_shader_validates_and_uses_its_prelude() {
    let source = gpu_lao::lao_source();
    let module = validate("illum/lao", &source).unwrap_or_else(|r| panic!("{r}"));
    // Every .wgsl file in src/illum/ is part of the module.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/illum");
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "wgsl") {
            let file = path.file_name().unwrap().to_string_lossy().into_owned();
            let resident = resident::sources();
            assert!(
                LAO_FILES.iter().chain(&GLP_FILES).any(|(n, _)| *n == file)
                    || resident.iter().any(|m| m.files.iter().any(|(n, _)| *n == file)),
                "illum/{file} is in no module"
            );
        }
    }
    // Without the prelude it must not compile, and it redefines none of its constants.
    let bare: String = LAO_FILES.iter().map(|(_, t)| *t).collect();
    assert!(naga::front::wgsl::parse_str(&bare).is_err(), "lao.wgsl compiles without the prelude");
    for line in gpu_lao::prelude().lines().filter(|l| l.starts_with("const ")) {
        let name = line["const ".len()..].split(':').next().unwrap_or_default();
        assert!(!bare.contains(&format!("const {name}")), "{name} is defined in WGSL too");
    }
    let main = module.entry_points.iter().find(|e| e.name == "main").expect("entry point main");
    assert_eq!(main.workgroup_size, LAO_WORKGROUP);
    // The check can fail: a type error is caught.
    let broken = source.replace("let v000 = voxel(c);", "let v000: u32 = voxel(c);");
    assert_ne!(broken, source);
    assert!(validate("broken lao", &broken).is_err());
}

/// `(name, offset)` of the named fields of `LaoUniforms`.
macro_rules! lao_offsets {
    ($($f:ident),* $(,)?) => { vec![$((stringify!($f), offset_of!(LaoUniforms, $f))),*] };
}

#[test]
fn lao_uniforms_match_the_wgsl_struct_member_by_member() {
    let module = validate("illum/lao", &gpu_lao::lao_source()).unwrap();
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    let (handle, ty) =
        module.types.iter().find(|(_, t)| t.name.as_deref() == Some("LaoFrame")).expect("struct LaoFrame");
    let naga::TypeInner::Struct { members, span } = &ty.inner else { panic!("LaoFrame is not a struct") };
    assert_eq!(*span as usize, size_of::<LaoUniforms>(), "struct size");
    assert_eq!(layouter[handle].size as usize, size_of::<LaoUniforms>());
    let rust = lao_offsets!(
        data_max,
        grid_scale,
        dims_x,
        dims_y,
        z0,
        slices,
        directions,
        samples,
        raw_round,
        clip_count,
        raw_scale,
        lut_raw_min,
        lut_scale,
        lut_top,
        inv_m,
        fine_x,
        fine_y,
        fine_z,
        clip_planes,
    );
    let wgsl: Vec<(&str, usize)> = members
        .iter()
        .filter_map(|m| m.name.as_deref().filter(|n| !n.starts_with('_')).map(|n| (n, m.offset as usize)))
        .collect();
    assert_eq!(wgsl, rust, "WGSL members (left) and Rust fields (right) differ in name, order or offset");
}

// ---- The GLP pass (src/illum/glp.wgsl) ----

#[test]
fn the_glp_shader_validates_and_uses_its_prelude() {
    let source = gpu_glp::glp_source();
    let module = validate("illum/glp", &source).unwrap_or_else(|r| panic!("{r}"));
    // Without the prelude it must not compile, and it redefines none of its constants.
    let bare: String = GLP_FILES.iter().map(|(_, t)| *t).collect();
    assert!(naga::front::wgsl::parse_str(&bare).is_err(), "glp.wgsl compiles without the prelude");
    for line in gpu_glp::prelude().lines().filter(|l| l.starts_with("const ")) {
        let name = line["const ".len()..].split(':').next().unwrap_or_default();
        assert!(!bare.contains(&format!("const {name}")), "{name} is defined in WGSL too");
    }
    // Three entry points, each with the Rust workgroup size.
    for name in ["local_integration_main", "direct_light_main", "scattering_main"] {
        let e = module.entry_points.iter().find(|e| e.name == name).unwrap_or_else(|| panic!("entry {name}"));
        assert_eq!(e.workgroup_size, GLP_WORKGROUP, "{name}");
    }
    // The check can fail: a type error is caught.
    let broken = source
        .replace("let d = local * global_attenuation(x);", "let d: u32 = local * global_attenuation(x);");
    assert_ne!(broken, source);
    assert!(validate("broken glp", &broken).is_err());
}

/// `(name, offset)` of the named fields of `GlpUniforms`.
macro_rules! glp_offsets {
    ($($f:ident),* $(,)?) => { vec![$((stringify!($f), offset_of!(GlpUniforms, $f))),*] };
}

#[test]
fn glp_uniforms_match_the_wgsl_struct_member_by_member() {
    let module = validate("illum/glp", &gpu_glp::glp_source()).unwrap();
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    let (handle, ty) =
        module.types.iter().find(|(_, t)| t.name.as_deref() == Some("GlpFrame")).expect("struct GlpFrame");
    let naga::TypeInner::Struct { members, span } = &ty.inner else { panic!("GlpFrame is not a struct") };
    assert_eq!(*span as usize, size_of::<GlpUniforms>(), "struct size");
    assert_eq!(layouter[handle].size as usize, size_of::<GlpUniforms>());
    let rust = glp_offsets!(
        data_max,
        grid_scale,
        light_max,
        toward,
        radiance,
        i2r_x,
        i2r_y,
        i2r_z,
        dims_x,
        dims_y,
        z0,
        slices,
        kind,
        samples,
        raw_round,
        scatter_directions,
        scatter_samples,
        fine_x,
        fine_y,
        sat_offset,
        bricks_x,
        bricks_y,
        bricks_z,
        clip_count,
        segment,
        step,
        raw_scale,
        lut_raw_min,
        lut_scale,
        lut_top,
        scatter_bias,
        scatter_norm,
        clip_planes,
    );
    let wgsl: Vec<(&str, usize)> = members
        .iter()
        .filter_map(|m| m.name.as_deref().filter(|n| !n.starts_with('_')).map(|n| (n, m.offset as usize)))
        .collect();
    assert_eq!(wgsl, rust, "WGSL members (left) and Rust fields (right) differ in name, order or offset");
}

// ---- The shaders that keep illumination volumes on the device (src/illum/resident.rs) ----

use lumivol_gpu::illum::resident::{
    self, AmbientUniforms, EstimateUniforms, InterleaveUniforms, RESIDENT_WORKGROUP,
};

#[test]
fn the_resident_shaders_validate_and_use_their_prelude() {
    for resident::ResidentModule { name, entry, files, source } in resident::sources() {
        let module = validate(name, &source).unwrap_or_else(|r| panic!("{r}"));
        // Without the prelude it must not compile, and it redefines none of its constants.
        let bare: String = files.iter().map(|(_, t)| *t).collect();
        assert!(naga::front::wgsl::parse_str(&bare).is_err(), "{name} compiles without the prelude");
        for line in resident::prelude().lines().filter(|l| l.starts_with("const ")) {
            let c = line["const ".len()..].split(':').next().unwrap_or_default();
            assert!(!bare.contains(&format!("const {c}")), "{c} is defined in {name} too");
        }
        let e =
            module.entry_points.iter().find(|e| e.name == entry).unwrap_or_else(|| panic!("{name}: {entry}"));
        assert_eq!(e.workgroup_size, RESIDENT_WORKGROUP, "{name}");
    }
    // The check can fail: a type error is caught.
    let source = resident::sources().into_iter().find(|m| m.name == "ambient").unwrap().source;
    let broken = source.replace("let w = wx * wy * wz;", "let w: u32 = wx * wy * wz;");
    assert_ne!(broken, source);
    assert!(validate("broken ambient", &broken).is_err());
}

/// Checks that the WGSL struct `wgsl_name` of module `module` has the size `size` and the
/// named members at `rust` offsets.
fn check_struct(module: &str, wgsl_name: &str, size: usize, rust: Vec<(&str, usize)>) {
    let source = resident::sources().into_iter().find(|m| m.name == module).unwrap().source;
    let module = validate(module, &source).unwrap();
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap();
    let (handle, ty) =
        module.types.iter().find(|(_, t)| t.name.as_deref() == Some(wgsl_name)).expect(wgsl_name);
    let naga::TypeInner::Struct { members, span } = &ty.inner else { panic!("{wgsl_name} is not a struct") };
    assert_eq!(*span as usize, size, "{wgsl_name} size");
    assert_eq!(layouter[handle].size as usize, size);
    let wgsl: Vec<(&str, usize)> = members
        .iter()
        .filter_map(|m| m.name.as_deref().filter(|n| !n.starts_with('_')).map(|n| (n, m.offset as usize)))
        .collect();
    assert_eq!(wgsl, rust, "{wgsl_name}: WGSL members (left) and Rust fields (right) differ");
}

#[test]
fn resident_uniforms_match_the_wgsl_structs_member_by_member() {
    check_struct(
        "lao_estimate",
        "EstimateFrame",
        size_of::<EstimateUniforms>(),
        vec![
            ("dims", offset_of!(EstimateUniforms, dims)),
            ("offset", offset_of!(EstimateUniforms, offset)),
            ("scale", offset_of!(EstimateUniforms, scale)),
        ],
    );
    check_struct(
        "glp_interleave",
        "InterleaveFrame",
        size_of::<InterleaveUniforms>(),
        vec![("dims", offset_of!(InterleaveUniforms, dims))],
    );
    macro_rules! amb {
        ($($f:ident),* $(,)?) => { vec![$((stringify!($f), offset_of!(AmbientUniforms, $f))),*] };
    }
    check_struct(
        "ambient",
        "AmbientFrame",
        size_of::<AmbientUniforms>(),
        amb!(
            to_ambient_x,
            to_ambient_y,
            to_ambient_z,
            to_ambient_o,
            dims_x,
            dims_y,
            dims_z,
            mode,
            ambient_x,
            ambient_y,
            ambient_z
        ),
    );
}
