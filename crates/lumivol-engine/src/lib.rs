//! # lumivol-engine
//!
//! The one engine under every front end (the CLI, the viewer, the Python package, scene
//! files): it owns the volume, what is derived from it, the illumination passes, their cache
//! and the renderer, so no front end wires passes by hand.
//!
//! ```text
//! front end ──View──▶ Session ──▶ VolumeContext   volume, brick grid, τ tables (per τ version)
//!                        │──────▶ passes::make     IllumPass on the CPU or GPU (the policy)
//!                        │──────▶ IllumCache       results by PassKey (data, τ, lights, params)
//!                        └──────▶ Frames           the ray caster the policy chose ─▶ Image
//! ```
//!
//! - [`backend`]: the policy, in one function ([`backend::choose`]), with the reason it gives.
//! - [`context`]: [`VolumeContext`], built once per volume and shared by every pass and the
//!   ray caster.
//! - [`pass`]: the [`IllumPass`] trait (what a pass depends on, its steps, its result) and
//!   [`PassKey`]; [`passes`]: every technique on each backend it has.
//! - [`cache`]: the keyed cache and the [`Counters`] that tests read: a camera move runs no
//!   pass, a τ change reruns exactly the passes that depend on τ, a light change only GLP's
//!   light volume.
//! - [`frames`]: the renderer, given τ and the illumination lazily; [`lod`]: multiresolution
//!   frames (the blocked volume, the level selection and the atlas, updated in place).
//! - [`session`]: [`Session`], the front door; [`view`]: what a frame is made of.
//! - [`input`]: a scene's volume (a file or a built-in one).
//!
//! This crate must never depend on a front end (a terminal, a window, Python): progress comes
//! in through `lumivol_core::progress::Progress`, notes go out as strings.
#![warn(missing_docs)]

pub mod animate;
pub mod backend;
pub mod cache;
pub mod context;
mod error;
pub mod frames;
pub mod input;
pub mod lod;
pub mod pass;
pub mod passes;
pub mod session;
pub mod stream;
pub mod view;

/// The Monte Carlo ground truth renderer (`lumivol_cpu::reference`): the light transport the
/// techniques approximate, without their approximations, for `--shading reference` and the
/// benchmark suite. A renderer of its own, not a pass.
pub use lumivol_cpu::reference;

pub use backend::{BackendRequest, Device};
pub use cache::Counters;
pub use context::VolumeContext;
pub use error::{EngineError, Result};
pub use lod::{BlockIllum, LodReport};
pub use pass::{Illum, IllumPass, PassKey, PassKind};
pub use passes::dao::DaoCache;
pub use passes::{IllumParams, PassBackends};
pub use session::{PassRun, Session, SessionOptions};
pub use stream::{StreamReport, Streamed};
pub use view::View;
