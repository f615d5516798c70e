//! `solve --progress`: the EP's progress on stderr, as a live status line on a terminal
//! or as JSON lines for programs.

use std::io::{IsTerminal, Write};

use clap::ValueEnum;
use grasp_force::Solution;
use grasp_force::ep::{GenerationRecord, Observer, Run};
use grasp_force::error::SolveError;
use grasp_force::request::Objective;
use grasp_force::solution::NormName;

use super::live_line::{LiveLine, Style};
use super::standing::Standing;
use super::summary;

/// How `--progress` reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ProgressMode {
    /// `line` when stderr is a terminal, else `json`.
    Auto,
    /// One status line rewritten in place, then a summary.
    Line,
    /// One JSON line per generation (thinned by `--every`).
    Json,
}

/// Updates of the status line per second, at most: more is flicker, not information
/// (and a run can do 100,000 generations a second).
const LINE_UPDATES_PER_SECOND: f64 = 10.0;

/// The progress reporter of one solve: an [`Observer`] of its run, then
/// [`Progress::finish`] with the answer.
pub enum Progress {
    Quiet,
    Json(JsonLines),
    Line(StatusLine),
}

impl Progress {
    /// `mode` as asked (`None`: no progress); `every` thins the JSON lines; `objective`
    /// names the norm the status line shows.
    pub fn new(mode: Option<ProgressMode>, every: u64, objective: Objective) -> Progress {
        let mode = match mode {
            None => return Progress::Quiet,
            // Scripts that read `--progress` output from a pipe keep their JSON lines.
            Some(ProgressMode::Auto) if std::io::stderr().is_terminal() => ProgressMode::Line,
            Some(ProgressMode::Auto) => ProgressMode::Json,
            Some(mode) => mode,
        };
        match mode {
            ProgressMode::Line => Progress::Line(StatusLine::new(objective)),
            _ => Progress::Json(JsonLines::new(every)),
        }
    }

    /// The run is over: the JSON lines end with the last generation's, the status line
    /// with the last generation and the answer's summary (`None`: the solve failed, and
    /// its error follows on a line of its own).
    pub fn finish(&mut self, answer: Option<&Solution>) {
        match self {
            Progress::Quiet => {}
            Progress::Json(lines) => lines.finish(),
            Progress::Line(line) => line.finish(answer),
        }
    }
}

impl Observer for Progress {
    fn after_step(&mut self, run: &Run, record: &GenerationRecord) -> Result<(), SolveError> {
        match self {
            Progress::Quiet => Ok(()),
            Progress::Json(lines) => lines.after_step(run, record),
            Progress::Line(line) => line.after_step(run, record),
        }
    }
}

/// Every `every`-th generation's record as a JSON line (the service's `progress`
/// event without `load_version`), and always the last generation's.
pub struct JsonLines {
    every: u64,
    /// The latest record, when it was not written: the last one is written at the end.
    unwritten: Option<GenerationRecord>,
}

impl JsonLines {
    fn new(every: u64) -> JsonLines {
        JsonLines {
            every: every.max(1),
            unwritten: None,
        }
    }

    fn write(record: &GenerationRecord) {
        // A record is numbers only: it always serialises.
        let mut line = serde_json::to_string(record).unwrap_or_default();
        line.push('\n');
        let _ = std::io::stderr().lock().write_all(line.as_bytes());
    }

    fn finish(&mut self) {
        if let Some(record) = self.unwritten.take() {
            JsonLines::write(&record);
        }
    }
}

impl Observer for JsonLines {
    fn after_step(&mut self, _run: &Run, record: &GenerationRecord) -> Result<(), SolveError> {
        if record.generation.is_multiple_of(self.every) {
            JsonLines::write(record);
            self.unwritten = None;
        } else {
            self.unwritten = Some(*record);
        }
        Ok(())
    }
}

/// The live status line of a local run: at most [`LINE_UPDATES_PER_SECOND`] updates,
/// then the last generation and the answer's summary.
pub struct StatusLine {
    line: LiveLine,
    norm: NormName,
    /// The run's clock (its records' `elapsed_ms`) at the last update: the throttle
    /// reads no clock of its own per generation.
    shown_at_ms: Option<f64>,
    /// The latest generation, and whether the line shows it.
    latest: Option<(Standing, bool)>,
}

impl StatusLine {
    fn new(objective: Objective) -> StatusLine {
        StatusLine {
            line: LiveLine::new(Style::InPlace),
            norm: NormName::from(objective),
            shown_at_ms: None,
            latest: None,
        }
    }

    fn finish(&mut self, answer: Option<&Solution>) {
        if let Some((standing, false)) = self.latest {
            self.line.show(&standing.describe());
        }
        self.line.finish();
        if let Some(solution) = answer {
            self.line.note(&summary::describe(solution));
        }
    }
}

impl Observer for StatusLine {
    fn after_step(&mut self, run: &Run, record: &GenerationRecord) -> Result<(), SolveError> {
        let (best, optimum) = match self.norm {
            NormName::Norm => (
                record.best_norm,
                run.reference_optimum().map(|optimum| optimum.norm),
            ),
            NormName::NormalNorm => (
                record.best_normal_norm,
                run.reference_optimum().map(|optimum| optimum.normal_norm),
            ),
        };
        let standing = Standing {
            generation: record.generation,
            norm: self.norm,
            best,
            optimum,
            violation: record.violation,
            elapsed_ms: record.elapsed_ms,
        };
        let due = self
            .shown_at_ms
            .is_none_or(|shown| record.elapsed_ms - shown >= 1e3 / LINE_UPDATES_PER_SECOND);
        if due {
            self.line.show(&standing.describe());
            self.shown_at_ms = Some(record.elapsed_ms);
        }
        self.latest = Some((standing, due));
        Ok(())
    }
}
