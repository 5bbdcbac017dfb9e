//! Progress bars on stderr for the offline phase (`offline::Progress`), shared by every
//! command that may build a manifold or train an MLP.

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

/// One bar per offline phase, drawn from its first report and cleared when it ends.
#[derive(Debug, Default)]
pub struct OfflineBars {
    current: Option<ProgressBar>,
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
    }

    fn finish(&mut self) {
        if let Some(bar) = self.current.take() {
            bar.finish_and_clear();
        }
    }

    fn notice(&mut self, message: &str) {
        match &self.current {
            Some(bar) => bar.println(format!("harness: {message}")),
            None => eprintln!("harness: {message}"),
        }
    }
}
