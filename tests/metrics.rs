//! Transfer metrics on hand-made curves with known answers, the bootstrap, the paired comparison
//! on real CPU-engine trials, the rational capture point, the report and the figures.

use std::path::Path;

use facl::config::{GameInstance, Task, read_table, set_key};
use facl::engine::{TrialJob, TrialResult, cpu};
use facl::games::Outcome;
use facl::games::territory::{self, TerritoryParams, apollonius_circle};
use facl::metrics::{self, Better, Curve, Effect, MetricsOptions, Threshold, ThresholdBase};
use facl::report::{Document, plots, transfer_metrics};
use nalgebra::Vector2;

fn task(path: &str, trials: i64, episodes: i64) -> Task {
    let path = Path::new(path);
    let mut table = read_table(path).unwrap();
    set_key(&mut table, "run.trials", toml::Value::Integer(trials)).unwrap();
    set_key(&mut table, "run.episodes", toml::Value::Integer(episodes)).unwrap();
    Task::from_table(path, table).unwrap()
}

fn train(task: &Task, record: &[u32]) -> Vec<TrialResult> {
    let jobs: Vec<_> = TrialJob::every_trial(task)
        .into_iter()
        .map(|job| TrialJob { record, ..job })
        .collect();
    cpu::run(&jobs, &|_| {}).unwrap()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()))
}

#[test]
fn window_metrics_of_a_ramp() {
    let ramp: Vec<f64> = (0..10).map(f64::from).collect();
    assert!(close(metrics::initial_performance(&ramp, 3), 1.0));
    assert!(close(metrics::asymptotic_performance(&ramp, 3), 8.0));
    assert!(close(metrics::total_reward(&ramp), 45.0));
    assert_eq!(metrics::moving_average(&ramp, 2)[..3], [0.5, 1.5, 2.5]);
}

#[test]
fn time_to_threshold_counts_episodes_until_the_smoothed_curve_arrives() {
    let ramp: Vec<f64> = (0..10).map(f64::from).collect();
    // Moving average of 2 is i + 0.5 at window i; 4.5 ≥ 4 first at window 4, i.e. episode 6.
    assert_eq!(
        metrics::time_to_threshold(&ramp, 2, 4.0, Better::Higher),
        Some(6)
    );
    assert_eq!(
        metrics::time_to_threshold(&ramp, 1, 0.0, Better::Higher),
        Some(1)
    );
    assert_eq!(
        metrics::time_to_threshold(&ramp, 2, 9.0, Better::Higher),
        None
    );
    // Steps falling from 10 to 1: fewer is better, 5 is first reached at episode 6.
    let steps: Vec<f64> = (1..=10).rev().map(f64::from).collect();
    assert_eq!(
        metrics::time_to_threshold(&steps, 1, 5.0, Better::Lower),
        Some(6)
    );
    assert_eq!(
        metrics::time_to_threshold(&steps, 1, 0.5, Better::Lower),
        None
    );
    // It must stay: a curve that starts above the threshold and falls below never reaches it,
    // and one that oscillates reaches it when it settles.
    let falling = [5.0, 5.0, 0.0, 0.0, 0.0];
    assert_eq!(
        metrics::time_to_threshold(&falling, 1, 4.0, Better::Higher),
        None
    );
    let settling = [0.0, 5.0, 0.0, 5.0, 5.0, 5.0];
    assert_eq!(
        metrics::time_to_threshold(&settling, 1, 4.0, Better::Higher),
        Some(4)
    );
}

#[test]
fn transfer_ratio_measures_areas_above_the_common_worst_level() {
    // Negative returns: areas above b = −3 are 2 + 2 and 0 + 2.
    assert_eq!(
        metrics::transfer_ratio(&[-1.0, -1.0], &[-3.0, -1.0], -3.0, Better::Higher),
        Some(2.0)
    );
    // Steps: the worst level is the most steps, 10; areas below it are 5 + 5 and 0 + 4.
    assert_eq!(
        metrics::transfer_ratio(&[5.0, 5.0], &[10.0, 6.0], 10.0, Better::Lower),
        Some(2.5)
    );
    // A scratch curve that stays at the baseline has no area to compare with.
    assert_eq!(
        metrics::transfer_ratio(&[-1.0], &[-3.0], -3.0, Better::Higher),
        None
    );
}

/// Deterministic values spread over [0, 1) (golden-ratio sequence).
fn spread(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| (i as f64 * 0.618_033_988_75).fract())
        .collect()
}

