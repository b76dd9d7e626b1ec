//! `facl surface WEIGHTS --agent NAME --x INPUT [--y INPUT] [--at INPUT=VALUE]… [--trial K|mean]
//! [--critic] --out PNG [--force]`: a learned controller's output over one or two inputs, the
//! others held (MATLAB's `gensurf` view).

use std::path::PathBuf;

use clap::Args;

use super::print;
use crate::controller::{ActorOrCritic, Controller, Surface, TrialChoice};
use crate::error::{Error, Result};
use crate::output::NewFile;
use crate::report::plots;

/// Samples per axis: fine enough that the heat map's cells are smaller than the contours' bends
/// at the paper's 7 to 10 MFs per input.
const SAMPLES_TWO_INPUTS: usize = 160;
const SAMPLES_ONE_INPUT: usize = 400;

#[derive(Args, Debug)]
pub struct SurfaceArgs {
    /// Learned weights (a run's weights.safetensors).
    pub weights: PathBuf,
    /// The learner whose controller to draw.
    #[arg(long)]
    pub agent: String,
    /// The input along the horizontal axis.
    #[arg(long, value_name = "INPUT")]
    pub x: String,
    /// The input along the vertical axis; without it, a line over `--x`.
    #[arg(long, value_name = "INPUT")]
    pub y: Option<String>,
    /// Hold an input at a value (default: the middle of its range, as gensurf does); may repeat.
    #[arg(long, value_name = "INPUT=VALUE", allow_hyphen_values = true)]
    pub at: Vec<String>,
    /// Whose weights: a trial index, or `mean` for the rule-by-rule mean over every trial.
    #[arg(long, value_name = "K|mean", default_value = "0")]
    pub trial: TrialChoice,
    /// Draw the critic's value V instead of the actor's output u.
    #[arg(long)]
    pub critic: bool,
    /// The PNG to write.
    #[arg(long, value_name = "PNG")]
    pub out: PathBuf,
    /// Replace an existing --out (never the WEIGHTS read).
    #[arg(long)]
    pub force: bool,
}

pub fn main(args: SurfaceArgs) -> Result<()> {
    let out = NewFile::new("--out", &args.out);
    out.check(args.force, &[("WEIGHTS", args.weights.as_path())])?;
    out.png()?;
    let controller = Controller::read(&args.weights, &args.agent, args.trial)?;
    let x = controller.input("--x", &args.x)?;
    let y = match &args.y {
        Some(name) if name == &args.x => {
            return Err(Error::BadArgument {
                argument: format!("--y {name}"),
                message: "is the input of --x; give another".into(),
            });
        }
        Some(name) => Some(controller.input("--y", name)?),
        None => None,
    };
    let mut at = controller.range_midpoints();
    for held in &args.at {
        let bad = |message: String| Error::BadArgument {
            argument: format!("--at {held}"),
            message,
        };
        let (name, value) = held
            .split_once('=')
            .ok_or_else(|| bad("needs INPUT=VALUE".into()))?;
        let input = controller.input("--at", name)?;
        let value = value
            .trim()
            .parse::<f32>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| bad(format!("`{value}` is not a finite number")))?;
        // The controller clamps a state to the input's range: a value outside would draw the
        // surface at the range's end under a label saying otherwise.
        let [lo, hi] = controller.inputs[input].range;
        if !(lo..=hi).contains(&value) {
            return Err(bad(format!(
                "outside the range of `{name}`, {} to {}",
                crate::text::number(lo.into()),
                crate::text::number(hi.into())
            )));
        }
        at[input] = value;
    }
    let output = if args.critic {
        ActorOrCritic::Critic
    } else {
        ActorOrCritic::Actor
    };
    let samples = match y {
        Some(_) => SAMPLES_TWO_INPUTS,
        None => SAMPLES_ONE_INPUT,
    };
    let surface = Surface::sample(&controller, output, x, y, &at, samples);
    let held = surface.held_text(&controller);
    let what = match output {
        ActorOrCritic::Actor => "actor output u",
        ActorOrCritic::Critic => "critic value V",
    };
    // The colour bar's unit: the actor's from the file (earlier files do not say), the
    // critic's is the learner's return.
    let bar = match (output, controller.action) {
        (ActorOrCritic::Actor, Some(action)) => format!("u ({})", action.unit()),
        (ActorOrCritic::Actor, None) => "u".to_string(),
        (ActorOrCritic::Critic, _) => "V (return)".to_string(),
    };
    let title = format!(
        "{} of {}, {}{}",
        what,
        controller.agent,
        controller.whose,
        if held.is_empty() {
            String::new()
        } else {
            format!("\nheld: {held}")
        }
    );
    let panel = plots::SurfacePanel {
        caption: String::new(),
        surface: &surface,
    };
    let size = if y.is_some() { (640, 560) } else { (720, 480) };
    plots::surfaces(&args.out, &title, &[panel], &bar, size)?;
    let (lo, hi) = surface.extent();
    print(&format!(
        "{} of {} from {} to {} → {}\n",
        output.symbol(),
        controller.agent,
        crate::text::number(lo),
        crate::text::number(hi),
        args.out.display()
    ));
    Ok(())
}
