//! Progress of a long command on stderr: a bar where stderr is a terminal, one plain line
//! per stage of the work where it is a file or a pipe (so that a log of a run under `nohup`
//! shows how far it is), nothing with `-q`.

use std::io::{IsTerminal, Write};
use std::time::Instant;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};

/// How a command shows its progress (see the module docs).
pub(crate) struct Progress {
    bar: Option<ProgressBar>,
    /// Plain lines: the key of the last line printed and when the command started.
    lines: Option<(Option<u64>, Instant)>,
    /// The bar's length.
    len: u64,
    /// For plain lines with an estimate of the time left ([`Progress::with_time_left`]):
    /// the position and time the estimate's rate is taken from.
    rate_from: Option<(u64, Instant)>,
    /// What the estimate is of ("in this eruption").
    left_of: &'static str,
}

impl Progress {
    /// `len` steps of the bar; `template`: its indicatif template.
    pub fn new(quiet: bool, len: u64, template: &str) -> Result<Self> {
        let mut progress = Progress {
            bar: None,
            lines: None,
            len,
            rate_from: None,
            left_of: "",
        };
        if quiet {
            return Ok(progress);
        }
        if !std::io::stderr().is_terminal() {
            progress.lines = Some((None, Instant::now()));
            return Ok(progress);
        }
        let bar = ProgressBar::new(len);
        bar.set_style(
            ProgressStyle::with_template(template)
                .context("progress style")?
                .progress_chars("=> "),
        );
        progress.bar = Some(bar);
        Ok(progress)
    }

    /// Plain lines also say about how long the rest of the bar will take, at the rate since
    /// the last line with an estimate (the first: since the first update, or since the
    /// position last went back, as at the next eruption of a campaign), once a twentieth of
    /// the bar lies between: the recent rate, for work whose cost per position drifts (a
    /// paper's run grows dearer as its lava piles up). `of`: what the rest is, after "about
    /// N s left" ("in this eruption").
    pub fn with_time_left(mut self, of: &'static str) -> Self {
        if self.lines.is_some() {
            self.rate_from = Some((u64::MAX, Instant::now()));
            self.left_of = of;
        }
        self
    }

    /// Moves the bar to `pos` with `msg`; where stderr is not a terminal, prints `line()`
    /// with the elapsed time whenever `key` differs from the last line's (keys name the
    /// stages worth a line: a run of a study, a tenth of an eruption).
    pub fn update(
        &mut self,
        pos: u64,
        msg: impl FnOnce() -> String,
        key: u64,
        line: impl FnOnce() -> String,
    ) {
        if let Some(bar) = &self.bar {
            bar.set_position(pos);
            bar.set_message(msg());
        }
        if let Some((from, since)) = &mut self.rate_from
            && pos < *from
        {
            (*from, *since) = (pos, Instant::now());
        }
        if let Some((last, start)) = &mut self.lines
            && *last != Some(key)
        {
            *last = Some(key);
            let mut left = String::new();
            if let Some((from, since)) = &mut self.rate_from
                && pos >= from.saturating_add(self.len.div_ceil(20))
                && pos < self.len
            {
                let rate = since.elapsed().as_secs_f64() / (pos - *from) as f64;
                left = format!(
                    ", about {:.0} s left{}",
                    rate * (self.len - pos) as f64,
                    self.left_of
                );
                (*from, *since) = (pos, Instant::now());
            }
            // A log that cannot be written to must not stop the run.
            let _ = writeln!(
                std::io::stderr(),
                "{} ({:.0} s{left})",
                line(),
                start.elapsed().as_secs_f64()
            );
        }
    }

    /// Prints `line` on stderr above the bar (or as a plain line where there is no bar);
    /// nothing with `-q`.
    pub fn println(&self, line: &str) {
        if let Some(bar) = &self.bar {
            bar.println(line);
        } else if self.lines.is_some() {
            // A log that cannot be written to must not stop the command.
            let _ = writeln!(std::io::stderr(), "{line}");
        }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