#[test]
fn bootstrap_interval_holds_the_mean_shrinks_with_trials_and_repeats() {
    let options = MetricsOptions::default();
    let few = metrics::bootstrap_mean(&spread(10), &options).unwrap();
    let many = metrics::bootstrap_mean(&spread(1000), &options).unwrap();
    for e in [few, many] {
        assert!(e.lo < e.mean && e.mean < e.hi, "{e:?}");
    }
    assert!(close(few.mean, spread(10).iter().sum::<f64>() / 10.0));
    assert!(
        many.hi - many.lo < (few.hi - few.lo) / 5.0,
        "{few:?} {many:?}"
    );
    // Standard error of the mean of a uniform: 1/√(12·1000) ≈ 0.0091; a 95% interval ≈ ±0.018.
    assert!(
        (many.hi - many.lo - 2.0 * 1.96 * 0.00913).abs() < 0.006,
        "{many:?}"
    );
    assert_eq!(metrics::bootstrap_mean(&spread(10), &options).unwrap(), few);
    let one = metrics::bootstrap_mean(&[3.5], &options).unwrap();
    assert_eq!((one.lo, one.mean, one.hi, one.n), (3.5, 3.5, 3.5, 1));
    assert!(metrics::bootstrap_mean(&[], &options).is_none());
}

#[test]
fn identical_conditions_have_no_effect() {
    let task = task("configs/pursuit_1v1.toml", 3, 40);
    let trials = train(&task, &[]);
    let options = MetricsOptions {
        window: 10,
        smoothing: 5,
        resamples: 500,
        ..Default::default()
    };
    let report = metrics::compare(&task, &trials, &trials, &options).unwrap();
    assert_eq!(
        (report.transfer_trials, report.scratch_trials, report.pairs),
        (3, 3, 3)
    );
    let curves: Vec<Vec<f64>> = trials
        .iter()
        .map(|t| t.episodes.iter().map(|e| f64::from(e.returns[0])).collect())
        .collect();
    // Threshold W + 0.9·(F − W): W the worst point of the mean 5-episode moving average.
    let last = curves
        .iter()
        .map(|c| metrics::asymptotic_performance(c, 10))
        .sum::<f64>()
        / 3.0;
    let smoothed: Vec<Vec<f64>> = curves
        .iter()
        .map(|c| metrics::moving_average(c, 5))
        .collect();
    let worst = (0..smoothed[0].len())
        .map(|e| smoothed.iter().map(|c| c[e]).sum::<f64>() / 3.0)
        .fold(f64::INFINITY, f64::min);
    assert!(close(report.threshold, worst + 0.9 * (last - worst)));
    // threshold_from = "first": the way starts at the initial performance instead.
    let initial = curves
        .iter()
        .map(|c| metrics::initial_performance(c, 10))
        .sum::<f64>()
        / 3.0;
    let from_first = MetricsOptions {
        threshold_from: Some(ThresholdBase::First),
        ..options.clone()
    };
    let first = metrics::compare(&task, &trials, &trials, &from_first).unwrap();
    assert!(close(first.threshold, initial + 0.9 * (last - initial)));
    assert!(first.threshold != report.threshold);
    for row in &report.rows {
        let effect = row
            .effect
            .unwrap_or_else(|| panic!("{} has no effect", row.key));
        let null = row.effect_kind.null();
        assert_eq!(
            (effect.mean, effect.lo, effect.hi),
            (null, null, null),
            "{}",
            row.key
        );
        assert!(!row.significant, "{}", row.key);
        assert_eq!(row.transfer, row.scratch, "{}", row.key);
    }
    let jumpstart = report.rows.iter().find(|r| r.key == "jumpstart").unwrap();
    assert!(close(jumpstart.transfer.unwrap().mean, initial));
    let ratio = report
        .rows
        .iter()
        .find(|r| r.key == "transfer_ratio")
        .unwrap();
    assert_eq!(ratio.effect_kind, Effect::Ratio);
    let rates: f64 = ["escape", "capture", "cap"]
        .iter()
        .map(|o| {
            report
                .rows
                .iter()
                .find(|r| r.key == format!("rate_{o}_last"))
                .unwrap()
                .transfer
                .unwrap()
                .mean
        })
        .sum();
    assert!(close(rates, 1.0));

    let per_escape: Vec<f64> = trials
        .iter()
        .filter_map(|t| {
            let steps: Vec<f64> = t.episodes[30..]
                .iter()
                .filter(|e| e.outcome == Outcome::Escape)
                .map(|e| f64::from(e.steps))
                .collect();
            (!steps.is_empty()).then(|| steps.iter().sum::<f64>() / steps.len() as f64)
        })
        .collect();
    let row = report
        .rows
        .iter()
        .find(|r| r.key == "steps_per_escape_last")
        .unwrap();
    let estimate = row.transfer.unwrap();
    assert_eq!(estimate.n, per_escape.len());
    assert!(close(
        estimate.mean,
        per_escape.iter().sum::<f64>() / per_escape.len() as f64
    ));

    let text = metrics_section(&report);
    // Three pairs are too few for a verdict either way; identical conditions give p = 1.
    assert!(
        text.contains("| 1 [1, 1] (ratio) | 1 | 1 | too few pairs |"),
        "{text}"
    );
    assert!(
        text.contains("no effect can be marked however large"),
        "{text}"
    );
    let verdict = transfer_metrics::verdict(&report);
    assert!(
        verdict.starts_with(
            "**Verdict.** No difference in time to threshold that these trials can resolve: FRT − \
             scratch 0 [0, 0] episodes, 3 pairs"
        ),
        "{verdict}"
    );
    assert!(
        verdict.contains("Its final level is not distinguishable from scratch's over the last"),
        "{verdict}"
    );
    assert!(!text.contains("Capture position"));
    let json: serde_json::Value = serde_json::to_value(&report).unwrap();
    assert_eq!(json["rows"].as_array().unwrap().len(), report.rows.len());
    assert_eq!(json["options"]["window"], 10);
}

