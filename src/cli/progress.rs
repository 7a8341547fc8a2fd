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
}

impl Progress {
    /// `len` steps of the bar; `template`: its indicatif template.
    pub fn new(quiet: bool, len: u64, template: &str) -> Result<Self> {
        if quiet {
            return Ok(Progress {
                bar: None,
                lines: None,
            });
        }
        if !std::io::stderr().is_terminal() {
            return Ok(Progress {
                bar: None,
                lines: Some((None, Instant::now())),
            });
        }
        let bar = ProgressBar::new(len);
        bar.set_style(
            ProgressStyle::with_template(template)
                .context("progress style")?
                .progress_chars("=> "),
        );
        Ok(Progress {
            bar: Some(bar),
            lines: None,
        })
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
        if let Some((last, start)) = &mut self.lines
            && *last != Some(key)
        {
            *last = Some(key);
            // A log that cannot be written to must not stop the run.
            let _ = writeln!(
                std::io::stderr(),
                "{} ({:.0} s)",
                line(),
                start.elapsed().as_secs_f64()
            );
        }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
