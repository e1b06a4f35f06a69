//! The keys of the illumination volumes a state needs (see the [`crate::state`] module
//! documentation): the engine's [`PassKey`] ([`View::key`]) with the parameters it
//! hashes, formed from the engine's [`View`] of the state.

use super::ViewerState;
use lumivol_core::illum::dao::DaoParams;
use lumivol_core::illum::glp::GlpParams;
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::illum::vicinity::VicinityParams;
use lumivol_engine::{IllumParams, PassKey, PassKind, View};

/// What the LAO volume is computed from (see the module documentation): the engine's key and
/// the parameters it hashes (which the pass runs with).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaoKey {
    /// The engine's key ([`PassKind::Lao`]).
    pub pass: PassKey,
    /// The LAO parameters.
    pub params: LaoParams,
}

/// What the GLP light volume is computed from: it is computed again when this changes.
#[derive(Debug, Clone, PartialEq)]
pub struct GlpKey {
    /// The engine's key ([`PassKind::GlpLight`]).
    pub pass: PassKey,
    /// The GLP parameters (the lights among them).
    pub params: GlpParams,
}

/// What the DAO preprocessing is computed from: the volume and the parameters but β (which is
/// applied per τ); a τ edit keeps it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DaoKey {
    /// The engine's key ([`PassKind::DaoPrecompute`]).
    pub pass: PassKey,
    /// The DAO parameters, `bleeding` set to 0 (not part of the preprocessing).
    pub params: DaoParams,
}

/// What the DAO volume under τ is modulated from: the preprocessing, τ and β.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DaoTfKey {
    /// The engine's key ([`PassKind::Dao`]: volume, τ, the DAO parameters with β).
    pub pass: PassKey,
    /// The preprocessing.
    pub pre: DaoKey,
    /// β, the colour bleeding.
    pub bleeding: f64,
}

/// What the vicinity volume is computed from: the volume and the vicinity parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VicinityKey {
    /// The engine's key ([`PassKind::Vicinity`]).
    pub pass: PassKey,
    /// The vicinity parameters.
    pub params: VicinityParams,
}

impl ViewerState {
    /// The engine's view of the current state (τ, camera, render parameters, every technique's
    /// parameters), once a volume is loaded.
    pub fn view(&self) -> Option<View> {
        Some(View {
            tf: self.tf.clone(),
            camera: self.frame_camera()?,
            params: self.render_params(),
            illum: IllumParams {
                lao: self.lao,
                glp: self.glp.clone(),
                glp_no_ambient: !self.glp_ambient,
                dao: self.dao,
                vicinity: self.vicinity,
                clip: self.render.clip,
            },
            lod: self.lod,
        })
    }

    /// The passes the current state's frame samples, in the order they run (`View::passes`;
    /// none before a volume is loaded).
    pub fn passes(&self) -> Vec<PassKind> {
        self.view().map(|v| v.passes()).unwrap_or_default()
    }

    /// The engine's key of `kind` for the current state, if the state's frame needs it.
    fn key(&self, kind: PassKind) -> Option<PassKey> {
        let (ctx, view) = (self.ctx.as_ref()?, self.view()?);
        view.passes().contains(&kind).then(|| view.key(kind, ctx))
    }

    /// The key of the GLP light volume the current state needs (`None` unless the technique
    /// is "global + ambient" outside MIP mode and a volume is loaded).
    pub fn glp_key(&self) -> Option<GlpKey> {
        Some(GlpKey { pass: self.key(PassKind::GlpLight)?, params: self.glp.clone() })
    }

    /// The key of the DAO preprocessing the current state needs (`None` unless the technique
    /// is DAO outside MIP mode and a volume is loaded).
    pub fn dao_key(&self) -> Option<DaoKey> {
        let pass = self.key(PassKind::DaoPrecompute)?;
        Some(DaoKey { pass, params: DaoParams { bleeding: 0.0, ..self.dao } })
    }

    /// The key of the DAO volume under the current τ and β (`None` as [`Self::dao_key`]).
    pub fn dao_tf_key(&self) -> Option<DaoTfKey> {
        let (ctx, view, pre) = (self.ctx.as_ref()?, self.view()?, self.dao_key()?);
        let pass = view.key(PassKind::Dao, ctx);
        Some(DaoTfKey { pass, pre, bleeding: self.dao.bleeding })
    }

    /// The key of the LAO volume the current state needs, or `None` when its frame samples
    /// none (another technique, MIP mode, "global + ambient" without its ambient term) or no
    /// volume is loaded.
    pub fn lao_key(&self) -> Option<LaoKey> {
        Some(LaoKey { pass: self.key(PassKind::Lao)?, params: self.lao })
    }

    /// The key of the vicinity volume the current state needs (`None` unless the technique is
    /// a vicinity one in iso mode and a volume is loaded).
    pub fn vicinity_key(&self) -> Option<VicinityKey> {
        Some(VicinityKey { pass: self.key(PassKind::Vicinity)?, params: self.vicinity })
    }
}
