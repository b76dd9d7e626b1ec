//! `facl bench`'s report: markdown tables of the machine, each task's roofline and points and
//! the scaling with inputs (printed), and the throughput figure (`--plot`), a function per
//! section.

use std::path::Path;

use super::document::{Align, Document, Table};
use super::plots;
use crate::bench::{BenchReport, Measurement, TaskBench};
use crate::error::Result;

/// The tables: the machine, then a section per task, the scaling with inputs and the FRT pass.
pub fn markdown(report: &BenchReport) -> String {
    let mut doc = Document::new();
    if report.stopped {
        doc.paragraph(
            "stopped before all its points (a signal): these are the points measured before it",
        );
    }
    machine(&mut doc, report);
    for task in &report.tasks {
        task_section(&mut doc, task);
    }
    inputs_section(&mut doc, report);
    if let Some(f) = &report.frt {
        doc.paragraph(&format!(
            "FRT {} → {} rules: fast path {:.4} s{}",
            f.source_rules,
            f.target_rules,
            f.fast_path_s,
            match (f.naive_s, f.identical) {
                (Some(n), Some(same)) => format!(
                    ", naive L_source × L_target loop {n:.2} s ({:.0}× slower; results {})",
                    n / f.fast_path_s,
                    if same { "identical" } else { "DIFFER" }
                ),
                _ => String::new(),
            }
        ));
    }
    doc.into_markdown()
}

/// The CPU's and each GPU's measured bandwidth and arithmetic rate.
fn machine(doc: &mut Document, report: &BenchReport) {
    let m = &report.machine;
    doc.paragraph(&format!(
        "machine: {} ({} threads, step built for {}); triad bandwidth {:.1} GB/s (1 thread) / {:.1} GB/s (all); \
         multiply-add {:.1} / {:.1} GFLOP/s; last-level cache {} MiB",
        m.cpu,
        m.threads,
        m.step_build,
        m.bandwidth_one_thread_gbs,
        m.bandwidth_all_threads_gbs,
        m.gflops_one_thread,
        m.gflops_all_threads,
        m.last_level_cache_bytes >> 20
    ));
    for g in &m.gpus {
        doc.paragraph(&format!(
            "{}: triad bandwidth {:.1} GB/s ({} MiB arrays); multiply-add {:.1} GFLOP/s; \
             instruction probe {:.2} G instructions/s, {:.1} instructions per spilled word",
            g.path,
            g.bandwidth_gbs,
            g.triad_array_bytes >> 20,
            g.gflops,
            g.instructions_per_s / 1e9,
            g.instructions_per_local_word
        ));
    }
}

/// A task's shape and rooflines, then its points against trials and against steps per
/// dispatch.
fn task_section(doc: &mut Document, task: &TaskBench) {
    let r = &task.roofline;
    doc.heading(
        3,
        &format!(
            "{} — inputs {:?}, rules {:?}, {} fired per agent-step, {:.1} KiB of weights per trial",
            task.task,
            task.inputs,
            task.rules,
            r.fired_rules_per_agent_step,
            task.weight_bytes_per_trial as f64 / 1024.0,
        ),
    );
    doc.paragraph(&format!(
        "roofline: {} B and {} flop per agent-step → CPU bound {:.1} M agent-steps/s ({})",
        r.bytes_per_agent_step,
        r.flops_per_agent_step,
        r.bound / 1e6,
        if r.cache_resident {
            "weights cache-resident: compute bound"
        } else {
            "min of memory and compute bounds"
        }
    ));
    for g in &task.gpu_rooflines {
        doc.paragraph(&format!(
            "roofline of {}: bound {:.1} M agent-steps/s (memory {:.1}, compute {:.1})",
            g.path,
            g.roofline.bound / 1e6,
            g.roofline.memory_bound / 1e6,
            g.roofline.compute_bound / 1e6
        ));
    }
    // The same trials and steps can be a point of both scalings; each table says which.
    for (caption, points) in [
        ("against trials", &task.points),
        ("against steps per dispatch", &task.dispatch_points),
    ] {
        if !points.is_empty() {
            doc.paragraph(&format!(
                "{caption} (steady state: the steps' time, setup apart):"
            ));
            doc.table(&points_table(points));
        }
    }
}

