//! The flags as the user writes them (no I/O here); `resolve` in the commands turns them into
//! the library's configuration.

use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::{Args, Parser, Subcommand};
use lumivol_core::illum::dao::Falloff;
use lumivol_core::illum::Resolution;
use lumivol_core::multires::{BlockSize, Interblock, LodIllum};
use lumivol_core::render::{Gradient, Mode, Shading};
use lumivol_engine::BackendRequest;
use std::path::PathBuf;
use std::str::FromStr;

/// A flag's parser over a core type's names (`NAMES`, `FromStr`): `--help` lists them, and a
/// wrong one is refused with the list.
macro_rules! names {
    ($t:ty) => {
        PossibleValuesParser::new(<$t>::NAMES).try_map(|s| <$t>::from_str(&s))
    };
}

/// `--shading`: a shading model of the ray caster, or the Monte Carlo reference renderer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShadingFlag {
    /// A shading model ([`Shading`]'s names).
    Model(Shading),
    /// `reference`: the Monte Carlo ground truth (its own renderer, on the CPU).
    Reference,
}

impl FromStr for ShadingFlag {
    type Err = lumivol_core::CoreError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "reference" => Ok(ShadingFlag::Reference),
            s => s.parse().map(ShadingFlag::Model),
        }
    }
}

/// `--shading`'s parser: the shading models' names and `reference`.
fn shading_flag() -> impl TypedValueParser<Value = ShadingFlag> {
    PossibleValuesParser::new(Shading::NAMES.iter().copied().chain(["reference"]))
        .try_map(|s| ShadingFlag::from_str(&s))
}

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
    /// Print a volume's dimensions, type, spacing, orientation, value range and histogram
    /// (for an OME-Zarr store also its levels, chunks, codecs, sizes and transforms).
    Info(InfoArgs),
    /// Write a volume (any format lumivol reads) as a multiscale OME-Zarr store.
    Convert(ConvertArgs),
    /// Compute an illumination volume and write it as NRRD, to inspect in other tools.
    Illum(IllumArgs),
    /// Render a turntable (the camera orbits the volume) or a flight through key-framed
    /// scenes to MP4 (with ffmpeg), GIF, animated PNG or a folder of PNG frames; the
    /// illumination is computed once, every frame equals `lumivol render` of its camera.
    Animate(Box<AnimateArgs>),
    /// List the built-in transfer-function presets and volumes.
    Presets,
    /// Compare an image with a reference: RMSE, PSNR, SSIM, largest difference (one JSON line).
    Compare(CompareArgs),
    /// Open the interactive viewer on a volume, a built-in volume or a saved scene.
    View(ViewArgs),
}

