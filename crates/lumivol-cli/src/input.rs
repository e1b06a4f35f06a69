//! Resolving the input flags: loading a file or generating a built-in volume, choosing τ.

use crate::args::{InputArgs, TfArgs};
use anyhow::{bail, Context, Result};
use lumivol_core::phantom::Builtin;
use lumivol_core::presets::{self, PRESETS};
use lumivol_core::{Limits, ScalarType, TransferFunction, Volume};
use lumivol_io::{RawSpec, ReadOptions, StoreSelection};

/// Parses `a,b,c` into three numbers.
pub fn triplet<T: std::str::FromStr>(s: &str, what: &str) -> Result<[T; 3]> {
    let v: Vec<T> = s
        .split(',')
        .map(|t| t.trim().parse::<T>())
        .collect::<Result<_, _>>()
        .map_err(|_| anyhow::anyhow!("{what} {s:?}: expected three comma-separated numbers"))?;
    match <[T; 3]>::try_from(v) {
        Ok(a) => Ok(a),
        Err(_) => bail!("{what} {s:?}: expected three comma-separated numbers"),
    }
}

/// The read limits the flags set.
pub fn limits(a: &InputArgs) -> Limits {
    Limits { max_voxels: a.max_voxels, ..Limits::default() }
}

/// Loads the volume the flags name.
pub fn load(a: &InputArgs) -> Result<Volume> {
    let Some(path) = &a.input else {
        let b = Builtin::parse(&a.builtin).with_context(|| {
            format!("unknown built-in volume {:?} (choose from {})", a.builtin, Builtin::NAMES.join(", "))
        })?;
        return Ok(b.generate(a.builtin_size)?);
    };
    let limits = limits(a);
    let raw = match &a.raw_dims {
        None => None,
        Some(d) => {
            let dims = triplet::<usize>(d, "--raw-dims")?;
            let ty = ScalarType::parse(&a.raw_type).with_context(|| {
                format!("unknown --raw-type {:?} (u8, i8, u16, i16, u32, i32, f32, f64)", a.raw_type)
            })?;
            let mut spec = RawSpec::new(dims, ty);
            spec.spacing = triplet::<f64>(&a.raw_spacing, "--raw-spacing")?;
            spec.little_endian = !a.raw_big_endian;
            spec.header_bytes = a.raw_header_bytes;
            Some(spec)
        }
    };
    let spinner = crate::progress::spinner(&format!("loading {}", path.display()));
    let store = StoreSelection { level: a.level, channel: a.channel, time: a.time, strict: a.strict_chunks };
    let opts = ReadOptions { limits, raw, allow_outside_dir: a.allow_data_outside, store };
    let read = lumivol_io::load_with_warnings(path, &opts);
    spinner.finish_and_clear();
    let (vol, warnings) = read?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    Ok(vol)
}

/// The transfer function: `--tf FILE`, else `--preset NAME`, else the built-in volume's own
/// preset, else `auto`.
pub fn transfer_function(t: &TfArgs, a: &InputArgs, vol: &Volume) -> Result<TransferFunction> {
    let preset = t.preset.as_deref();
    if let Some(p) = t.tf.as_deref() {
        let text = std::fs::read_to_string(p).with_context(|| format!("{}", p.display()))?;
        return TransferFunction::from_any_json(&text).with_context(|| format!("{}", p.display()));
    }
    let name = match preset {
        Some(n) => n,
        None if a.input.is_none() && a.builtin == "ao-scene" => "ao-scene",
        None if a.input.is_none() && a.builtin == "shepp-logan" => "shepp-logan",
        None => "auto",
    };
    if name == "shepp-logan" {
        return Ok(shepp_logan_tf());
    }
    let names: Vec<&str> = PRESETS.iter().map(|p| p.0).collect();
    // Only `auto` reads the histogram: skip the pass over the voxels for the others.
    let hist = if name == "auto" {
        vol.histogram(256)
    } else {
        lumivol_core::Histogram { range: vol.value_range(), counts: vec![] }
    };
    let tf = presets::preset(name, &hist)
        .with_context(|| format!("unknown preset {name:?} (choose from {})", names.join(", ")))?;
    if name.starts_with("ct-") && vol.value_range().min > -500.0 {
        eprintln!(
            "warning: preset {name} is in Hounsfield units, but the data's values run {:.0}..{:.0}; try --preset auto",
            vol.value_range().min,
            vol.value_range().max
        );
    }
    Ok(tf)
}

/// The Shepp–Logan phantom's look: a translucent skull, the brain faint, the small dense
/// ellipsoids bright.
fn shepp_logan_tf() -> TransferFunction {
    TransferFunction {
        name: "shepp-logan".into(),
        space: lumivol_core::tf::TfSpace::Value,
        color: vec![
            [0.0, 0.0, 0.0, 0.0],
            [0.2, 0.35, 0.45, 0.8],
            [0.3, 1.0, 0.75, 0.35],
            [1.0, 0.95, 0.93, 0.88],
        ],
        opacity: vec![
            [0.0, 0.0],
            [0.15, 0.0],
            [0.2, 0.01],
            [0.25, 0.02],
            [0.3, 0.4],
            [0.5, 0.05],
            [1.0, 0.08],
        ],
        emission: vec![],
    }
}
