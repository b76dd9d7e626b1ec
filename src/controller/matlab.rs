//! MATLAB's Fuzzy Logic Toolbox `.fis` text (`readfis`): a `sugeno` system with `prod` AND,
//! `wtaver` defuzzification, one `[InputK]` per input with its MFs as `trapmf` shoulders (an
//! infinite outer foot) and `trimf`s, outputs `u` (the actor) and `V` (the critic) with one
//! `constant` MF per rule, and one `[Rules]` line per rule of the base.

use std::io::{self, Write};

use super::{ActorOrCritic, Controller, Membership, memberships, output_range};

/// Writes `controller` as a `.fis` file, numbers in full as `fll` writes them.
pub fn matlab_fis(controller: &Controller, out: &mut dyn Write) -> io::Result<()> {
    let rule_base = &controller.rule_base;
    writeln!(out, "[System]")?;
    writeln!(out, "Name='{}'", controller.agent)?;
    writeln!(out, "Type='sugeno'")?;
    writeln!(out, "Version=2.0")?;
    writeln!(out, "NumInputs={}", controller.inputs.len())?;
    writeln!(out, "NumOutputs=2")?;
    writeln!(out, "NumRules={}", rule_base.rules)?;
    writeln!(out, "AndMethod='prod'")?;
    writeln!(out, "OrMethod='probor'")?;
    writeln!(out, "ImpMethod='prod'")?;
    writeln!(out, "AggMethod='sum'")?;
    writeln!(out, "DefuzzMethod='wtaver'")?;
    for (i, input) in controller.inputs.iter().enumerate() {
        let [lo, hi] = input.range.map(f64::from);
        writeln!(out)?;
        writeln!(out, "[Input{}]", i + 1)?;
        writeln!(out, "Name='{}'", input.name)?;
        writeln!(out, "Range=[{lo} {hi}]")?;
        writeln!(out, "NumMFs={}", input.mfs)?;
        for (k, mf) in memberships(input).iter().enumerate() {
            let (kind, params) = match *mf {
                Membership::FallingShoulder { top, zero } => {
                    ("trapmf", format!("-Inf -Inf {top} {zero}"))
                }
                Membership::RisingShoulder { zero, top } => {
                    ("trapmf", format!("{zero} {top} Inf Inf"))
                }
                Membership::Triangle([a, b, c]) => ("trimf", format!("{a} {b} {c}")),
            };
            writeln!(out, "MF{}='mf{k}':'{kind}',[{params}]", k + 1)?;
        }
    }
    for (o, output) in [ActorOrCritic::Actor, ActorOrCritic::Critic]
        .into_iter()
        .enumerate()
    {
        let [lo, hi] = output_range(&controller.rules, output);
        writeln!(out)?;
        writeln!(out, "[Output{}]", o + 1)?;
        writeln!(out, "Name='{}'", output.symbol())?;
        writeln!(out, "Range=[{lo} {hi}]")?;
        writeln!(out, "NumMFs={}", rule_base.rules)?;
        for (r, &k) in controller.rules.iter().enumerate() {
            writeln!(
                out,
                "MF{}='r{r}':'constant',[{}]",
                r + 1,
                f64::from(output.of(k))
            )?;
        }
    }
    writeln!(out)?;
    writeln!(out, "[Rules]")?;
    // Antecedent MF indices (1-based), then each output's MF, (weight) : 1 for AND.
    for r in 0..rule_base.rules {
        let antecedent: Vec<String> = rule_base
            .mf_indices(r)
            .iter()
            .map(|m| (m + 1).to_string())
            .collect();
        writeln!(out, "{}, {} {} (1) : 1", antecedent.join(" "), r + 1, r + 1)?;
    }
    Ok(())
}