/// Where the volume comes from.
#[derive(Debug, Args, Clone)]
pub struct InputArgs {
    /// Volume file, DICOM directory or OME-Zarr store (.nii, .nii.gz, .nrrd, .nhdr, .mhd, .mha,
    /// .vtk, .vti, .slc, DICOM, .zarr). Without it, a built-in volume is rendered.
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
    /// Read a header's detached data file (NRRD `data file`, MetaImage `ElementDataFile`) even
    /// when it is an absolute path or lies outside the header's folder (refused by default, so
    /// that an uploaded header cannot make lumivol read other files).
    #[arg(long)]
    pub allow_data_outside: bool,
    /// The OME-Zarr pyramid level to read (0: full resolution).
    #[arg(long, default_value_t = 0)]
    pub level: usize,
    /// The channel of an OME-Zarr store with a channel axis (default 0).
    #[arg(long)]
    pub channel: Option<usize>,
    /// The time point of an OME-Zarr store with a time axis (default 0).
    #[arg(long)]
    pub time: Option<usize>,
    /// Refuse an OME-Zarr store with missing chunks (by default they read as its fill value,
    /// with a warning).
    #[arg(long)]
    pub strict_chunks: bool,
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
    #[arg(long, value_parser = names!(Resolution), default_value = "half")]
    pub lao_resolution: Resolution,
    /// LAO: ignore the transfer function's emission (no light from luminous tissue).
    #[arg(long)]
    pub no_emission: bool,
    /// LAO: where the pass runs: auto (a hardware GPU when wgpu finds one, else the CPU's
    /// line sweep, which beats a software GPU by far), cpu or gpu (any adapter).
    #[arg(long, value_parser = names!(BackendRequest), default_value = "auto")]
    pub lao_backend: BackendRequest,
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
    /// Roll the camera by this many degrees about its view direction (counter-clockwise on
    /// screen for positive values): 180 shows upright a volume whose +z points down, such as
    /// a stack of slices from the top of the head down without orientation in its header.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub roll: f64,
    /// Orthographic projection.
    #[arg(long)]
    pub ortho: bool,
    /// Step along the ray in voxels (of the smallest spacing).
    #[arg(long, default_value_t = 0.5)]
    pub step: f64,
    /// Where shading takes its gradients: precomputed (a normal volume built once, 2 bytes a
    /// voxel; the default at full resolution) or central (differences of the reconstruction at
    /// every sample; a multiresolution frame's only way).
    #[arg(long, value_parser = names!(Gradient))]
    pub gradient: Option<Gradient>,
    /// Rendering mode: direct volume rendering, isosurface at --iso, maximum intensity
    /// projection.
    #[arg(long, value_parser = names!(Mode), default_value = "dvr")]
    pub mode: Mode,
    /// Iso-value in data units (e.g. HU) for --mode iso; default: where τ's opacity starts.
    #[arg(long, allow_negative_numbers = true)]
    pub iso: Option<f64>,
    /// Shading: none (τ's colour), phong (gradient Blinn-Phong), lao / lao-diffuse /
    /// lao-phong (local ambient occlusion alone, times diffuse, as Phong's ambient: the --lao-*
    /// flags), vicinity / vicinity-diffuse (isosurfaces only: --vicinity-*), glp (global +
    /// ambient: the --glp-* lights' shadowed and scattered light, the --lao-* ambient), dao
    /// (dynamic ambient occlusion with colour bleeding: --dao-*), reference (the Monte Carlo
    /// ground truth: ambient light within --lao-radius and exact shadows of a --light X,Y,Z,
    /// --spp samples per view sample; slow, CPU only).
    #[arg(long, value_parser = shading_flag(), default_value = "phong")]
    pub shading: ShadingFlag,
    /// Local ambient occlusion, for the lao shadings.
    #[command(flatten)]
    pub lao: LaoArgs,
    /// Vicinity shading, for the vicinity shadings.
    #[command(flatten)]
    pub vicinity: VicinityArgs,
    /// Global light propagation, for the glp shading.
    #[command(flatten)]
    pub glp: GlpArgs,
    /// Dynamic ambient occlusion, for the dao shading.
    #[command(flatten)]
    pub dao: DaoArgs,
    /// Multiresolution rendering.
    #[command(flatten)]
    pub lod: LodArgs,
    /// Volumes larger than memory.
    #[command(flatten)]
    pub stream: StreamArgs,
    /// Monte Carlo samples per view sample for --shading reference.
    #[arg(long, default_value_t = 16)]
    pub spp: u32,
    /// --shading reference: refine progressively in this many passes of --spp samples each
    /// (independent seeds, averaged), writing the picture so far after every pass.
    #[arg(long, default_value_t = 1, value_name = "P")]
    pub passes: u32,
    /// Seed of --shading reference's random numbers.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// --shading reference: the weight w of its ambient term, L = c·(w·I_amb + Σ I_0·T); 0.2
    /// (the material's k_a) matches what --shading glp computes with a light of intensity
    /// 1/0.7 (k_d).
    #[arg(long, default_value_t = 1.0, value_name = "W")]
    pub ref_ambient_weight: f64,
    /// The renderer: auto (a hardware GPU when wgpu finds one, else the CPU: the run's last
    /// line says which and why), cpu, or gpu (any adapter, a software one too).
    #[arg(long, value_parser = names!(BackendRequest), default_value = "auto")]
    pub backend: BackendRequest,
    /// Light: `headlight` or a direction toward the light, X,Y,Z in world (LPS) axes.
    #[arg(long, default_value = "headlight")]
    pub light: String,
    /// Background colour R,G,B in 0..1.
    #[arg(long, default_value = "0,0,0")]
    pub background: String,
    /// A clipping plane NX,NY,NZ,D in world (LPS) millimetres, keeping the points x with
    /// n·x ≤ D (repeatable: what every plane keeps is kept). The ray caster and every
    /// illumination pass see only the kept part, so a cut surface is lit and shadowed as if
    /// the removed part were gone.
    #[arg(long = "clip", value_name = "NX,NY,NZ,D", allow_hyphen_values = true)]
    pub clip: Vec<String>,
    /// A crop box X0,Y0,Z0,X1,Y1,Z1 in world (LPS) millimetres: keeps its inside (with the
    /// --clip planes, at most 16 half-spaces in all, the box counting 6).
    #[arg(long, value_name = "X0,Y0,Z0,X1,Y1,Z1", allow_hyphen_values = true)]
    pub crop: Option<String>,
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
    /// Also render the same view with this local shading (`none` or `phong`) and write both
    /// side by side, `--shading` on the left: e.g. `--shading glp --beside phong` compares
    /// global light with plain gradient shading in one picture. The Phong light is `--light`,
    /// or, left at `headlight` beside GLP, the direction of the first `--glp-light`.
    #[arg(long, value_parser = names!(Shading))]
    pub beside: Option<Shading>,
}

