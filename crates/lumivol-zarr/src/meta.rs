//! OME-NGFF `multiscales` metadata (0.4 on Zarr v2's `.zattrs`, 0.5 on Zarr v3's `zarr.json`),
//! parsed from JSON and checked before anything is opened or allocated: axes, dataset paths
//! (relative, no `..`, no odd characters), scale and translation transforms.

use crate::error::{Result, ZarrError};
use crate::location::Location;
use serde_json::Value;

/// Most levels a pyramid may have.
const MAX_LEVELS: usize = 64;

/// The NGFF version of a store, which fixes its Zarr version.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NgffVersion {
    /// NGFF 0.4 on Zarr v2 (`.zgroup`, `.zattrs`, `.zarray`).
    V04,
    /// NGFF 0.5 on Zarr v3 (`zarr.json`).
    V05,
}

impl NgffVersion {
    /// "0.4" or "0.5".
    pub fn name(self) -> &'static str {
        match self {
            NgffVersion::V04 => "0.4",
            NgffVersion::V05 => "0.5",
        }
    }

    /// The Zarr format version under it.
    pub fn zarr_format(self) -> u8 {
        match self {
            NgffVersion::V04 => 2,
            NgffVersion::V05 => 3,
        }
    }
}

/// What an axis measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AxisKind {
    /// A spatial axis (x, y or z).
    Space,
    /// Time.
    Time,
    /// Channels.
    Channel,
    /// Any other (or no) type.
    Other,
}

/// One axis of the arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Its name (`x`, `y`, `z`, `c`, `t`, …).
    pub name: String,
    /// Its type.
    pub kind: AxisKind,
    /// Its unit, as the store names it (`micrometer`, …).
    pub unit: Option<String>,
}

/// One level of the pyramid as the metadata describes it.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// The array's path below the group (checked: relative, no `..`).
    pub path: String,
    /// Scale per axis (dataset and multiscale transforms combined).
    pub scale: Vec<f64>,
    /// Translation per axis (likewise).
    pub translation: Vec<f64>,
}

/// A store's first `multiscales` entry.
#[derive(Debug, Clone, PartialEq)]
pub struct Multiscale {
    /// The NGFF version.
    pub version: NgffVersion,
    /// The image's name, if given.
    pub name: Option<String>,
    /// The axes, in the arrays' dimension order.
    pub axes: Vec<Axis>,
    /// The levels, finest first.
    pub datasets: Vec<Dataset>,
}

/// Reads and checks the group metadata of the store at `root`.
pub fn read_multiscale(root: &Location) -> Result<Multiscale> {
    let parse = |name: &str, b: Vec<u8>| -> Result<Value> {
        serde_json::from_slice(&b).map_err(|e| ZarrError::Metadata(format!("{}/{name}: {e}", root.display())))
    };
    let (version, ms) = if let Some(b) = root.read_meta("zarr.json")? {
        let json = parse("zarr.json", b)?;
        if json.get("zarr_format").and_then(Value::as_u64) != Some(3) {
            return Err(ZarrError::Metadata("zarr.json: zarr_format is not 3".into()));
        }
        if json.get("node_type").and_then(Value::as_str) != Some("group") {
            return Err(ZarrError::Unsupported(
                "zarr.json is not a group (open the multiscale image's group, not one of its arrays)".into(),
            ));
        }
        let ome = json.pointer("/attributes/ome").ok_or_else(|| {
            ZarrError::Metadata("zarr.json has no attributes.ome (not an OME-Zarr 0.5 image)".into())
        })?;
        let ver = ome.get("version").and_then(Value::as_str).unwrap_or("");
        if !ver.starts_with("0.5") {
            return Err(ZarrError::Unsupported(format!("OME-NGFF version {ver:?} on Zarr v3 (0.5 is read)")));
        }
        (NgffVersion::V05, first_multiscale(ome)?.clone())
    } else if let Some(b) = root.read_meta(".zattrs")? {
        let json = parse(".zattrs", b)?;
        let ms = first_multiscale(&json)?;
        let ver = ms.get("version").and_then(Value::as_str).unwrap_or("");
        if ver != "0.4" {
            return Err(ZarrError::Unsupported(format!("OME-NGFF version {ver:?} on Zarr v2 (0.4 is read)")));
        }
        (NgffVersion::V04, ms.clone())
    } else {
        return Err(ZarrError::Metadata(format!(
            "{}: no zarr.json or .zattrs (not an OME-Zarr image group)",
            root.display()
        )));
    };
    parse_multiscale(version, &ms)
}

