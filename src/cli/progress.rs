//! What a command shows while it works: one bar per stage on a terminal, a plain status line
//! now and then in a log, or nothing; `-q` and `-v` set how much else is said.

use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use clap::{Args, ValueEnum};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressState, ProgressStyle};

use crate::runs::Progress;

/// When progress is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum When {
    /// Bars when stderr is a terminal, nothing otherwise.
    Auto,
    /// Bars on a terminal; elsewhere (a log file, a batch job's output) a status line every 10 s.
    Always,
    Never,
}

/// How much a command says on stderr besides its results and errors.
#[derive(Args, Debug, Clone)]
pub struct DisplayArgs {
    /// Say nothing but warnings and errors: no progress, no notes about the plan.
    #[arg(short, long, conflicts_with = "verbose")]
    pub quiet: bool,
    /// Also say how the work is laid out on the device and how long each stage took.
    #[arg(short, long)]
    pub verbose: bool,
    /// Draw progress: `auto` on a terminal only, `always` (status lines in a log), `never`.
    #[arg(
        long,
        value_enum,
        global = true,
        default_value = "auto",
        value_name = "WHEN"
    )]
    pub progress: When,
}

/// Episodes per second in plain units: `830/s`, `5.4 k/s`, `1.2 M/s`.
fn rate(per_second: f64) -> String {
    format!("{}/s", crate::text::si(per_second, 1))
}

/// A duration as a person says it: `45 s`, `3 min 20 s`, `1 h 05 min`.
fn duration(d: Duration) -> String {
    let s = d.as_secs();
    match s {
        0..60 => format!("{:.1} s", d.as_secs_f64()),
        60..3600 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, s / 60 % 60),
    }
}

/// An ETA is a guess from the rate so far; before a few seconds of it there is none to make.
const ETA_AFTER: Duration = Duration::from_secs(3);

fn eta(state: &ProgressState) -> String {
    if state.elapsed() < ETA_AFTER || state.pos() == 0 {
        return String::new();
    }
    format!("eta {}", duration(state.eta()))
}

fn style() -> ProgressStyle {
    ProgressStyle::with_template(
        "{prefix:>7} [{bar:30}] {pos}/{len} episodes  {rate}  {eta}  {msg}",
    )
    .expect("static template")
    .with_key(
        "rate",
        |state: &ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = write!(w, "{}", rate(state.per_sec()));
        },
    )
    .with_key(
        "eta",
        |state: &ProgressState, w: &mut dyn std::fmt::Write| {
            let _ = write!(w, "{}", eta(state));
        },
    )
    .progress_chars("=> ")
}

struct Stage {
    name: String,
    bar: ProgressBar,
    started: Option<Instant>,
    /// When the last status line was written (logs only).
    said: Instant,
}

/// The display of one command.
pub struct Display {
    bars: MultiProgress,
    stages: Mutex<Vec<Stage>>,
    /// Draws bars (a terminal and progress not `never`).
    drawn: bool,
    /// Writes status lines instead of bars (`always` without a terminal).
    lines: bool,
    quiet: bool,
    verbose: bool,
}

/// How often a log gets a status line.
const LINE_EVERY: Duration = Duration::from_secs(10);

impl Display {
    pub fn new(args: &DisplayArgs) -> Self {
        let terminal = std::io::stderr().is_terminal();
        let wanted = !args.quiet && args.progress != When::Never;
        let drawn = wanted && terminal;
        let bars = MultiProgress::with_draw_target(if drawn {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        });
        Self {
            bars,
            stages: Mutex::new(Vec::new()),
            drawn,
            lines: wanted && !terminal && args.progress == When::Always,
            quiet: args.quiet,
            verbose: args.verbose,
        }
    }

    /// A line on stderr, above the bars while they are drawn.
    fn say(&self, line: &str) {
        if self.drawn {
            let _ = self.bars.println(line);
        } else {
            eprintln!("{line}");
        }
    }

    fn status_line(stage: &Stage) -> String {
        let bar = &stage.bar;
        let elapsed = stage.started.map_or(Duration::ZERO, |s| s.elapsed());
        let per_second = bar.position() as f64 / elapsed.as_secs_f64().max(1e-9);
        format!(
            "{}: {}/{} episodes  {}  {}",
            stage.name,
            bar.position(),
            bar.length().unwrap_or(0),
            rate(per_second),
            bar.message()
        )
        .trim_end()
        .to_string()
    }

    /// A stage's bar reached its end: it gives way to a one-line summary under `-v`.
    fn collapse(&self, stage: &Stage) {
        stage.bar.finish_and_clear();
        if self.verbose {
            let elapsed = stage.started.map_or(Duration::ZERO, |s| s.elapsed());
            self.say(&format!(
                "{}: {} episodes in {}",
                stage.name,
                stage.bar.length().unwrap_or(0),
                duration(elapsed)
            ));
        }
    }
}

impl Progress for Display {
    fn start(&self, stage: &str, episodes: u64) {
        let bar = self.bars.add(ProgressBar::new(episodes));
        bar.set_style(style());
        bar.set_prefix(stage.to_string());
        let mut stages = self.stages.lock().expect("no panic holds the lock");
        stages.push(Stage {
            name: stage.to_string(),
            bar,
            started: None,
            said: Instant::now(),
        });
    }

    fn advance(&self, stage: &str, episodes: u64) {
        let mut stages = self.stages.lock().expect("no panic holds the lock");
        let Some(s) = stages.iter_mut().find(|s| s.name == stage) else {
            return;
        };
        // A stage's clock starts with its first episodes, not when it was announced.
        if s.started.is_none() {
            s.started = Some(Instant::now());
            s.bar.reset_elapsed();
        }
        s.bar.inc(episodes);
        if s.bar.length().is_some_and(|l| s.bar.position() >= l) && !s.bar.is_finished() {
            self.collapse(s);
        } else if self.lines && s.said.elapsed() >= LINE_EVERY {
            s.said = Instant::now();
            eprintln!("{}", Self::status_line(s));
        }
    }

    fn status(&self, stage: &str, text: String) {
        let stages = self.stages.lock().expect("no panic holds the lock");
        if let Some(s) = stages.iter().find(|s| s.name == stage) {
            s.bar.set_message(text);
        }
    }

    fn finish(&self) {
        let mut stages = self.stages.lock().expect("no panic holds the lock");
        for stage in stages.drain(..) {
            stage.bar.finish_and_clear();
        }
        let _ = self.bars.clear();
    }

    fn note(&self, line: &str) {
        if !self.quiet {
            self.say(line);
        }
    }

    fn detail(&self, line: &str) {
        if self.verbose {
            self.say(line);
        }
    }

    fn warn(&self, line: &str) {
        self.say(&format!("warning: {line}"));
    }

    fn wants_detail(&self) -> bool {
        self.verbose
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_and_durations_in_plain_units() {
        assert_eq!(rate(5403.9026), "5.4 k/s");
        assert_eq!(rate(830.2), "830/s");
        assert_eq!(rate(1.23e6), "1.2 M/s");
        assert_eq!(duration(Duration::from_millis(1500)), "1.5 s");
        assert_eq!(duration(Duration::from_secs(200)), "3 min 20 s");
        assert_eq!(duration(Duration::from_secs(3900)), "1 h 05 min");
    }
}