/// `lumivol animate`: every `render` flag for the first frame and the look, plus the path.
#[derive(Debug, Args)]
pub struct AnimateArgs {
    /// The first frame and everything but the camera path (`--out`: .mp4, .gif, .png for an
    /// animated PNG, or a folder/ for numbered PNG frames; default lumivol.gif).
    #[command(flatten)]
    pub render: RenderArgs,
    /// Frames in the animation.
    #[arg(long, default_value_t = 72)]
    pub frames: usize,
    /// Frames per second of the movie.
    #[arg(long, default_value_t = 24.0)]
    pub fps: f64,
    /// Degrees the camera turns over the animation, from --azimuth/--elevation (or the
    /// scene's camera); 360, a full turn, loops without repeating a frame. Negative: the other way.
    #[arg(long, default_value_t = 360.0, allow_negative_numbers = true, value_name = "DEG")]
    pub orbit: f64,
    /// The angle that turns: azimuth (about the up axis, a turntable) or elevation (over the top).
    #[arg(long, value_parser = ["azimuth", "elevation"], default_value = "azimuth")]
    pub orbit_axis: String,
    /// A flight instead of an orbit: scene files (saved by the viewer or written by hand) whose
    /// cameras the frames pass through in order, evenly spaced, first and last included;
    /// everything else comes from the first scene and must be the same in all.
    #[arg(long, num_args = 2.., value_name = "SCENE", conflicts_with = "scene")]
    pub keys: Vec<PathBuf>,
}

/// Multiresolution rendering (Ljung et al.): flat blocks at a level of detail chosen per block
/// from τ under a memory budget.
#[derive(Debug, Args, Clone, Default)]
pub struct LodArgs {
    /// Render from the multiresolution volume, its selected blocks in at most this much
    /// memory (4-byte samples), e.g. 256MiB, 1.5GB: blocks τ makes transparent take nothing,
    /// the others get the level whose colour error τ makes smallest per byte.
    #[arg(long, value_name = "SIZE", conflicts_with = "lod_ratio")]
    pub lod_budget: Option<String>,
    /// Render from the multiresolution volume at this data reduction, e.g. 8 for 8:1 (the
    /// full-resolution samples over the resident ones; 1 keeps every non-empty block whole).
    #[arg(long, value_name = "R")]
    pub lod_ratio: Option<f64>,
    /// Voxels per block edge of the multiresolution volume: 8, 16 (default) or 32.
    #[arg(long, value_parser = names!(BlockSize), value_name = "B")]
    pub lod_block: Option<BlockSize>,
    /// Sampling between blocks of different levels: blend (Ljung's interblock interpolation,
    /// no seams; default), baked (the blend baked into each block's border when it is packed:
    /// one lookup a sample, continuous across faces, within the bilinear error along them) or
    /// padded (nearest block with a border of its neighbours' samples: seams where levels
    /// differ, for comparison).
    #[arg(long, value_parser = names!(Interblock))]
    pub interblock: Option<Interblock>,
    /// Keep the frame's step in every block instead of stepping 2ˡ times farther in blocks at
    /// level l (adaptive sampling, the default).
    #[arg(long)]
    pub lod_fixed_step: bool,
    /// Colour each sample by its block's level (level 0, full resolution, red; then yellow,
    /// green, cyan, blue, magenta) at its shaded brightness, to see where the budget went.
    /// Drawn on the CPU.
    #[arg(long)]
    pub lod_overlay: bool,
    /// Where a multiresolution frame's LAO runs: full (the full-resolution pass, default) or
    /// blocks (on the selected blocks at their levels, no full-resolution pass; CPU frames).
    #[arg(long, value_parser = names!(LodIllum), value_name = "WHERE")]
    pub lod_illum: Option<LodIllum>,
}