/// The first entry of `multiscales` in `attrs`.
fn first_multiscale(attrs: &Value) -> Result<&Value> {
    attrs
        .get("multiscales")
        .and_then(Value::as_array)
        .and_then(|a| a.first())
        .ok_or_else(|| ZarrError::Metadata("no multiscales entry (not an OME-Zarr image)".into()))
}

/// Parses and checks one `multiscales` entry.
pub(crate) fn parse_multiscale(version: NgffVersion, ms: &Value) -> Result<Multiscale> {
    let axes = parse_axes(ms.get("axes"))?;
    let n = axes.len();
    // Transforms of the whole multiscale apply after each dataset's own.
    let (outer_scale, outer_shift) = match ms.get("coordinateTransformations") {
        None | Some(Value::Null) => (vec![1.0; n], vec![0.0; n]),
        Some(t) => parse_transforms(t, n, "multiscales")?,
    };
    let list = ms
        .get("datasets")
        .and_then(Value::as_array)
        .filter(|d| !d.is_empty())
        .ok_or_else(|| ZarrError::Metadata("multiscales has no datasets".into()))?;
    if list.len() > MAX_LEVELS {
        return Err(ZarrError::Metadata(format!("{} datasets (at most {MAX_LEVELS} levels)", list.len())));
    }
    let mut datasets = Vec::with_capacity(list.len());
    for (i, d) in list.iter().enumerate() {
        let path = d
            .get("path")
            .and_then(Value::as_str)
            .ok_or_else(|| ZarrError::Metadata(format!("dataset {i} has no path")))?;
        check_path(path)?;
        let t = d.get("coordinateTransformations").ok_or_else(|| {
            ZarrError::Metadata(format!("dataset {path:?} has no coordinateTransformations"))
        })?;
        let (s, t) = parse_transforms(t, n, path)?;
        // world = s_out·(s·i + t) + t_out
        let scale = s.iter().zip(&outer_scale).map(|(a, b)| a * b).collect();
        let translation = (0..n).map(|k| outer_scale[k] * t[k] + outer_shift[k]).collect();
        datasets.push(Dataset { path: path.to_string(), scale, translation });
    }
    let name = ms.get("name").and_then(Value::as_str).map(str::to_string);
    Ok(Multiscale { version, name, axes, datasets })
}

/// The axes: 2 to 5, unique names, two or three of type space.
fn parse_axes(v: Option<&Value>) -> Result<Vec<Axis>> {
    let list =
        v.and_then(Value::as_array).ok_or_else(|| ZarrError::Metadata("multiscales has no axes".into()))?;
    if !(2..=5).contains(&list.len()) {
        return Err(ZarrError::Metadata(format!("{} axes (OME-NGFF allows 2 to 5)", list.len())));
    }
    let mut axes: Vec<Axis> = Vec::with_capacity(list.len());
    for a in list {
        let name = a
            .get("name")
            .and_then(Value::as_str)
            .filter(|n| !n.is_empty() && n.len() <= 64)
            .ok_or_else(|| ZarrError::Metadata(format!("axis {a} has no usable name")))?;
        if axes.iter().any(|b| b.name == name) {
            return Err(ZarrError::Metadata(format!("axis {name:?} appears twice")));
        }
        let kind = match a.get("type").and_then(Value::as_str) {
            Some("space") => AxisKind::Space,
            Some("time") => AxisKind::Time,
            Some("channel") => AxisKind::Channel,
            _ => AxisKind::Other,
        };
        let unit = a.get("unit").and_then(Value::as_str).map(str::to_string);
        axes.push(Axis { name: name.to_string(), kind, unit });
    }
    let spatial = axes.iter().filter(|a| a.kind == AxisKind::Space).count();
    if !(2..=3).contains(&spatial) {
        return Err(ZarrError::Unsupported(format!("{spatial} spatial axes (2 or 3 are read)")));
    }
    Ok(axes)
}

/// A list of `scale` / `translation` / `identity` transforms over `n` axes, composed in order,
/// as (scale, translation).
fn parse_transforms(v: &Value, n: usize, what: &str) -> Result<(Vec<f64>, Vec<f64>)> {
    let list = v
        .as_array()
        .ok_or_else(|| ZarrError::Metadata(format!("{what}: coordinateTransformations is not a list")))?;
    let (mut scale, mut shift) = (vec![1.0; n], vec![0.0; n]);
    for t in list {
        let kind = t.get("type").and_then(Value::as_str).unwrap_or("");
        if kind == "identity" {
            continue;
        }
        if t.get("path").is_some() {
            return Err(ZarrError::Unsupported(format!(
                "{what}: transforms stored in a file ({kind} with a path)"
            )));
        }
        let values = t
            .get(kind)
            .and_then(Value::as_array)
            .ok_or_else(|| ZarrError::Metadata(format!("{what}: transform {kind:?} without values")))?;
        let nums: Vec<f64> = values.iter().filter_map(Value::as_f64).filter(|x| x.is_finite()).collect();
        if nums.len() != n || values.len() != n {
            return Err(ZarrError::Metadata(format!(
                "{what}: {kind} has {} values for {n} axes (all finite numbers)",
                values.len()
            )));
        }
        match kind {
            "scale" => {
                if nums.contains(&0.0) {
                    return Err(ZarrError::Metadata(format!("{what}: a scale of 0")));
                }
                for k in 0..n {
                    scale[k] *= nums[k];
                    shift[k] *= nums[k];
                }
            }
            "translation" => (0..n).for_each(|k| shift[k] += nums[k]),
            other => return Err(ZarrError::Unsupported(format!("{what}: coordinate transform {other:?}"))),
        }
    }
    Ok((scale, shift))
}