#[test]
fn a_paired_improvement_is_significant() {
    // Ten pairs: the sign-flip test's smallest p, 2 / 2¹⁰, survives Holm over the rows.
    let task = task("configs/pursuit_1v1.toml", 10, 40);
    let scratch = train(&task, &[]);
    // The same trials, every return raised by 2 from episode 10 on: a known effect on each metric.
    let mut transfer = scratch.clone();
    for trial in &mut transfer {
        for e in &mut trial.episodes[10..] {
            e.returns[0] += 2.0;
        }
    }
    let options = MetricsOptions {
        window: 10,
        smoothing: 5,
        resamples: 500,
        ..Default::default()
    };
    let report = metrics::compare(&task, &transfer, &scratch, &options).unwrap();
    let effect = |key: &str| report.rows.iter().find(|r| r.key == key).unwrap();
    assert!(close(effect("jumpstart").effect.unwrap().mean, 0.0));
    let asymptotic = effect("asymptotic");
    assert!((asymptotic.effect.unwrap().mean - 2.0).abs() < 1e-4 && asymptotic.significant);
    assert_eq!(asymptotic.p, Some(2.0 / 1024.0));
    let p_holm = asymptotic.p_holm.unwrap();
    assert!(p_holm > 2.0 / 1024.0 && p_holm <= 0.05, "{p_holm}");
    let total = effect("total");
    assert!((total.effect.unwrap().mean - 60.0).abs() < 1e-3 && total.significant);
    assert!(effect("transfer_ratio").effect.unwrap().mean > 1.0);
    // The same effect on two pairs is shown but never marked: their interval is as narrow as
    // their spread, whatever the truth, and the sign-flip p cannot fall below 1/2.
    let (few_transfer, few_scratch) = (&transfer[..2], &scratch[..2]);
    let few = metrics::compare(&task, few_transfer, few_scratch, &options).unwrap();
    let total = few.rows.iter().find(|r| r.key == "total").unwrap();
    assert!(total.effect.unwrap().excludes(0.0) && !total.significant);
}

#[test]
fn default_territory_starts_give_the_spec_capture_point() {
    let params = TerritoryParams::default();
    let point = territory::rational_capture_point(&params).unwrap();
    assert!(
        (point.x + 6.0).abs() < 0.1 && (point.y - 3.3).abs() < 0.1,
        "{point}"
    );
    assert!((point.norm() - 6.8).abs() < 0.05, "{}", point.norm());
}

#[test]
fn two_guard_capture_point_is_the_nearest_point_the_invader_owns() {
    let params = TerritoryParams {
        guard_starts: vec![[2.0, 0.0], [0.0, 2.0]],
        invader_guard_weights: vec![1.0, 1.0],
        ..Default::default()
    };
    let point = territory::rational_capture_point(&params).unwrap();
    // Brute force: points on either Apollonius circle that lie outside both discs.
    let invader = Vector2::new(-15.0, 10.0);
    let circles: Vec<_> = params
        .guard_starts
        .iter()
        .map(|g| {
            apollonius_circle(
                invader,
                1.3,
                Vector2::new(f64::from(g[0]), f64::from(g[1])),
                1.0,
            )
        })
        .collect();
    let nearest = circles
        .iter()
        .flat_map(|&(c, r)| {
            (0..200_000).map(move |k| {
                let a = k as f64 / 200_000.0 * std::f64::consts::TAU;
                c + Vector2::new(a.cos(), a.sin()) * r
            })
        })
        .filter(|p| circles.iter().all(|(c, r)| (p - c).norm() >= r - 1e-9))
        .map(|p| p.norm())
        .fold(f64::INFINITY, f64::min);
    assert!(
        (point.norm() - nearest).abs() < 1e-3,
        "{} vs {nearest}",
        point.norm()
    );
    // The second guard pushes the point beyond the first guard's own.
    assert!(
        point.norm()
            > territory::rational_capture_point(&TerritoryParams::default())
                .unwrap()
                .norm()
    );
}

#[test]
fn a_faster_guard_with_the_territory_outside_gives_no_capture_point() {
    let params = TerritoryParams {
        invader_start: [1.5, 0.0],
        guard_starts: vec![[-30.0, 0.0]],
        ..Default::default()
    };
    assert!(territory::rational_capture_point(&params).is_none());
}