/// Volumes larger than memory: an OME-Zarr store rendered out of core, its blocks read on
/// demand under a memory budget (the multiresolution frame's flags apply).
#[derive(Debug, Args, Clone)]
pub struct StreamArgs {
    /// Render the OME-Zarr store out of core: the picture starts from a coarse level of every
    /// block and refines with the blocks τ and the view need most, read on demand (any size).
    #[arg(long)]
    pub stream: bool,
    /// Memory the streamed blocks may take (the base level, the statistics and the block
    /// cache; the atlas of the selected blocks is at most the cache), e.g. 2GiB, 512MiB.
    #[arg(long, value_name = "SIZE", default_value = "2GiB")]
    pub memory: String,
    /// Also write the picture after each batch of blocks into this folder (frame-000.png,
    /// frame-001.png, …): the refinement as it happens. --out gets the complete picture.
    #[arg(long, value_name = "DIR")]
    pub progressive: Option<PathBuf>,
    /// Blocks read between two progressive pictures.
    #[arg(long, default_value_t = 2048, value_name = "N")]
    pub stream_batch: usize,
}

/// Vicinity shading's parameters (Stewart 2003).
#[derive(Debug, Args, Clone)]
pub struct VicinityArgs {
    /// Directions of vicinity shading (even; the paper used 312 and 1272).
    #[arg(long, default_value_t = 312)]
    pub vicinity_directions: usize,
    /// Vicinity radius in voxels: an occluder this far or farther lets the full light through.
    #[arg(long, default_value_t = 16.0)]
    pub vicinity_radius: f64,
}

/// Global light propagation's parameters (Hernell et al. 2008).
#[derive(Debug, Args, Clone)]
pub struct GlpArgs {
    /// A light: `dir:X,Y,Z` (toward the light, world LPS axes) or `point:X,Y,Z` (a world
    /// position), then optionally `:R,G,B` (colour) and `:I` (intensity I_0), e.g.
    /// `dir:1,-1,1:1,0.9,0.8:1.2`. Repeat for several lights. Default: one white light from
    /// above, `dir:0,0,1`.
    #[arg(long = "glp-light", value_name = "LIGHT")]
    pub glp_lights: Vec<String>,
    /// Segment length L in voxels: the light is integrated at full resolution over one
    /// segment, then chained through the light volume segment by segment.
    #[arg(long, default_value_t = 16.0, value_name = "L")]
    pub glp_segment: f64,
    /// Samples per segment M.
    #[arg(long, default_value_t = 16, value_name = "M")]
    pub glp_samples: usize,
    /// Resolution of the light volume.
    #[arg(long, value_parser = names!(Resolution), default_value = "half")]
    pub glp_resolution: Resolution,
    /// An explicit light-volume size X,Y,Z (replaces --glp-resolution), e.g. 64,64,64.
    #[arg(long, value_name = "X,Y,Z")]
    pub glp_size: Option<String>,
    /// First-order scattering: the radius R_Ω in voxels over which the direct light is
    /// gathered (translucency); 0 turns it off.
    #[arg(long, default_value_t = 0.0, value_name = "R")]
    pub glp_scatter_radius: f64,
    /// Scattering: I_bias added everywhere.
    #[arg(long, default_value_t = 0.0)]
    pub glp_scatter_bias: f64,
    /// Scattering: directions K.
    #[arg(long, default_value_t = 16)]
    pub glp_scatter_directions: usize,
    /// Scattering: samples per direction [default: one per light voxel, ⌈(R − 1)/h⌉ for light
    /// voxels h voxels long].
    #[arg(long)]
    pub glp_scatter_samples: Option<usize>,
    /// Global + ambient without the LAO term (I_a = 1: direct light and a constant ambient).
    #[arg(long)]
    pub glp_no_ambient: bool,
    /// Where the light pass runs: auto (a hardware GPU when wgpu finds one, else the CPU, which
    /// beats a software GPU), cpu or gpu (any adapter).
    #[arg(long, value_parser = names!(BackendRequest), default_value = "auto")]
    pub glp_backend: BackendRequest,
}

