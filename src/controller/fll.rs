//! fuzzylite's FLL text (read by fuzzylite and pyfuzzylite): one input variable per input with
//! its MFs as `Ramp` shoulders and `Triangle`s, outputs `u` (the actor) and `V` (the critic)
//! with one `Constant` term per rule, `WeightedAverage TakagiSugeno` defuzzification, and one
//! rule per rule of the base with `AlgebraicProduct` conjunction: exactly eq. 3 and eq. 9.

use std::io::{self, Write};

use super::{ActorOrCritic, Controller, Membership, memberships, output_range};

/// Writes `controller` as FLL. Numbers are written in full (`f64` shortest round trip of the
/// `f32` values), so the file evaluates as the engine does to rounding.
pub fn fll(controller: &Controller, out: &mut dyn Write) -> io::Result<()> {
    writeln!(out, "Engine: {}", controller.agent)?;
    writeln!(
        out,
        "  description: FACL actor (u) and critic (V) of {}, {}",
        controller.agent, controller.provenance
    )?;
    for input in &controller.inputs {
        let [lo, hi] = input.range.map(f64::from);
        writeln!(out, "InputVariable: {}", input.name)?;
        writeln!(out, "  enabled: true")?;
        writeln!(out, "  range: {lo} {hi}")?;
        writeln!(out, "  lock-range: false")?;
        for (k, mf) in memberships(input).iter().enumerate() {
            match *mf {
                // fuzzylite's Ramp runs from degree 0 at its first point to 1 at its second.
                Membership::FallingShoulder { top, zero }
                | Membership::RisingShoulder { zero, top } => {
                    writeln!(out, "  term: mf{k} Ramp {zero} {top}")?
                }
                Membership::Triangle([a, b, c]) => {
                    writeln!(out, "  term: mf{k} Triangle {a} {b} {c}")?
                }
            }
        }
    }
    for output in [ActorOrCritic::Actor, ActorOrCritic::Critic] {
        let [lo, hi] = output_range(&controller.rules, output);
        writeln!(out, "OutputVariable: {}", output.symbol())?;
        writeln!(out, "  enabled: true")?;
        writeln!(out, "  range: {lo} {hi}")?;
        writeln!(out, "  lock-range: false")?;
        writeln!(out, "  aggregation: none")?;
        writeln!(out, "  defuzzifier: WeightedAverage TakagiSugeno")?;
        writeln!(out, "  default: nan")?;
        writeln!(out, "  lock-previous: false")?;
        for (r, &k) in controller.rules.iter().enumerate() {
            writeln!(out, "  term: r{r} Constant {}", f64::from(output.of(k)))?;
        }
    }
    writeln!(out, "RuleBlock: rules")?;
    writeln!(out, "  enabled: true")?;
    writeln!(out, "  conjunction: AlgebraicProduct")?;
    writeln!(out, "  disjunction: none")?;
    writeln!(out, "  implication: none")?;
    writeln!(out, "  activation: General")?;
    let rule_base = &controller.rule_base;
    for r in 0..rule_base.rules {
        write!(out, "  rule: if")?;
        for (i, m) in rule_base.mf_indices(r).into_iter().enumerate() {
            let and = if i == 0 { "" } else { " and" };
            write!(out, "{and} {} is mf{m}", controller.inputs[i].name)?;
        }
        writeln!(out, " then u is r{r} and V is r{r}")?;
    }
    Ok(())
}
