//! What the illumination says about itself: whether a frame may be drawn, whether it is final,
//! busy or failed, the status line, and waiting for the end (tests, the scene check).

use super::{Illumination, Shown};
use crate::state::ViewerState;
use lumivol_engine::{Device, Illum};
use std::time::{Duration, Instant};

impl Illumination {
    /// True when a frame of the state may be drawn with the volume shown (see the module
    /// documentation); always when its frame samples none.
    pub fn usable(&self, state: &ViewerState) -> bool {
        let shown = self.shown.as_ref();
        if let Some(k) = state.glp_key() {
            return matches!(shown, Some(Shown::Glp(c))
                if c.lao == state.lao_key() && c.glp.pass.data == k.pass.data);
        }
        if let Some(k) = state.lao_key() {
            return matches!(shown, Some(Shown::Lao { key, .. }) if *key == k);
        }
        if let Some(k) = state.dao_tf_key() {
            return matches!(shown, Some(Shown::Dao(d)) if *d == k);
        }
        if let Some(k) = state.vicinity_key() {
            return matches!(shown, Some(Shown::Vicinity(v)) if *v == k);
        }
        true
    }

    /// True when the volume shown is the final one for the state: every key current and the
    /// LAO refinement complete.
    pub fn complete(&self, state: &ViewerState) -> bool {
        if !self.usable(state) {
            return false;
        }
        match &self.shown {
            Some(Shown::Lao { key, done }) if state.glp_key().is_none() => *done == key.params.directions,
            Some(Shown::Glp(c)) if state.glp_key().is_some() => {
                c.lao.is_none_or(|k| c.lao_done == k.params.directions)
                    && Some(&c.glp) == state.glp_key().as_ref()
            }
            _ => true,
        }
    }

    /// True while something for the state's technique is computing.
    pub fn busy(&self, state: &ViewerState) -> bool {
        (state.lao_key().is_some() && self.lao.is_refining())
            || (state.glp_key().is_some() && (self.glp.is_running() || self.combine.is_running()))
            || (state.dao_key().is_some() && (self.dao_pre.is_running() || self.dao_tf.is_running()))
            || (state.vicinity_key().is_some() && self.vicinity.is_running())
            || (!state.passes().is_empty() && !self.complete(state) && self.failure(state).is_none())
    }

    /// Why a computation of the state's technique failed, if one did.
    pub fn failure(&self, state: &ViewerState) -> Option<String> {
        let said =
            |on: bool, what: &str, e: Option<&str>| on.then(|| e.map(|e| format!("{what}: {e}"))).flatten();
        let (glp, dao) = (state.glp_key().is_some(), state.dao_key().is_some());
        said(state.lao_key().is_some(), "LAO", self.lao.failure())
            .or_else(|| said(glp, "GLP", self.glp.failure()))
            .or_else(|| said(glp, "GLP", self.combine.failure()))
            .or_else(|| said(dao, "DAO", self.dao_pre.failure()))
            .or_else(|| said(dao, "DAO", self.dao_tf.failure()))
            .or_else(|| said(state.vicinity_key().is_some(), "vicinity", self.vicinity.failure()))
            .or_else(|| self.warning.clone())
    }

    /// The status line's account of the state's technique: LAO directions (and where they
    /// run), GLP, DAO and vicinity progress.
    pub fn status(&self, state: &ViewerState) -> Option<String> {
        let mut parts = vec![];
        if state.lao_key().is_some() {
            let (k, n) = self.lao.progress();
            let on = self.lao.device().map_or("", on);
            parts.push(format!("LAO {k}/{n} directions{on}"));
        }
        if state.glp_key().is_some() {
            parts.push(match self.glp.progress() {
                Some((_, f)) => format!("GLP light {:.0} %", f * 100.0),
                None => match &self.glp_last {
                    Some(g) => format!("GLP light {:.0} ms{}", g.ms, on(g.value.device)),
                    None => "GLP light waiting".into(),
                },
            });
        }
        if state.dao_key().is_some() {
            parts.push(match (self.dao_pre.progress(), &self.dao_pre_last) {
                (Some((stage, f)), _) => format!("DAO preprocessing: {stage} {:.0} %", f * 100.0),
                (None, Some(p)) => match &self.dao_tf_last {
                    Some(d) => format!("DAO {} clusters, τ {:.0} ms", p.value.pre.precomp.clusters(), d.ms),
                    None => format!("DAO {} clusters", p.value.pre.precomp.clusters()),
                },
                (None, None) => "DAO waiting".into(),
            });
        }
        if state.vicinity_key().is_some() {
            parts.push(match (self.vicinity.progress(), &self.vicinity_last) {
                (Some((_, f)), _) => format!("vicinity {:.0} %", f * 100.0),
                (None, Some(v)) => format!("vicinity {:.0} ms", v.ms),
                (None, None) => "vicinity waiting".into(),
            });
        }
        (!parts.is_empty()).then(|| parts.join(" · "))
    }

    /// Runs sync and poll until the state's volume is complete (or `timeout`), returning it:
    /// for tests, benchmarks and the scene check.
    pub fn wait_complete(&mut self, state: &ViewerState, timeout: Duration) -> Option<Illum> {
        let t0 = Instant::now();
        let mut last = None;
        while t0.elapsed() < timeout {
            if self.sync(state).is_err() || self.failure(state).is_some() {
                return None;
            }
            if let Some(v) = self.poll(state) {
                last = Some(v);
            }
            if self.complete(state) {
                return last.or_else(|| self.candidate(state).map(|c| c.1));
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        None
    }
}

/// Where a pass ran, for the status line: nothing for the CPU (the usual place).
fn on(d: Device) -> &'static str {
    match d {
        Device::Gpu => " on the GPU",
        Device::Cpu => "",
    }
}