fn points_table(points: &[Measurement]) -> Table {
    let mut table = Table::aligned([
        ("path", Align::Text),
        ("trials", Align::Right),
        ("steps per dispatch", Align::Right),
        ("episodes", Align::Right),
        ("M agent-steps/s (median)", Align::Right),
        ("min–max", Align::Right),
        ("setup s", Align::Right),
        ("steps s", Align::Right),
        ("drains, of steps", Align::Right),
        ("M agent-steps/s with setup", Align::Right),
        ("M fired-rule updates/s", Align::Right),
        ("of bound", Align::Right),
        ("predicted M agent-steps/s (binds)", Align::Right),
        ("measured ÷ predicted", Align::Right),
        ("trials' occupancy", Align::Right),
        ("÷ predicted at occupancy", Align::Right),
    ]);
    for p in points {
        table.row(vec![
            p.path.clone(),
            p.trials.to_string(),
            p.steps_per_dispatch.map_or("—".into(), |s| s.to_string()),
            p.episodes.to_string(),
            format!("{:.2}", p.agent_steps_per_s / 1e6),
            format!(
                "{:.2}–{:.2}",
                p.agent_steps_per_s_min / 1e6,
                p.agent_steps_per_s_max / 1e6
            ),
            format!("{:.3}", p.setup_s),
            format!("{:.3}", p.steps_s),
            p.drain_s
                .map_or("—".into(), |d| format!("{:.1}%", 100.0 * d / p.steps_s)),
            format!("{:.2}", p.agent_steps_per_s_with_setup / 1e6),
            format!("{:.1}", p.fired_rule_updates_per_s / 1e6),
            format!("{:.1}%", 100.0 * p.fraction_of_bound),
            p.prediction.as_ref().map_or("—".into(), |c| {
                format!("{:.2} ({})", c.agent_steps_per_s / 1e6, c.binds.name())
            }),
            p.prediction.as_ref().map_or("—".into(), |c| {
                format!("{:.2}", c.measured_over_predicted)
            }),
            p.prediction
                .as_ref()
                .map_or("—".into(), |c| format!("{:.2}", c.trial_occupancy)),
            p.prediction.as_ref().map_or("—".into(), |c| {
                format!("{:.2}", c.measured_over_predicted_at_occupancy)
            }),
        ]);
    }
    table
}

/// Scaling with the controllers' inputs: each path's peak over trial counts, task by task in
/// order of fired rules per agent-step.
fn inputs_section(doc: &mut Document, report: &BenchReport) {
    let mut tasks: Vec<_> = report.tasks.iter().zip(series(report)).collect();
    tasks.sort_by(|(a, _), (b, _)| {
        a.roofline
            .fired_rules_per_agent_step
            .total_cmp(&b.roofline.fired_rules_per_agent_step)
    });
    doc.heading(3, "scaling with inputs n (peak over trial counts)");
    let mut table = Table::aligned([
        ("task", Align::Text),
        ("inputs n", Align::Text),
        ("fired per agent-step", Align::Right),
        ("path", Align::Text),
        ("trials", Align::Right),
        ("M agent-steps/s", Align::Right),
        ("M fired-rule updates/s", Align::Right),
    ]);
    for (task, (_, paths)) in tasks {
        let fired = task.roofline.fired_rules_per_agent_step;
        for path in paths {
            let Some(&(trials, rate, _, _)) = path.points.iter().max_by(|a, b| a.1.total_cmp(&b.1))
            else {
                continue;
            };
            table.row(vec![
                task.task.clone(),
                format!("{:?}", task.inputs),
                fired.to_string(),
                path.label,
                trials.to_string(),
                format!("{:.2}", rate / 1e6),
                format!("{:.1}", rate * fired / 1e6),
            ]);
        }
    }
    doc.table(&table);
}

/// `--plot`: agent-steps per second against trials, a panel per task, a line per path.
pub fn throughput_figure(path: &Path, report: &BenchReport) -> Result<()> {
    plots::throughput(
        path,
        "facl bench: throughput against trials",
        &series(report),
        (600 * report.tasks.len().max(1) as u32, 520),
    )
}