/// A dataset path must stay inside the group: relative, components of letters, digits, `_`,
/// `-` and `.`, none of them `.` or `..`.
pub(crate) fn check_path(path: &str) -> Result<()> {
    let ok_char = |c: char| c.is_ascii_alphanumeric() || "_-.".contains(c);
    let ok = !path.is_empty()
        && path.len() <= 255
        && path.split('/').all(|c| !c.is_empty() && c != "." && c != ".." && c.chars().all(ok_char));
    if ok {
        Ok(())
    } else {
        Err(ZarrError::Metadata(format!(
            "dataset path {path:?} is not a plain relative path inside the store"
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn ms(datasets: Value, outer: Value) -> Value {
        json!({
            "version": "0.4",
            "axes": [{"name": "c", "type": "channel"}, {"name": "z", "type": "space", "unit": "micrometer"},
                     {"name": "y", "type": "space"}, {"name": "x", "type": "space"}],
            "datasets": datasets,
            "coordinateTransformations": outer,
        })
    }

    #[test]
    fn transforms_compose_dataset_then_multiscale() {
        let d = json!([{"path": "0", "coordinateTransformations": [
            {"type": "scale", "scale": [1.0, 2.0, 3.0, 4.0]},
            {"type": "translation", "translation": [0.0, 1.0, 1.0, 1.0]}]}]);
        let outer = json!([{"type": "scale", "scale": [1.0, 10.0, 10.0, 10.0]}]);
        let m = parse_multiscale(NgffVersion::V04, &ms(d, outer)).unwrap();
        assert_eq!(m.datasets[0].scale, vec![1.0, 20.0, 30.0, 40.0]);
        assert_eq!(m.datasets[0].translation, vec![0.0, 10.0, 10.0, 10.0]);
        assert_eq!(m.axes[1].unit.as_deref(), Some("micrometer"));
    }

    #[test]
    fn hostile_paths_are_refused() {
        for p in ["../etc", "/abs", "a/../../b", "", "a//b", "a\\b", "x y", ".", "a/./b"] {
            assert!(check_path(p).is_err(), "{p:?} accepted");
        }
        for p in ["0", "s1/0", "level_2.a-b"] {
            check_path(p).unwrap();
        }
        let d = json!([{"path": "../../secret", "coordinateTransformations": []}]);
        let e = parse_multiscale(NgffVersion::V04, &ms(d, Value::Null)).unwrap_err();
        assert!(e.to_string().contains("not a plain relative path"), "{e}");
    }

    #[test]
    fn bad_transforms_and_axes_are_refused() {
        let bad = [
            json!([{"path": "0", "coordinateTransformations": [{"type": "scale", "scale": [1.0, 2.0]}]}]),
            json!([{"path": "0", "coordinateTransformations": [{"type": "scale", "scale": [1.0, 0.0, 1.0, 1.0]}]}]),
            json!([{"path": "0", "coordinateTransformations": [{"type": "scale", "scale": [1, "x", 1, 1]}]}]),
            json!([{"path": "0", "coordinateTransformations": [{"type": "affine", "affine": [1, 1, 1, 1]}]}]),
            json!([{"path": "0"}]),
            json!([]),
        ];
        for d in bad {
            assert!(parse_multiscale(NgffVersion::V04, &ms(d.clone(), Value::Null)).is_err(), "{d} accepted");
        }
        let one_axis = json!({"axes": [{"name": "x", "type": "space"}], "datasets": []});
        assert!(parse_multiscale(NgffVersion::V04, &one_axis).is_err());
        let twice =
            json!({"axes": [{"name": "x", "type": "space"}, {"name": "x", "type": "space"}], "datasets": []});
        assert!(parse_multiscale(NgffVersion::V04, &twice).unwrap_err().to_string().contains("twice"));
    }
}
