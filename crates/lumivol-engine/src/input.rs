//! A scene's volume: a file (read by `lumivol_io::load`) or a built-in one
//! (`lumivol_core::phantom::Builtin`).

use crate::{EngineError, Result};
use lumivol_core::phantom::Builtin;
use lumivol_core::scene::SceneInput;
use lumivol_core::Volume;
use lumivol_io::ReadOptions;
use std::path::Path;

/// The volume `input` names; a relative path is relative to `dir` (a scene file's folder).
pub fn load(input: &SceneInput, dir: &Path, options: &ReadOptions) -> Result<Volume> {
    match input.resolve(dir) {
        SceneInput::File { path } => Ok(lumivol_io::load(&path, options)?),
        SceneInput::Builtin { name, size } => {
            let b = Builtin::parse(&name).ok_or_else(|| {
                EngineError::Usage(format!(
                    "unknown built-in volume {name:?} (choose from {})",
                    Builtin::NAMES.join(", ")
                ))
            })?;
            Ok(b.generate(size)?)
        }
    }
}