/// Per task, one series per engine path.
fn series(report: &BenchReport) -> Vec<(String, Vec<plots::ThroughputSeries>)> {
    report
        .tasks
        .iter()
        .map(|task| {
            let mut series: Vec<plots::ThroughputSeries> = Vec::new();
            for p in &task.points {
                let point = (
                    p.trials as f64,
                    p.agent_steps_per_s,
                    p.agent_steps_per_s_min,
                    p.agent_steps_per_s_max,
                );
                match series.iter_mut().find(|s| s.label == p.path) {
                    Some(s) => s.points.push(point),
                    None => series.push(plots::ThroughputSeries {
                        label: p.path.clone(),
                        points: vec![point],
                    }),
                }
            }
            let inputs: Vec<String> = task.inputs.iter().map(usize::to_string).collect();
            let caption = format!("{} (n = {})", task.description, inputs.join(" + "));
            (caption, series)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bench report of two tasks, a CPU and a GPU path, both scalings and the FRT pass.
    fn fixed_bench_report() -> crate::bench::BenchReport {
        use crate::bench::{
            BenchReport, FrtBench, GpuMachine, Machine, Measurement, PathRoofline, Prediction,
            Roofline, TaskBench,
        };
        use crate::engine::cost::Binding;
        let roofline = |fired: f64, resident: bool| Roofline {
            fired_rules_per_agent_step: fired,
            bytes_per_agent_step: 96.0 * fired,
            flops_per_agent_step: 40.0 * fired,
            memory_bound: 2.5e8 / fired,
            compute_bound: 9.0e8 / fired,
            cache_resident: resident,
            bound: 2.5e8 / fired,
        };
        let point = |path: &str, trials: u32, steps: Option<u32>, rate: f64| Measurement {
            path: path.into(),
            trials,
            steps_per_dispatch: steps,
            episodes: 12,
            agent_steps: 123_456,
            agent_steps_per_s: rate,
            agent_steps_per_s_min: rate * 0.9,
            agent_steps_per_s_max: rate * 1.2,
            setup_s: 0.0125,
            steps_s: 1.5,
            drain_s: steps.map(|_| 0.3),
            agent_steps_per_s_with_setup: rate * 0.8,
            fired_rule_updates_per_s: rate * 4.0,
            fraction_of_bound: 0.3712,
            prediction: steps.map(|_| Prediction {
                profile: "lavapipe",
                instructions_per_agent_step: 5_000.0,
                agent_steps_per_s: rate * 1.25,
                binds: Binding::Issue,
                measured_over_predicted: 0.8,
                trial_occupancy: 0.9,
                measured_over_predicted_at_occupancy: 0.8 / 0.9,
            }),
        };
        let task = |name: &str, inputs: Vec<usize>, fired: f64, gpu: bool| TaskBench {
            task: name.into(),
            description: format!("{name} in words"),
            learners: inputs.len(),
            rules: inputs.iter().map(|n| 7usize.pow(*n as u32)).collect(),
            inputs,
            weight_bytes_per_trial: 20_480,
            roofline: roofline(fired, !gpu),
            gpu_rooflines: if gpu {
                vec![PathRoofline {
                    path: "gpu 0".into(),
                    roofline: roofline(fired, false),
                }]
            } else {
                Vec::new()
            },
            points: vec![
                point("cpu 1 thread", 1, None, 3.2e6 / fired),
                point("cpu 1 thread", 4, None, 3.4e6 / fired),
                point("gpu 0", 4, Some(250), 1.1e7 / fired),
            ],
            dispatch_points: if gpu {
                vec![
                    point("gpu 0", 1024, Some(10), 5.0e6),
                    point("gpu 0", 1024, Some(250), 9.5e6),
                ]
            } else {
                Vec::new()
            },
        };
        BenchReport {
            stopped: false,
            machine: Machine {
                cpu: "Test CPU".into(),
                threads: 2,
                step_build: "avx2".into(),
                bandwidth_one_thread_gbs: 12.34,
                bandwidth_all_threads_gbs: 20.5,
                gflops_one_thread: 8.25,
                gflops_all_threads: 16.5,
                last_level_cache_bytes: 32 << 20,
                gpus: vec![GpuMachine {
                    path: "gpu 0".into(),
                    triad_array_bytes: 64 << 20,
                    bandwidth_gbs: 300.0,
                    gflops: 5000.0,
                    instructions_per_s: 2.5e10,
                    instructions_per_local_word: 3.0,
                }],
            },
            adapters: Vec::new(),
            tasks: vec![
                task("pursuit_1v3", vec![7], 128.0, true),
                task("pursuit_1v1", vec![3, 2], 6.0, false),
            ],
            frt: Some(FrtBench {
                source_rules: 490,
                target_rules: 1_176_490,
                fast_path_s: 0.0123,
                naive_s: Some(4.5),
                identical: Some(true),
            }),
        }
    }

    #[test]
    fn tables_are_markdown_with_numbers_right_aligned() {
        let text = markdown(&fixed_bench_report());
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "machine: Test CPU (2 threads, step built for avx2); triad bandwidth 12.3 GB/s (1 \
             thread) / 20.5 GB/s (all); multiply-add 8.2 / 16.5 GFLOP/s; last-level cache 32 MiB"
        );
        assert!(lines.contains(
            &"|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
        ));
        // A GPU point has its drains' share (0.3 s of its 1.5 s of steps) and its prediction beside
        // it, with its trials' occupancy and the ratio at it; a CPU point none of these.
        assert!(lines.contains(
            &"| gpu 0 | 1024 | 250 | 12 | 9.50 | 8.55–11.40 | 0.013 | 1.500 | 20.0% | 7.60 | 38.0 | 37.1% | 11.88 (instruction issue) | 0.80 | 0.90 | 0.89 |"
        ));
        assert!(lines.contains(
            &"| cpu 1 thread | 1 | — | 12 | 0.53 | 0.48–0.64 | 0.013 | 1.500 | — | 0.43 | 2.1 | 37.1% | — | — | — | — |"
        ));
        // The task of fewer fired rules first, each path at its peak.
        let scaling = lines
            .iter()
            .position(|l| l.starts_with("### scaling with inputs"))
            .unwrap();
        assert_eq!(lines[scaling + 3], "|---|---|---:|---|---:|---:|---:|");
        assert_eq!(
            lines[scaling + 4],
            "| pursuit_1v1 | [3, 2] | 6 | cpu 1 thread | 4 | 0.57 | 3.4 |"
        );
        assert!(
            text.ends_with("(366× slower; results identical)\n"),
            "{text}"
        );
    }
}
