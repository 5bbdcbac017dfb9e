//! Progress bars on stderr for the offline phase (`offline::Progress`), shared by every
//! command that may build a manifold or train an MLP.

use std::io::IsTerminal;
use std::time::Instant;

use harness::offline::Progress;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub fn bar(len: u64, template: &str) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// Seconds between progress lines when stderr is not a terminal (a log, CI).
const LINE_INTERVAL_S: f64 = 5.0;

/// One bar per offline phase, drawn from its first report and cleared when it ends; when
/// stderr is not a terminal (bars hidden), a progress line every few seconds instead.
#[derive(Debug)]
pub struct OfflineBars {
    current: Option<ProgressBar>,
    /// Set when stderr is not a terminal: when the phase started, and the last line.
    lines: Option<(Instant, Instant)>,
    terminal: bool,
}

impl Default for OfflineBars {
    fn default() -> Self {
        Self {
            current: None,
            lines: None,
            terminal: std::io::stderr().is_terminal(),
        }
    }
}

impl OfflineBars {
    /// A line on stderr if stderr is not a terminal and the last one is a few seconds old.
    fn line(&mut self, message: impl FnOnce(f64) -> String) {
        if self.terminal {
            return;
        }
        let now = Instant::now();
        let (started, last) = self.lines.get_or_insert((now, now));
        if now.duration_since(*last).as_secs_f64() >= LINE_INTERVAL_S {
            *last = now;
            eprintln!(
                "harness: {} ({:.0} s)",
                message(now.duration_since(*started).as_secs_f64()),
                now.duration_since(*started).as_secs_f64()
            );
        }
    }
}

impl Progress for OfflineBars {
    fn poses(&mut self, done: usize, total: usize) {
        self.current
            .get_or_insert_with(|| {
                bar(
                    total as u64,
                    "{bar:40} {pos}/{len} contact poses  {elapsed} (eta {eta})",
                )
            })
            .set_position(done as u64);
        self.line(|elapsed| {
            format!(
                "manifold: {done}/{total} contact poses, {}",
                eta(done, total, elapsed)
            )
        });
    }

    fn epoch(&mut self, epoch: usize, total: usize, loss: f64) {
        let bar = self.current.get_or_insert_with(|| {
            bar(
                total as u64,
                "{bar:40} epoch {pos}/{len}  {elapsed} (eta {eta})  {msg}",
            )
        });
        bar.set_position(epoch as u64);
        bar.set_message(format!("loss {loss:.5}"));
        self.line(|elapsed| {
            format!(
                "MLP: epoch {epoch}/{total}, loss {loss:.5}, {}",
                eta(epoch, total, elapsed)
            )
        });
    }

    fn finish(&mut self) {
        if let Some(bar) = self.current.take() {
            bar.finish_and_clear();
        }
        self.lines = None;
    }

    fn notice(&mut self, message: &str) {
        match &self.current {
            Some(bar) => bar.println(format!("harness: {message}")),
            None => eprintln!("harness: {message}"),
        }
    }
}

/// "about N s left", from the rate so far.
fn eta(done: usize, total: usize, elapsed_s: f64) -> String {
    if done == 0 {
        return "time left unknown".into();
    }
    let left = elapsed_s * (total.saturating_sub(done)) as f64 / done as f64;
    format!("about {left:.0} s left")
}
