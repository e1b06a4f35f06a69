//! # lumivol-zarr
//!
//! OME-Zarr multiscale images (OME-NGFF 0.4 on Zarr v2, 0.5 on Zarr v3), through the `zarrs`
//! crate: open a store and describe it ([`OmeZarr::open`], [`info::describe`]), read a level
//! (or a box of one) into a [`lumivol_core::Volume`] in the LPS world ([`OmeZarr::read_level`],
//! [`OmeZarr::read_box`]), and write a volume as a multiscale image ([`write::write`]).
//!
//! Data flow of a read: [`meta`] parses and checks the group's `multiscales` (axes, dataset
//! paths, transforms), [`array_meta`] each level's array metadata (shape, chunks, shards, data
//! type, codecs) before `zarrs` sees it, and every chunk read goes through the [`guard`]
//! (regular files inside the store only, byte ranges inside their file, no decompression
//! bombs). Stores are hostile until checked: bad metadata, truncated chunks and shards give a
//! [`ZarrError`], never a panic or an allocation the metadata alone asked for.
//!
//! This crate depends on the core only (and `zarrs`); the readers of `lumivol-io` open stores
//! through it, so every front end does.
#![warn(missing_docs)]

pub mod array_meta;
pub mod blocks;
mod error;
pub mod guard;
pub mod http;
pub mod info;
pub mod location;
pub mod meta;
pub mod pyramid;
mod store;
pub mod write;

pub use blocks::ZarrBlocks;
pub use error::{Result, ZarrError};
pub use meta::NgffVersion;
pub use store::{Level, OmeZarr, ReadReport, Selection};
pub use write::{write, WriteOptions, WriteReport};