#[test]
fn options_deserialize_with_defaults_and_reject_unknown_keys() {
    let options: MetricsOptions = toml::from_str(
        "window = 30\nthreshold = { value = -80.0 }\ncurve = { return = { learner = \"evader\" } }",
    )
    .unwrap();
    assert_eq!(options.window, 30);
    assert_eq!(options.threshold, Threshold::Value(-80.0));
    assert_eq!(
        options.curve,
        Some(Curve::Return {
            learner: "evader".into()
        })
    );
    assert_eq!(options.resamples, MetricsOptions::default().resamples);
    let steps: MetricsOptions = toml::from_str("curve = \"steps\"").unwrap();
    assert_eq!(steps.curve, Some(Curve::Steps));
    assert!(toml::from_str::<MetricsOptions>("windows = 3").is_err());
    let first: MetricsOptions = toml::from_str("threshold_from = \"first\"").unwrap();
    assert_eq!(first.threshold_from, Some(ThresholdBase::First));
    assert!(toml::from_str::<MetricsOptions>("threshold_from = \"best\"").is_err());
    let fixed_from: MetricsOptions =
        toml::from_str("threshold = { value = -80.0 }\nthreshold_from = \"worst\"").unwrap();
    assert_eq!(fixed_from.validate(100).unwrap_err().key, "threshold_from");

    let task = task("configs/pursuit_1v1.toml", 1, 20);
    let error = metrics::compare(&task, &[], &[], &MetricsOptions::default()).unwrap_err();
    assert_eq!(error.key, "window");
    let unknown = MetricsOptions {
        curve: Some(Curve::Return {
            learner: "guard1".into(),
        }),
        window: 5,
        smoothing: 5,
        ..Default::default()
    };
    let error = metrics::resolve_curve(&task, &unknown).unwrap_err();
    assert!(
        error.message.contains("allowed: evader"),
        "{}",
        error.message
    );
}

/// Width and height from a PNG's IHDR chunk, after checking the signature.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is not a PNG",
        path.display()
    );
    assert_eq!(&bytes[12..16], b"IHDR");
    let word = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
    (word(16), word(20))
}

#[test]
fn territory_report_and_figures() {
    let task = task("configs/territory_1v2.toml", 2, 30);
    let trials = train(&task, &[0, 29]);
    let options = MetricsOptions {
        window: 10,
        smoothing: 5,
        resamples: 200,
        ..Default::default()
    };
    let report = metrics::compare(&task, &trials, &trials, &options).unwrap();
    assert_eq!(report.curve.better, Better::Lower);
    let GameInstance::Territory(game) = &task.game else {
        unreachable!()
    };
    let point = territory::rational_capture_point(&game.params).unwrap();
    assert_eq!(report.capture_point, Some([point.x, point.y]));

    let text = metrics_section(&report);
    assert!(text.contains("### Definitions"));
    assert!(text.contains("| time to threshold (episodes; a trial that never reaches it counts the run's length) | lower |"));
    assert_eq!(
        text.lines()
            .filter(|l| l.starts_with("| ") && !l.starts_with("| Metric"))
            .count(),
        report.rows.len()
    );

    let dir = tempfile::tempdir().unwrap();
    let curve = metrics::resolve_curve(&task, &options).unwrap();
    let band = metrics::learning_curve(&trials, &curve, &options);
    assert_eq!(band.mean.len(), 30 - 5 + 1);
    assert!(
        band.lo
            .iter()
            .zip(&band.mean)
            .zip(&band.hi)
            .all(|((l, m), h)| l <= m && m <= h)
    );
    let curves = dir.path().join("curves.png");
    plots::transfer_curves(
        &curves,
        "territory 1 vs 2",
        "steps per episode",
        &band,
        &band,
        Some(plots::ThresholdMarks {
            level: 500.0,
            reached: [None, None],
        }),
        (1200, 500),
    )
    .unwrap();
    assert_eq!(png_size(&curves), (1200, 500));
    let figure =
        plots::TrajectoryFigure::for_task(&task, &trials[1].trajectories[1], "trial 1, episode 29");
    assert_eq!(figure.bodies.len(), 3);
    let path = dir.path().join("trajectory.png");
    plots::trajectory(&path, &figure, (700, 700)).unwrap();
    assert_eq!(png_size(&path), (700, 700));

    // A figure that cannot be drawn is an error and leaves no file, staged or final, behind.
    let empty = facl::engine::Trajectory {
        episode: 0,
        steps: Vec::new(),
    };
    let failed = dir.path().join("empty.png");
    let figure = plots::TrajectoryFigure::for_task(&task, &empty, "no steps");
    assert!(plots::trajectory(&failed, &figure, (300, 300)).is_err());
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|name| name.contains("empty"))
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
}

