//! Progress bars on a terminal (indicatif), nothing otherwise.

use indicatif::{ProgressBar, ProgressStyle};
use lumivol_core::progress::Progress;
use std::io::IsTerminal;

/// A spinner for work without a known size (loading), hidden when stderr is not a terminal.
pub fn spinner(msg: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new_spinner();
    pb.set_message(msg.to_string());
    pb.enable_steady_tick(std::time::Duration::from_millis(100));
    pb
}

/// A [`Progress`] drawn as an indicatif bar on a terminal.
pub struct Bar {
    pb: ProgressBar,
}

impl Bar {
    /// A bar on stderr when it is a terminal, hidden otherwise.
    pub fn new() -> Bar {
        let pb = if std::io::stderr().is_terminal() { ProgressBar::new(0) } else { ProgressBar::hidden() };
        if let Ok(style) = ProgressStyle::with_template("{msg:>10} [{bar:40}] {pos}/{len} {elapsed_precise}")
        {
            pb.set_style(style.progress_chars("=> "));
        }
        Bar { pb }
    }
}

impl Progress for Bar {
    fn start(&self, label: &str, total: u64) {
        self.pb.set_message(label.to_string());
        self.pb.set_length(total);
        self.pb.set_position(0);
    }
    fn advance(&self, n: u64) {
        self.pb.inc(n);
    }
    fn finish(&self) {
        self.pb.finish_and_clear();
    }
}
