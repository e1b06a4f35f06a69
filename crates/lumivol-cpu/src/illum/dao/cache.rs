//! The DAO cache file: the preprocessing result beside the key it was made for, in the format
//! documented in [`lumivol_core::illum::dao`] (magic, version, key, dims, geometry, raw range,
//! `W`, global histogram, packing map, code book, cluster ids, checksum).
//!
//! [`DaoPrecomp::load`] returns `Ok(None)` — a miss — when there is no file or its key is not
//! the expected one, and an error when the file is unreadable, short, of another format or
//! version, fails its checksum or holds inconsistent fields. It never panics on any bytes.

use super::{DaoPrecomp, Packing};
use lumivol_core::illum::dao::{
    checksum_mix, checksum_words, CacheKey, DaoParams, CACHE_MAGIC, CACHE_VERSION,
};
use lumivol_core::{with_voxels, CoreError, Geometry, Range, Volume, Voxel};
use std::path::{Path, PathBuf};

/// Errors of the DAO cache file.
#[derive(Debug, thiserror::Error)]
pub enum DaoCacheError {
    /// The file could not be read or written.
    #[error("DAO cache {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not a valid DAO cache (short, other magic or version, bad checksum, …).
    #[error("DAO cache {path}: {message}")]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Bad parameters or volume.
    #[error(transparent)]
    Core(#[from] CoreError),
}

/// The checksum of the data (see [`lumivol_core::illum::dao`]): dims, scalar type, rescale,
/// geometry and every raw value.
pub fn data_checksum(volume: &Volume) -> u64 {
    let g = &volume.geometry;
    let mut h = checksum_words(volume.scalar_type().name().as_bytes());
    for d in volume.dims() {
        h = checksum_mix(h, d as u64);
    }
    let head = [volume.rescale.slope, volume.rescale.intercept]
        .into_iter()
        .chain(g.spacing.to_array())
        .chain(g.origin.to_array())
        .chain(g.direction.to_cols_array());
    for v in head {
        h = checksum_mix(h, v.to_bits());
    }
    with_voxels!(volume.data(), v => {
        for &x in v.iter() {
            h = checksum_mix(h, x.to_f64().to_bits());
        }
    });
    h
}

/// The key of `volume` under `params`: its data checksum and the preprocessing parameters.
pub fn cache_key(volume: &Volume, params: &DaoParams) -> lumivol_core::Result<CacheKey> {
    params.validate()?;
    Ok(CacheKey::new(data_checksum(volume), params))
}

/// The cache file's name for `key`: the format version, the data checksum and every
/// preprocessing parameter, so that files of other data or parameters never collide (the CLI
/// and the viewer name their files this way, in the same folder, and so share them).
pub fn cache_file_name(key: &CacheKey) -> String {
    format!(
        "dao-v{}-{:016x}-r{}-b{}-j{}-m{}-f{:?}.dao",
        CACHE_VERSION, key.data, key.radius, key.bits, key.packed_bins, key.code_words, key.falloff
    )
}

/// The user's cache folder for DAO files: `$XDG_CACHE_HOME/lumivol`, else
/// `$HOME/.cache/lumivol` (created); `None` without either variable or when it cannot be made.
pub fn default_cache_dir() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))?;
    let dir = base.join("lumivol");
    std::fs::create_dir_all(&dir).ok()?;
    Some(dir)
}

/// Little-endian writer.
struct Out(Vec<u8>);
impl Out {
    fn u16(&mut self, v: u16) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
}

/// Little-endian reader that reports a short file instead of panicking.
struct In<'a> {
    bytes: &'a [u8],
    at: usize,
}
impl In<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let end = end.ok_or_else(|| {
            format!("truncated: {} bytes, more needed at offset {}", self.bytes.len(), self.at)
        })?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn arr<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.arr()?))
    }
    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.arr()?))
    }
    fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn count(&mut self, what: &str, max: usize) -> Result<usize, String> {
        let n = self.u32()? as usize;
        if n > max {
            return Err(format!("{what} {n} exceeds {max}"));
        }
        Ok(n)
    }
}

impl DaoPrecomp {
    /// The file's bytes (see the format in [`lumivol_core::illum::dao`]).
    pub fn to_bytes(&self) -> Vec<u8> {
        let k = &self.key;
        let mut o = Out(Vec::with_capacity(256 + self.ids.len() * 2 + self.code_book.len() * 4));
        o.0.extend_from_slice(&CACHE_MAGIC);
        o.u32(CACHE_VERSION);
        o.u64(k.data);
        o.f64(k.radius);
        for v in [k.bits, k.packed_bins, k.code_words, k.falloff, k.train_samples] {
            o.u32(v);
        }
        for d in self.dims {
            o.u32(d as u32);
        }
        let g = &self.geometry;
        for v in
            g.spacing.to_array().into_iter().chain(g.origin.to_array()).chain(g.direction.to_cols_array())
        {
            o.f64(v);
        }
        o.f64(self.raw_range.min);
        o.f64(self.raw_range.max);
        o.f64(self.weight_sum);
        o.u32(self.packing.counts.len() as u32);
        self.packing.counts.iter().for_each(|&c| o.u64(c));
        self.packing.map.iter().for_each(|&m| o.u16(m));
        o.u32(self.clusters() as u32);
        self.code_book.iter().for_each(|&w| o.0.extend_from_slice(&w.to_le_bytes()));
        self.ids.iter().for_each(|&i| o.u16(i));
        let sum = checksum_words(&o.0);
        o.u64(sum);
        o.0
    }