/// Kaplan–Meier medians with the log-log Brookmeyer–Crowley interval on the classic two-arm
/// remission data of Freireich et al. (1963; `gehan` in R's MASS), as R's `survfit(...,
/// conf.type = "log-log")` gives them (and an independent computation checked): 6-MP median 23
/// weeks [13, NA], placebo 8 [4, 11].
#[test]
fn kaplan_meier_medians_match_the_remission_data() {
    let times = |data: &[(f64, bool)]| -> Vec<metrics::TrialTime> {
        data.iter()
            .map(|&(time, reached)| metrics::TrialTime { time, reached })
            .collect()
    };
    let drug = times(&[
        (6.0, true),
        (6.0, true),
        (6.0, true),
        (6.0, false),
        (7.0, true),
        (9.0, false),
        (10.0, true),
        (10.0, false),
        (11.0, false),
        (13.0, true),
        (16.0, true),
        (17.0, false),
        (19.0, false),
        (20.0, false),
        (22.0, true),
        (23.0, true),
        (25.0, false),
        (32.0, false),
        (32.0, false),
        (34.0, false),
        (35.0, false),
    ]);
    let placebo = times(
        &[
            1, 1, 2, 2, 3, 4, 4, 5, 5, 8, 8, 8, 8, 11, 11, 12, 12, 15, 17, 22, 23,
        ]
        .map(|t| (f64::from(t), true)),
    );
    let m = metrics::survival_median(&drug);
    assert_eq!((m.median, m.lo, m.hi), (Some(23.0), Some(13.0), None));
    assert_eq!((m.reached, m.trials), (9, 21));
    let m = metrics::survival_median(&placebo);
    assert_eq!((m.median, m.lo, m.hi), (Some(8.0), Some(4.0), Some(11.0)));
    // Ten trials all reaching, at 1, 2, …, 10: the interval closes (the log transform's upper
    // end would stay open until S = 0). S(8) = 0.2, v = 0.4 / ln²0.2, 0.2^exp(−z√v) = 0.475.
    let ten = times(&(1..=10).map(|t| (f64::from(t), true)).collect::<Vec<_>>());
    let m = metrics::survival_median(&ten);
    assert_eq!((m.median, m.lo, m.hi), (Some(5.5), Some(1.0), Some(8.0)));
    // A median over a flat half (3 of 6 reached, the rest censored later): the midpoint.
    let half = times(&[
        (2.0, true),
        (4.0, true),
        (6.0, true),
        (8.0, true),
        (9.0, false),
        (10.0, true),
    ]);
    assert_eq!(metrics::survival_median(&half).median, Some(7.0));
}

/// `ratio_reference` adds a transfer ratio measured above a stated level beside the data-chosen
/// one: each pair's value is the ratio of its areas above the stated level, and it is reported
/// only when asked for.
#[test]
fn a_fixed_reference_gives_a_second_transfer_ratio() {
    let task = task("configs/pursuit_1v1.toml", 3, 40);
    let mut other = read_table(Path::new("configs/pursuit_1v1.toml")).unwrap();
    set_key(&mut other, "run.trials", toml::Value::Integer(3)).unwrap();
    set_key(&mut other, "run.episodes", toml::Value::Integer(40)).unwrap();
    set_key(&mut other, "run.seed", toml::Value::Integer(2)).unwrap();
    let other = Task::from_table(Path::new("configs/pursuit_1v1.toml"), other).unwrap();
    let (transfer, scratch) = (train(&task, &[]), train(&other, &[]));
    let base = MetricsOptions {
        window: 10,
        smoothing: 5,
        resamples: 200,
        ..Default::default()
    };
    let without = metrics::compare(&task, &transfer, &scratch, &base).unwrap();
    assert!(!without.rows.iter().any(|r| r.key == "transfer_ratio_fixed"));
    let reference = -1000.0;
    let options = MetricsOptions {
        ratio_reference: Some(reference),
        ..base
    };
    let report = metrics::compare(&task, &transfer, &scratch, &options).unwrap();
    let row = report
        .rows
        .iter()
        .find(|r| r.key == "transfer_ratio_fixed")
        .unwrap();
    assert_eq!(row.effect_kind, Effect::Ratio);
    let returns = |t: &TrialResult| -> Vec<f64> {
        t.episodes.iter().map(|e| f64::from(e.returns[0])).collect()
    };
    for (value, (t, s)) in row
        .transfer_values
        .iter()
        .zip(transfer.iter().zip(&scratch))
    {
        let expected =
            metrics::transfer_ratio(&returns(t), &returns(s), reference, Better::Higher).unwrap();
        assert!(close(value.value, expected), "{value:?} vs {expected}");
    }
    let fixed: MetricsOptions = toml::from_str("ratio_reference = -1000.0").unwrap();
    assert_eq!(fixed.ratio_reference, Some(-1000.0));
}