/// Dynamic ambient occlusion's parameters (Ropinski et al. 2008).
#[derive(Debug, Args, Clone)]
pub struct DaoArgs {
    /// r: the radius of the local histograms' sphere, in voxels.
    #[arg(long, default_value_t = 16.0, value_name = "R")]
    pub dao_radius: f64,
    /// b: histogram bits (2^b fine bins over the data's range).
    #[arg(long, default_value_t = 8, value_name = "B")]
    pub dao_bits: u32,
    /// j: packed bins (the value range split where the data has most voxels).
    #[arg(long, default_value_t = 16, value_name = "J")]
    pub dao_bins: usize,
    /// m: code words of the vector quantisation (clusters).
    #[arg(long, default_value_t = 2048, value_name = "M")]
    pub dao_words: usize,
    /// f_dist, the neighbours' weight by distance.
    #[arg(long, value_parser = names!(Falloff), default_value = "constant")]
    pub dao_falloff: Falloff,
    /// β: colour-bleeding strength (0: grey occlusion only). Not part of the cache key.
    #[arg(long, default_value_t = 1.0)]
    pub dao_bleeding: f64,
    /// The preprocessing cache file (default: $XDG_CACHE_HOME/lumivol or ~/.cache/lumivol,
    /// named by the data's checksum and the parameters); reused when its key matches.
    #[arg(long, value_name = "FILE")]
    pub dao_cache: Option<PathBuf>,
    /// Neither read nor write a cache file.
    #[arg(long)]
    pub no_dao_cache: bool,
}

/// What every `lumivol illum` pass writes and reports.
#[derive(Debug, Args)]
pub struct IllumOutArgs {
    /// Output NRRD (f32, the data's world geometry; a vector axis first when the volume has
    /// several channels).
    #[arg(short, long)]
    pub out: Option<PathBuf>,
    /// Compress the NRRD with gzip.
    #[arg(long)]
    pub gzip: bool,
    /// Print a JSON line with the time and the volume's size and range.
    #[arg(long)]
    pub timings: bool,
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
    /// Vicinity shading (Stewart 2003): the unoccluded fraction V(x) per voxel, for every
    /// iso-value at once (no transfer function).
    Vicinity(Box<IllumVicinityArgs>),
    /// Global light propagation (Hernell et al. 2008): the RGB light volume (shadowed direct
    /// light, plus first-order scattering with --glp-scatter-radius).
    Glp(Box<IllumGlpArgs>),
    /// Dynamic ambient occlusion (Ropinski et al. 2008): the ambient light colour I_rgb
    /// under τ (3 channels), or with --env the per-cluster [E_env, O_env] (4 channels), and the
    /// cluster ids with --ids.
    Dao(Box<IllumDaoArgs>),
}

/// `lumivol illum dao`.
#[derive(Debug, Args)]
pub struct IllumDaoArgs {
    /// The volume.
    #[command(flatten)]
    pub input: InputArgs,
    /// The transfer function.
    #[command(flatten)]
    pub tf: TfArgs,
    /// The DAO parameters.
    #[command(flatten)]
    pub dao: DaoArgs,
    /// Write [E_r, E_g, E_b, O_env] per voxel instead of I_rgb.
    #[arg(long)]
    pub env: bool,
    /// Also write the cluster ids (u16 NRRD) here.
    #[arg(long, value_name = "FILE")]
    pub ids: Option<PathBuf>,
    /// Output and reporting (default output: dao.nrrd).
    #[command(flatten)]
    pub out: IllumOutArgs,
}

/// `lumivol illum glp`.
#[derive(Debug, Args)]
pub struct IllumGlpArgs {
    /// The volume.
    #[command(flatten)]
    pub input: InputArgs,
    /// The transfer function.
    #[command(flatten)]
    pub tf: TfArgs,
    /// The light-propagation parameters.
    #[command(flatten)]
    pub glp: GlpArgs,
    /// Run the direct light on the multiresolution volume at this level of detail (each block
    /// at its level; one channel, written reconstructed at the voxels).
    #[command(flatten)]
    pub lod: LodArgs,
    /// Output and reporting (default output: glp.nrrd, 3 channels).
    #[command(flatten)]
    pub out: IllumOutArgs,
}

/// `lumivol illum vicinity`.
#[derive(Debug, Args)]
pub struct IllumVicinityArgs {
    /// The volume.
    #[command(flatten)]
    pub input: InputArgs,
    /// The vicinity parameters.
    #[command(flatten)]
    pub vicinity: VicinityArgs,
    /// Output and reporting (default output: vicinity.nrrd).
    #[command(flatten)]
    pub out: IllumOutArgs,
}