    /// Writes the cache file (to a temporary beside it, then renamed, so a crash leaves no
    /// half-written cache under the name).
    pub fn save(&self, path: &Path) -> Result<(), DaoCacheError> {
        let io = |source| DaoCacheError::Io { path: path.to_path_buf(), source };
        // One temporary per process, so that two runs caching the same data do not mix.
        let tmp = path.with_extension(format!("dao-partial-{}", std::process::id()));
        let r = std::fs::write(&tmp, self.to_bytes()).and_then(|()| std::fs::rename(&tmp, path));
        if r.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        r.map_err(io)
    }

    /// Reads a cache file made for `expected`: `Ok(None)` if there is no file or it was made
    /// for another key (a miss), an error if it is not a valid cache.
    pub fn load(path: &Path, expected: &CacheKey) -> Result<Option<DaoPrecomp>, DaoCacheError> {
        let bytes = match std::fs::read(path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(DaoCacheError::Io { path: path.to_path_buf(), source }),
        };
        let corrupt = |message| DaoCacheError::Corrupt { path: path.to_path_buf(), message };
        let p = DaoPrecomp::from_bytes(&bytes).map_err(corrupt)?;
        Ok((p.key == *expected).then_some(p))
    }

    /// The cache of `volume` under `params` (whose key is `key`, [`super::cache_key`]) at `path`
    /// if it is there and matches, else a fresh [`super::precompute`] written to `path`. Returns the result and whether it came from the
    /// file. A cache that cannot be used (another version, damaged, unreadable) is computed
    /// again and replaced, and a cache that cannot be written leaves the result valid: both
    /// only call `warn` with the reason, since the cache is an optimisation, never a reason to
    /// fail.
    pub fn load_or_compute(
        path: &Path,
        volume: &Volume,
        params: &DaoParams,
        key: &CacheKey,
        progress: &dyn lumivol_core::progress::Progress,
        warn: &dyn Fn(&DaoCacheError),
    ) -> Result<(DaoPrecomp, bool), DaoCacheError> {
        match DaoPrecomp::load(path, key) {
            Ok(Some(mut p)) => {
                p.set_bleeding(params.bleeding)?;
                return Ok((p, true));
            }
            Ok(None) => {}
            Err(e) => warn(&e),
        }
        let p = super::precompute(volume, params, progress)?;
        if let Err(e) = p.save(path) {
            warn(&e);
        }
        Ok((p, false))
    }

    /// Parses a cache file's bytes (every field checked; the error says what is wrong).
    pub fn from_bytes(bytes: &[u8]) -> Result<DaoPrecomp, String> {
        let mut r = In { bytes, at: 0 };
        if r.take(8)? != CACHE_MAGIC {
            return Err("not a lumivol DAO cache (bad magic)".into());
        }
        let version = r.u32()?;
        if version != CACHE_VERSION {
            return Err(format!("version {version}, this build reads version {CACHE_VERSION}"));
        }
        if bytes.len() < 8 + 12 {
            return Err("truncated".into());
        }
        let (body, tail) = bytes.split_at(bytes.len() - 8);
        let mut sum = [0u8; 8];
        sum.copy_from_slice(tail);
        if checksum_words(body) != u64::from_le_bytes(sum) {
            return Err("checksum mismatch (truncated or damaged)".into());
        }
        let mut r = In { bytes: body, at: 12 };
        let data = r.u64()?;
        let radius = r.f64()?;
        let [bits, packed_bins, code_words, falloff, train_samples] =
            [r.u32()?, r.u32()?, r.u32()?, r.u32()?, r.u32()?];
        let key = CacheKey { data, radius, bits, packed_bins, code_words, falloff, train_samples };
        let dims =
            [r.count("dimension", 1 << 20)?, r.count("dimension", 1 << 20)?, r.count("dimension", 1 << 20)?];
        let mut g = [0.0f64; 15];
        for v in &mut g {
            *v = r.f64()?;
        }
        let geometry = Geometry {
            spacing: glam::DVec3::from_slice(&g[0..3]),
            origin: glam::DVec3::from_slice(&g[3..6]),
            direction: glam::DMat3::from_cols_slice(&g[6..15]),
        };
        geometry.validate().map_err(|e| e.to_string())?;
        let raw_range = Range { min: r.f64()?, max: r.f64()? };
        let weight_sum = r.f64()?;
        let n = r.count("fine bins", 1 << 12)?;
        let counts = (0..n).map(|_| r.u64()).collect::<Result<Vec<_>, _>>()?;
        let map: Vec<u16> =
            r.take(n * 2)?.chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]])).collect();
        let j = packed_bins as usize;
        if map.windows(2).any(|w| w[1] < w[0]) || map.iter().any(|&m| m as usize >= j) || j < 2 {
            return Err(format!("packing map inconsistent with {j} packed bins"));
        }
        let clusters = r.count("clusters", 1 << 16)?;
        let code_book: Vec<f32> = r
            .take(clusters * j * 4)?
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        let voxels = dims.iter().try_fold(1usize, |a, &d| a.checked_mul(d)).ok_or("dimensions overflow")?;
        let ids: Vec<u16> =
            r.take(voxels * 2)?.chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]])).collect();
        if r.at != body.len() {
            return Err(format!("{} bytes after the cluster ids", body.len() - r.at));
        }
        if ids.iter().any(|&i| i as usize >= clusters) {
            return Err(format!("a cluster id ≥ {clusters} clusters"));
        }
        if !(raw_range.min <= raw_range.max && weight_sum > 0.0 && code_book.iter().all(|w| w.is_finite())) {
            return Err("raw range, weight sum or code book invalid".into());
        }
        let packing = Packing { counts, map, packed_bins: j };
        packing.check().map_err(|e| e.to_string())?;
        Ok(DaoPrecomp { key, dims, geometry, raw_range, weight_sum, packing, code_book, ids, bleeding: 1.0 })
    }
}
