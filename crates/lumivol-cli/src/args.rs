//! The flags as the user writes them (no I/O here); `resolve` in the commands turns them into
//! the library's configuration.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// lumivol: volume rendering with advanced illumination, on the CPU (and GPU).
#[derive(Debug, Parser)]
#[command(name = "lumivol", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Render a volume (or a built-in one) to a PNG image.
    Render(Box<RenderArgs>),
    /// Print a volume's dimensions, type, spacing, orientation, value range and histogram.
    Info(InfoArgs),
    /// Compute an illumination volume and write it as NRRD, to inspect in other tools.
    Illum(IllumArgs),
    /// List the built-in transfer-function presets and volumes.
    Presets,
    /// Compare an image with a reference: RMSE, PSNR, SSIM, largest difference (one JSON line).
    Compare(CompareArgs),
    /// Open the interactive viewer on a volume, a built-in volume or a saved scene.
    View(crate::view::ViewArgs),
}

/// Where the volume comes from.
#[derive(Debug, Args, Clone)]
pub struct InputArgs {
    /// Volume file or DICOM directory (.nii, .nii.gz, .nrrd, .nhdr, .mhd, .mha, .vtk, .vti,
    /// .slc, DICOM). Without it, a built-in volume is rendered.
    pub input: Option<PathBuf>,
    /// Built-in volume when no INPUT is given: shepp-logan, marschner-lobb, ao-scene.
    #[arg(long, default_value = "shepp-logan")]
    pub builtin: String,
    /// Edge length of the built-in volume in voxels.
    #[arg(long, default_value_t = 128)]
    pub builtin_size: usize,
    /// Read INPUT as raw voxels with these dimensions, e.g. 256,256,128.
    #[arg(long, value_name = "X,Y,Z")]
    pub raw_dims: Option<String>,
    /// Voxel type of a raw file: u8, i8, u16, i16, u32, i32, f32, f64.
    #[arg(long, default_value = "u8")]
    pub raw_type: String,
    /// Voxel spacing of a raw file.
    #[arg(long, value_name = "X,Y,Z", default_value = "1,1,1")]
    pub raw_spacing: String,
    /// A raw file is big-endian.
    #[arg(long)]
    pub raw_big_endian: bool,
    /// Bytes to skip at the start of a raw file.
    #[arg(long, default_value_t = 0)]
    pub raw_header_bytes: u64,
    /// Refuse volumes with more voxels than this (protects against hostile headers).
    #[arg(long, default_value_t = 1usize << 31)]
    pub max_voxels: usize,
}

/// The transfer function, from a file or a built-in preset.
#[derive(Debug, Args, Clone)]
pub struct TfArgs {
    /// Transfer function: our JSON or a ParaView preset JSON.
    #[arg(long, conflicts_with = "preset")]
    pub tf: Option<PathBuf>,
    /// Built-in transfer function (see `lumivol presets`); default: `auto`, or the built-in
    /// volume's own.
    #[arg(long)]
    pub preset: Option<String>,
}

/// Resolution of an illumination volume relative to the data.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum ResolutionArg {
    /// One voxel per data voxel.
    Full,
    /// Half the voxels along each axis.
    Half,
    /// A quarter along each axis.
    Quarter,
}

/// Local ambient occlusion (Hernell et al. 2007) parameters; the defaults are the library's.
#[derive(Debug, Args, Clone)]
pub struct LaoArgs {
    /// LAO: number of directions K, spread evenly over the sphere.
    #[arg(long, default_value_t = 16, value_name = "K")]
    pub lao_directions: usize,
    /// LAO: radius R of the neighbourhood, in voxels (of the smallest spacing).
    #[arg(long, default_value_t = 16.0, value_name = "R")]
    pub lao_radius: f64,
    /// LAO: samples M per direction.
    #[arg(long, default_value_t = 16, value_name = "M")]
    pub lao_samples: usize,
    /// LAO: start offset a in voxels, which keeps a point from occluding itself.
    #[arg(long, default_value_t = 1.0, value_name = "A")]
    pub lao_offset: f64,
    /// LAO: bias added to the ambient light everywhere.
    #[arg(long, default_value_t = 0.0, value_name = "B")]
    pub lao_bias: f64,
    /// LAO: resolution of the LAO volume.
    #[arg(long, value_enum, default_value = "half")]
    pub lao_resolution: ResolutionArg,
    /// LAO: ignore the transfer function's emission (no light from luminous tissue).
    #[arg(long)]
    pub no_emission: bool,
}

/// Rendering mode.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum ModeArg {
    /// Direct volume rendering.
    Dvr,
    /// Isosurface at --iso.
    Iso,
    /// Maximum intensity projection.
    Mip,
}

/// Shading.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum ShadingArg {
    /// τ's colour only.
    None,
    /// Gradient Blinn-Phong.
    Phong,
    /// Local ambient occlusion alone (computed first with the --lao-* flags).
    Lao,
    /// Local ambient occlusion times diffuse shading.
    LaoDiffuse,
    /// Local ambient occlusion as the ambient term of Blinn-Phong.
    LaoPhong,
    /// Vicinity shading (Stewart 2003), isosurfaces only: c·V.
    Vicinity,
    /// Vicinity shading times diffuse, isosurfaces only.
    VicinityDiffuse,
    /// The Monte Carlo ground truth: ambient light over all directions within --lao-radius
    /// (and exact shadows of a --light X,Y,Z), --spp samples per view sample. Slow; CPU only.
    Reference,
}

