//! The flight's progress bar (on a terminal only): frames navigated of the flight's.

use crate::plan::FlightPlan;

pub(super) struct Progress(Option<indicatif::ProgressBar>);

impl Progress {
    pub(super) fn new(show: bool, plan: &FlightPlan) -> Progress {
        use std::io::IsTerminal;
        if !show || !std::io::stderr().is_terminal() {
            return Progress(None);
        }
        let s = &plan.run.scenario;
        let bar = indicatif::ProgressBar::new(s.frame_count());
        bar.set_style(
            indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} frames, {elapsed} elapsed, eta {eta}")
                .expect("progress template")
                .progress_chars("=> "),
        );
        bar.set_message(format!("flying {} ({} pace)", s.name, plan.run.pace.name()));
        Progress(Some(bar))
    }

    pub(super) fn set(&self, n: u64) {
        if let Some(b) = &self.0 {
            b.set_position(n);
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        if let Some(b) = &self.0 {
            b.finish_and_clear();
        }
    }
}