/// `lumivol illum lao`.
#[derive(Debug, Args)]
pub struct IllumLaoArgs {
    /// The volume.
    #[command(flatten)]
    pub input: InputArgs,
    /// The transfer function.
    #[command(flatten)]
    pub tf: TfArgs,
    /// The LAO parameters.
    #[command(flatten)]
    pub lao: LaoArgs,
    /// Run the pass on the multiresolution volume at this level of detail (each block at its
    /// level; the result is written reconstructed at the voxels).
    #[command(flatten)]
    pub lod: LodArgs,
    /// Output and reporting (default output: lao.nrrd).
    #[command(flatten)]
    pub out: IllumOutArgs,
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
    /// Also print the multiresolution volume's blocks per level under τ (the --preset /
    /// --tf flags) at the --lod-budget or --lod-ratio (default 8:1).
    #[arg(long)]
    pub lod: bool,
    /// The transfer function, for --lod.
    #[command(flatten)]
    pub tf: TfArgs,
    /// The level of detail, for --lod.
    #[command(flatten)]
    pub lod_args: LodArgs,
}

/// `lumivol convert`.
#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// The volume to convert (INPUT), and the store to write (OUTPUT, e.g. out.ome.zarr).
    #[command(flatten)]
    pub input: InputArgs,
    /// The OME-Zarr store to write (must not exist, or be an empty folder).
    #[arg(value_name = "OUTPUT")]
    pub output: Option<PathBuf>,
    /// OME-NGFF version: 0.5 (Zarr v3) or 0.4 (Zarr v2).
    #[arg(long, default_value = "0.5", value_parser = ["0.4", "0.5"])]
    pub ngff: String,
    /// Chunk edge in voxels.
    #[arg(long, default_value_t = 64)]
    pub chunk: usize,
    /// Shards of N³ chunks (NGFF 0.5 only).
    #[arg(long, value_name = "N")]
    pub shard: Option<usize>,
    /// zstd compression level, 1 to 22.
    #[arg(long, default_value_t = 3)]
    pub zstd_level: i32,
    /// Pyramid levels to write (default: halve until the coarsest fits one chunk).
    #[arg(long)]
    pub levels: Option<usize>,
}

/// `lumivol view`.
#[derive(Debug, Args)]
pub struct ViewArgs {
    /// Volume file or DICOM directory; without it (and without --scene) a built-in volume.
    pub input: Option<PathBuf>,
    /// Open a scene saved by the viewer (its volume, τ, camera and technique).
    #[arg(long, conflicts_with = "input")]
    pub scene: Option<PathBuf>,
    /// Built-in volume when no INPUT is given: shepp-logan, marschner-lobb, ao-scene.
    #[arg(long, default_value = "shepp-logan")]
    pub builtin: String,
    /// Edge length of the built-in volume in voxels.
    #[arg(long, default_value_t = 128)]
    pub builtin_size: usize,
    /// The renderer: auto (a hardware GPU when wgpu finds one, else the CPU), cpu or gpu (any
    /// adapter, a software one too).
    #[arg(long, value_parser = names!(BackendRequest), default_value = "auto")]
    pub backend: BackendRequest,
    /// Where the LAO refinement runs: auto (a hardware GPU when wgpu finds one, else the CPU's
    /// line sweep, which beats a software GPU by far), cpu or gpu (any adapter).
    #[arg(long, value_parser = names!(BackendRequest), default_value = "auto")]
    pub lao_backend: BackendRequest,
    /// Where the GLP light pass runs: auto, cpu or gpu, as --lao-backend.
    #[arg(long, value_parser = names!(BackendRequest), default_value = "auto")]
    pub glp_backend: BackendRequest,
    /// Multiresolution rendering, the viewer's starting level of detail.
    #[command(flatten)]
    pub lod: LodArgs,
    /// Diagnostics: orbit 2° on each of N UI passes, then, once settled, report the frame times
    /// and close the window.
    #[arg(long, value_name = "N", hide = true)]
    pub frames: Option<u64>,
    /// Diagnostics, with --frames: write the window's picture (panels and all) as a PNG first.
    #[arg(long, value_name = "PNG", hide = true, requires = "frames")]
    pub screenshot: Option<PathBuf>,
}