/// Which renderer runs the frame.
#[derive(Debug, Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum BackendArg {
    /// A hardware GPU when wgpu finds one, else the CPU path (says which it chose).
    Auto,
    /// The CPU reference path.
    Cpu,
    /// The wgpu path on whatever adapter wgpu finds (a software one too).
    Gpu,
}

/// `lumivol render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// The volume.
    #[command(flatten)]
    pub input: InputArgs,
    /// Output PNG.
    #[arg(short, long, default_value = "lumivol.png")]
    pub out: PathBuf,
    /// Render a scene saved by the viewer (its volume, τ, camera, parameters, technique);
    /// only --out and --backend apply then.
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// The transfer function.
    #[command(flatten)]
    pub tf: TfArgs,
    /// Image size.
    #[arg(long, default_value = "512x512", value_name = "WxH")]
    pub size: String,
    /// Camera azimuth in degrees (VTK convention: eye at c + d·(sin az·cos el, −cos az·cos el, sin el)).
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    pub azimuth: f64,
    /// Camera elevation in degrees.
    #[arg(long, default_value_t = 20.0, allow_negative_numbers = true)]
    pub elevation: f64,
    /// Eye distance from the volume's centre in world units (default: the volume fits the view).
    #[arg(long)]
    pub distance: Option<f64>,
    /// Vertical field of view in degrees.
    #[arg(long, default_value_t = 30.0)]
    pub fov: f64,
    /// Orthographic projection.
    #[arg(long)]
    pub ortho: bool,
    /// Step along the ray in voxels (of the smallest spacing).
    #[arg(long, default_value_t = 0.5)]
    pub step: f64,
    /// Rendering mode.
    #[arg(long, value_enum, default_value = "dvr")]
    pub mode: ModeArg,
    /// Iso-value in data units (e.g. HU) for --mode iso; default: where τ's opacity starts.
    #[arg(long, allow_negative_numbers = true)]
    pub iso: Option<f64>,
    /// Shading.
    #[arg(long, value_enum, default_value = "phong")]
    pub shading: ShadingArg,
    /// Local ambient occlusion, for the lao shadings.
    #[command(flatten)]
    pub lao: LaoArgs,
    /// Directions of vicinity shading (even; the paper used 312 and 1272).
    #[arg(long, default_value_t = 312)]
    pub vicinity_directions: usize,
    /// Vicinity radius in voxels: an occluder this far or farther lets the full light through.
    #[arg(long, default_value_t = 16.0)]
    pub vicinity_radius: f64,
    /// Monte Carlo samples per view sample for --shading reference.
    #[arg(long, default_value_t = 16)]
    pub spp: u32,
    /// Seed of --shading reference's random numbers.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The renderer: auto, cpu or gpu.
    #[arg(long, value_enum, default_value = "auto")]
    pub backend: BackendArg,
    /// Light: `headlight` or a direction toward the light, X,Y,Z in world (LPS) axes.
    #[arg(long, default_value = "headlight")]
    pub light: String,
    /// Background colour R,G,B in 0..1.
    #[arg(long, default_value = "0,0,0")]
    pub background: String,
    /// Turn empty-space skipping off (for comparisons; the picture is the same).
    #[arg(long)]
    pub no_skip: bool,
    /// Print a JSON line with the time of each stage.
    #[arg(long)]
    pub timings: bool,
    /// Render this many frames (camera unchanged) and report each frame's time.
    #[arg(long, default_value_t = 1)]
    pub repeat: usize,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// `lumivol illum`.
#[derive(Debug, Args)]
pub struct IllumArgs {
    /// The illumination pass.
    #[command(subcommand)]
    pub pass: IllumPass,
}

/// Illumination passes.
#[derive(Debug, Subcommand)]
pub enum IllumPass {
    /// Local ambient occlusion (Hernell et al. 2007): the ambient light I(x) per voxel.
    Lao(Box<IllumLaoArgs>),
}

/// `lumivol illum lao`.
#[derive(Debug, Args)]
pub struct IllumLaoArgs {
    /// The volume.
    #[command(flatten)]
    pub input: InputArgs,
    /// Output NRRD (f32, the data's world geometry).
    #[arg(short, long, default_value = "lao.nrrd")]
    pub out: PathBuf,
    /// Compress the NRRD with gzip.
    #[arg(long)]
    pub gzip: bool,
    /// The transfer function.
    #[command(flatten)]
    pub tf: TfArgs,
    /// The LAO parameters.
    #[command(flatten)]
    pub lao: LaoArgs,
    /// Print a JSON line with the time and the volume's size and range.
    #[arg(long)]
    pub timings: bool,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
}

/// `lumivol compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// The image (PNG).
    pub image: PathBuf,
    /// The reference (PNG of the same size).
    pub reference: PathBuf,
    /// Write |image − reference| here (PNG), scaled by --gain.
    #[arg(long)]
    pub diff: Option<PathBuf>,
    /// Scale of the difference image.
    #[arg(long, default_value_t = 4.0)]
    pub gain: f32,
}

/// `lumivol info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    /// The volume.
    #[command(flatten)]
    pub input: InputArgs,
    /// Histogram bins to summarise.
    #[arg(long, default_value_t = 32)]
    pub bins: usize,
}
