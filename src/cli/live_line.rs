//! A status line on stderr: on a terminal, one line rewritten in place (`\r`, then
//! `ESC [K` to erase what a longer previous text left); elsewhere (a pipe, a log file)
//! plain lines, since a `\r` there only garbles the file. Permanent notes (a load
//! change, the final summary) go above the live line.
//!
//! Write errors are ignored: a display whose reader has gone must not end the solve or
//! the watch it reports on.

use std::io::{IsTerminal, Write};

/// Return to the start of the line and erase it.
const REWRITE: &str = "\r\x1b[K";

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// A terminal: the line is rewritten in place.
    InPlace,
    /// Anything else: each update is a line of its own.
    Plain,
}

impl Style {
    /// In place when stderr is a terminal.
    pub fn of_stderr() -> Style {
        if std::io::stderr().is_terminal() {
            Style::InPlace
        } else {
            Style::Plain
        }
    }
}

/// The live line and the notes above it.
#[derive(Debug)]
pub struct LiveLine {
    style: Style,
    /// The text on screen, unfinished (in place only): a note redraws it below itself.
    showing: Option<String>,
}

impl LiveLine {
    pub fn new(style: Style) -> LiveLine {
        LiveLine {
            style,
            showing: None,
        }
    }

    pub fn style(&self) -> Style {
        self.style
    }

    /// Shows `text` as the current status.
    pub fn show(&mut self, text: &str) {
        match self.style {
            Style::InPlace => {
                write_stderr(&format!("{REWRITE}{text}"));
                self.showing = Some(text.to_owned());
            }
            Style::Plain => write_stderr(&format!("{text}\n")),
        }
    }

    /// Writes `text` as a line of its own, above the live line, which stays.
    pub fn note(&mut self, text: &str) {
        match (self.style, &self.showing) {
            (Style::InPlace, Some(showing)) => {
                write_stderr(&format!("{REWRITE}{text}\n{showing}"));
            }
            _ => write_stderr(&format!("{text}\n")),
        }
    }

    /// Ends the live line where it stands: the status stays on screen, and what is
    /// written next starts on a line of its own.
    pub fn finish(&mut self) {
        if self.showing.take().is_some() {
            write_stderr("\n");
        }
    }
}

/// One write per update, so that an update is never split by another writer's output.
fn write_stderr(text: &str) {
    let mut stderr = std::io::stderr().lock();
    let _ = stderr
        .write_all(text.as_bytes())
        .and_then(|()| stderr.flush());
}