/// The exact sign-flip test and Holm's adjustment on values with known answers.
#[test]
fn sign_flip_and_holm_give_known_p() {
    let options = MetricsOptions::default();
    // Ten positive differences: only the identity and the all-flipped relabelling are as extreme.
    let all_up: Vec<f64> = (1..=10).map(f64::from).collect();
    assert_eq!(
        metrics::sign_flip_mean_p(&all_up, &options),
        Some(2.0 / 1024.0)
    );
    // 1, 2, 3 with the 1 negative: |sum| = 4 is reached by sums ±4 and ±6 of the 8 relabellings.
    assert_eq!(
        metrics::sign_flip_mean_p(&[-1.0, 2.0, 3.0], &options),
        Some(0.5)
    );
    // Above `EXACT_PAIRS` the test draws relabellings: 30 positive values give (1 + 0)/(1 + B).
    let many: Vec<f64> = (1..=30).map(f64::from).collect();
    let p = metrics::sign_flip_mean_p(&many, &options).unwrap();
    assert!(close(p, 1.0 / (1.0 + options.resamples as f64)), "{p}");
    let adjusted = metrics::holm(&[Some(0.01), Some(0.04), Some(0.03), None]);
    let expected = [Some(0.03), Some(0.06), Some(0.06), None];
    for (a, e) in adjusted.iter().zip(expected) {
        assert!(a.zip(e).is_none_or(|(a, e)| close(a, e)) && a.is_some() == e.is_some());
    }
}

/// Coverage of the intervals the reports print, by simulation: for each distribution and trial
/// count, the share of 4,000 samples whose 95% interval holds the true mean (true median for
/// the Kaplan–Meier interval; the sign-flip test's rejection rate under no effect). The studentized bootstrap is what `bootstrap_mean` computes; the
/// percentile bootstrap and Student's t are computed here only to show why it was chosen. The
/// table is docs/statistics.md's (`cargo test --release --test metrics interval_coverage --
/// --nocapture`). With 4,000 samples a coverage's standard error is 0.34 points.
#[test]
fn interval_coverage() {
    use rand::rngs::Xoshiro256PlusPlus;
    use rand::{RngExt, SeedableRng};
    use rand_distr::{Distribution, Exp, LogNormal, Normal};

    const SAMPLES: usize = 4000;
    let options = MetricsOptions {
        resamples: 1999,
        ..Default::default()
    };
    // (name, draw, true mean, true median). "censored-like": an exponential time capped at 1.5
    // (22% of draws sit at the cap), as time to threshold is capped at the run's length.
    type Draw = Box<dyn Fn(&mut Xoshiro256PlusPlus) -> f64>;
    let normal = Normal::new(0.0, 1.0).unwrap();
    let lognormal = LogNormal::new(0.0, 1.0).unwrap();
    let mild = LogNormal::new(0.0, 0.5).unwrap();
    let exponential = Exp::new(1.0).unwrap();
    let cap = 1.5_f64;
    // lognormal(0, 1) (skewness 6.2) is shown but not held to the band: no interval for a mean
    // reaches 93% at n = 10 there, and docs/statistics.md says so.
    let distributions: Vec<(&str, Draw, f64, bool)> = vec![
        ("normal", Box::new(move |r| normal.sample(r)), 0.0, true),
        (
            "lognormal(0, 0.5)",
            Box::new(move |r| mild.sample(r)),
            0.125_f64.exp(),
            true,
        ),
        (
            "exponential",
            Box::new(move |r| exponential.sample(r)),
            1.0,
            true,
        ),
        (
            "exponential capped at 1.5",
            Box::new(move |r| exponential.sample(r).min(cap)),
            1.0 - (-cap).exp(),
            true,
        ),
        (
            "lognormal(0, 1)",
            Box::new(move |r| lognormal.sample(r)),
            0.5_f64.exp(),
            false,
        ),
    ];
    // The band 93–97%, widened by two Monte Carlo standard errors of a 95% coverage.
    let slack = 200.0 * (0.95 * 0.05 / SAMPLES as f64).sqrt();
    let band = 93.0 - slack..=97.0 + slack;
    // Student's t quantiles t(0.975, n − 1) for the two trial counts.
    let student = |n: usize| if n == 10 { 2.262_157 } else { 2.045_230 };
    let percentile = |values: &[f64], rng: &mut Xoshiro256PlusPlus| {
        let n = values.len();
        let mut means: Vec<f64> = (0..options.resamples)
            .map(|_| (0..n).map(|_| values[rng.random_range(0..n)]).sum::<f64>() / n as f64)
            .collect();
        means.sort_by(f64::total_cmp);
        let at = |p: f64| means[(p * (means.len() - 1) as f64).round() as usize];
        (at(0.025), at(0.975))
    };
    println!("| distribution | n | studentized bootstrap | percentile bootstrap | Student t |");
    println!("|---|---|---|---|---|");
    let mut failures = Vec::new();
    for (name, draw, truth, held) in &distributions {
        for n in [10, 30] {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(n as u64);
            let mut hits = [0usize; 3];
            for _ in 0..SAMPLES {
                let values: Vec<f64> = (0..n).map(|_| draw(&mut rng)).collect();
                let e = metrics::bootstrap_mean(&values, &options).unwrap();
                hits[0] += usize::from(e.lo <= *truth && *truth <= e.hi);
                let (lo, hi) = percentile(&values, &mut rng);
                hits[1] += usize::from(lo <= *truth && *truth <= hi);
                let m = values.iter().sum::<f64>() / n as f64;
                let sd =
                    (values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
                let half = student(n) * sd / (n as f64).sqrt();
                hits[2] += usize::from((m - truth).abs() <= half);
            }
            let share = hits.map(|h| 100.0 * h as f64 / SAMPLES as f64);
            println!(
                "| {name} | {n} | {:.1}% | {:.1}% | {:.1}% |",
                share[0], share[1], share[2]
            );
            if *held && !band.contains(&share[0]) {
                failures.push(format!("{name}, n = {n}: {:.1}%", share[0]));
            }
        }
    }
    // The Kaplan–Meier median interval: exponential times (median ln 2) censored at 1.5.
    println!("\n| Kaplan–Meier median, exponential censored at 1.5 | n | log-log interval |");
    println!("|---|---|---|");
    let exponential = Exp::new(1.0).unwrap();
    let median = std::f64::consts::LN_2;
    for n in [10, 30] {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(100 + n as u64);
        let (mut hits, mut closed) = (0, 0);
        for _ in 0..SAMPLES {
            let times: Vec<metrics::TrialTime> = (0..n)
                .map(|_| {
                    let t: f64 = exponential.sample(&mut rng);
                    metrics::TrialTime {
                        time: t.min(cap),
                        reached: t < cap,
                    }
                })
                .collect();
            let m = metrics::survival_median(&times);
            closed += usize::from(m.hi.is_some());
            let (lo, hi) = (m.lo.unwrap_or(0.0), m.hi.unwrap_or(f64::INFINITY));
            hits += usize::from(lo <= median && median <= hi);
        }
        let share = 100.0 * hits as f64 / SAMPLES as f64;
        println!(
            "| | {n} | {share:.1}% (upper end closed in {:.1}%) |",
            100.0 * closed as f64 / SAMPLES as f64
        );
        if !band.contains(&share) {
            failures.push(format!("Kaplan–Meier, n = {n}: {share:.1}%"));
        }
    }
    // The tests' size: symmetric differences with no effect, rejected at 0.05 by the sign-flip
    // test and by the bootstrap-t test (time to threshold's, from its interval's resamples).
    println!(
        "\n| no effect, normal differences | n | sign-flip rejects at p ≤ 0.05 | bootstrap-t rejects |"
    );
    println!("|---|---|---|---|");
    let normal = Normal::new(0.0, 1.0).unwrap();
    for n in [10, 30] {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(200 + n as u64);
        let test_options = MetricsOptions {
            resamples: 999,
            ..options.clone()
        };
        let mut rejected = [0usize; 2];
        for _ in 0..SAMPLES {
            let values: Vec<f64> = (0..n).map(|_| normal.sample(&mut rng)).collect();
            let flip = metrics::sign_flip_mean_p(&values, &test_options).unwrap();
            let (_, t) = metrics::studentized_with_p(
                n,
                |d| d.iter().map(|&i| values[i]).collect(),
                &test_options,
            )
            .unwrap();
            rejected[0] += usize::from(flip <= 0.05);
            rejected[1] += usize::from(t <= 0.05);
        }
        let share = rejected.map(|r| 100.0 * r as f64 / SAMPLES as f64);
        println!("| | {n} | {:.1}% | {:.1}% |", share[0], share[1]);
        for (name, share) in ["sign-flip", "bootstrap-t"].iter().zip(share) {
            if share > 7.0 {
                failures.push(format!("{name} size, n = {n}: {share:.1}%"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

/// `trial`'s episodes ending in an escape from episode `from` on (none for `None`), in a capture
/// before it, except the `blips` (captures among the escapes); the returns are the engine's.
fn with_outcomes(mut trial: TrialResult, from: Option<usize>, blips: &[usize]) -> TrialResult {
    for (e, record) in trial.episodes.iter_mut().enumerate() {
        let escaped = from.is_some_and(|f| e >= f) && !blips.contains(&e);
        record.outcome = if escaped {
            Outcome::Escape
        } else {
            Outcome::Capture
        };
    }
    trial
}

#[test]
fn an_outcome_threshold_waits_for_the_smoothed_rate_to_stay_at_the_level() {
    let task = task("configs/pursuit_1v1.toml", 6, 20);
    let trials = train(&task, &[]);
    let options = MetricsOptions {
        window: 5,
        smoothing: 5,
        threshold: toml::from_str::<MetricsOptions>(
            "threshold = { outcome = \"escape\", rate = 0.8 }",
        )
        .unwrap()
        .threshold,
        resamples: 1000,
        ..Default::default()
    };
    assert_eq!(
        options.threshold,
        Threshold::Outcome {
            outcome: Outcome::Escape,
            rate: 0.8
        }
    );
    // Escaping from episode e on, the 5-episode rate first holds 4 escapes in the window ending
    // at e + 3: reached after e + 4 episodes. FRT's trial 0 escapes from 1 but is caught at 12
    // and 13, so the windows ending 13..16 hold 3 (0.6): it stays only from the window ending at
    // 17, after 18 episodes. Scratch's last trial never escapes: it counts all 20.
    let frt: Vec<TrialResult> = trials
        .iter()
        .enumerate()
        .map(|(k, t)| with_outcomes(t.clone(), Some(k + 1), if k == 0 { &[12, 13] } else { &[] }))
        .collect();
    let scratch: Vec<TrialResult> = trials
        .iter()
        .enumerate()
        .map(|(k, t)| with_outcomes(t.clone(), (k < 5).then_some(k + 8), &[]))
        .collect();
    let report = metrics::compare(&task, &frt, &scratch, &options).unwrap();
    assert_eq!(report.threshold, 0.8);
    assert_eq!((report.reached_transfer, report.reached_scratch), (6, 5));
    let row = report
        .rows
        .iter()
        .find(|r| r.key == "time_to_threshold")
        .unwrap();
    let values = |v: &[metrics::TrialValue]| v.iter().map(|t| t.value).collect::<Vec<_>>();
    assert_eq!(
        values(&row.transfer_values),
        [18.0, 6.0, 7.0, 8.0, 9.0, 10.0]
    );
    assert_eq!(
        values(&row.scratch_values),
        [12.0, 13.0, 14.0, 15.0, 16.0, 20.0]
    );
    assert!(close(row.effect.unwrap().mean, -32.0 / 6.0));
    assert_eq!(report.survival.scratch.reached, 5);
    // The outcome rates per 5-episode block: FRT's first block holds 4, 3, 2, 1, 0, 0 escapes.
    let rates = |condition: &str, outcome: Outcome| {
        report
            .outcome_rates
            .iter()
            .find(|r| r.condition == condition && r.outcome == outcome)
            .unwrap()
            .band
            .clone()
    };
    let escapes = rates("frt", Outcome::Escape);
    assert_eq!(escapes.episode, [4.0, 9.0, 14.0, 19.0]);
    assert!(close(escapes.mean[0], 10.0 / 30.0));
    assert!(close(escapes.mean[2], (5.0 + 3.0 / 5.0) / 6.0));
    assert!(close(escapes.mean[3], 1.0));
    // Scratch's episodes 5..9: trials escaping from 8 and 9 are caught 3 and 4 times, the rest 5.
    let captures = rates("scratch", Outcome::Capture);
    assert!(close(captures.mean[1], (3.0 + 4.0 + 4.0 * 5.0) / 30.0));
    assert!(
        rates("scratch", Outcome::Cap)
            .mean
            .iter()
            .all(|&m| m == 0.0)
    );

    // Written as it is read; malformed, out of range or foreign outcomes name their key.
    assert_eq!(
        serde_json::to_value(options.threshold).unwrap(),
        serde_json::json!({"outcome": "escape", "rate": 0.8})
    );
    for bad in [
        "threshold = { outcome = \"escape\" }",
        "threshold = { fraction = 0.9, rate = 0.5 }",
        "threshold = { outcome = \"escaped\", rate = 0.5 }",
    ] {
        assert!(toml::from_str::<MetricsOptions>(bad).is_err(), "{bad}");
    }
    let too_high = MetricsOptions {
        threshold: Threshold::Outcome {
            outcome: Outcome::Escape,
            rate: 1.5,
        },
        ..options.clone()
    };
    assert_eq!(too_high.validate(20).unwrap_err().key, "threshold.rate");
    let with_from = MetricsOptions {
        threshold_from: Some(ThresholdBase::First),
        ..options.clone()
    };
    assert_eq!(with_from.validate(20).unwrap_err().key, "threshold_from");
    let reach = MetricsOptions {
        threshold: Threshold::Outcome {
            outcome: Outcome::Reach,
            rate: 0.5,
        },
        ..options
    };
    let error = metrics::resolve_curve(&task, &reach).unwrap_err();
    assert_eq!(error.key, "threshold.outcome");
    assert!(
        error.message.contains("allowed: escape, capture, cap"),
        "{}",
        error.message
    );
}

/// The report's transfer metrics section alone, as markdown.
fn metrics_section(report: &metrics::TransferReport) -> String {
    let mut doc = Document::new();
    transfer_metrics::section(&mut doc, report);
    doc.into_markdown()
}
