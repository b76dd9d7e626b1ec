//! Fuzzy Rule Transfer: the paper's worked examples, the tie policies, copies, selective and
//! multi-source transfer, validation, and the three searches against each other on random cases.

mod common;

use std::path::{Path, PathBuf};

use facl_core::config::Task;
use facl_core::engine::LearnerWeights;
use facl_core::error::{Error, KeyError};
use facl_core::frt::{
    Distance, FrtOptions, RuleTransfer, Search, Selection, TaskPlan, TiePolicy, TransferSection,
};
use facl_core::fuzzy::{InputGrid, RuleBase};
use proptest::prelude::*;

fn grid(name: &str, mfs: u32, lo: f32, hi: f32) -> InputGrid {
    InputGrid {
        name: name.into(),
        mfs,
        lo,
        hi,
        periodic: false,
    }
}

fn rule_base(inputs: &[(&str, u32)]) -> RuleBase {
    RuleBase::new(
        inputs
            .iter()
            .map(|&(name, mfs)| grid(name, mfs, -1.0, 1.0))
            .collect(),
    )
}

/// Weights that name their rule: critic `s + 1`, actor `−(s + 1)/2`.
fn labelled(rules: usize) -> LearnerWeights {
    LearnerWeights {
        critic: (0..rules).map(|s| (s + 1) as f32).collect(),
        actor: (0..rules).map(|s| -((s + 1) as f32) / 2.0).collect(),
    }
}

fn options(ties: TiePolicy, selection: Selection, search: Search) -> FrtOptions {
    FrtOptions {
        ties,
        selection,
        search,
        ..FrtOptions::default()
    }
}

const SEARCHES: [Search; 3] = [Search::Auto, Search::General, Search::Naive];

fn config(name: &str) -> PathBuf {
    common::configs().join(name)
}

fn learner_rule_base(file: &str, learner: &str) -> RuleBase {
    let task = Task::load(&config(file)).unwrap();
    task.learner(learner).unwrap().rule_base.clone()
}

/// The paper numbers rules with the first input fastest and MFs from 1 (§3.4, Table 2); our rules
/// are row-major (last input fastest) and zero-based. Paper rule `k` as a zero-based MF-index vector.
fn paper_rule(k: usize, mfs: &[u32]) -> Vec<u32> {
    let mut rest = k - 1;
    mfs.iter()
        .map(|&h| {
            let m = rest as u32 % h;
            rest /= h as usize;
            m
        })
        .collect()
}

#[test]
fn paper_worked_example_similarities_and_table_2_mapping() {
    let source = rule_base(&[("s1", 2), ("s2", 2)]);
    let target = rule_base(&[("s1", 2), ("s2", 2), ("s3", 2)]);
    let plan = RuleTransfer::new(&source, &target, &FrtOptions::default()).unwrap();
    assert_eq!(plan.shared(0), vec![("s1", "s1"), ("s2", "s2")]);
    assert!(plan.fast_path(0));

    // Eqs. 30–31: target R'1 against source R1..R4.
    let r1_target = target.rule_index(&paper_rule(1, &[2, 2, 2]));
    let expected = [1.0, 0.5, 0.5, 1.0 / (1.0 + 2f64.sqrt())];
    for (k, want) in (1..=4).zip(expected) {
        let source_rule = source.rule_index(&paper_rule(k, &[2, 2]));
        let s = plan.similarity(0, r1_target, source_rule);
        assert!((s - want).abs() < 1e-12, "S(R'1, R{k}) = {s}, paper {want}");
    }
    assert!((expected[3] - 0.414).abs() < 5e-4);

    // Table 2: k'_1..k'_8 ← k_1, k_2, k_3, k_4, k_1, k_2, k_3, k_4.
    let table_2 = [
        (1, 1),
        (2, 2),
        (3, 3),
        (4, 4),
        (5, 1),
        (6, 2),
        (7, 3),
        (8, 4),
    ];
    let weights = labelled(source.rules);
    for search in SEARCHES {
        let plan = RuleTransfer::new(
            &source,
            &target,
            &options(TiePolicy::First, Selection::All, search),
        )
        .unwrap();
        let transferred = plan.apply(&weights).unwrap();
        for (k_target, k_source) in table_2 {
            let t = target.rule_index(&paper_rule(k_target, &[2, 2, 2]));
            let s = source.rule_index(&paper_rule(k_source, &[2, 2]));
            assert_eq!(
                transferred.critic[t], weights.critic[s],
                "{search:?}: k'{k_target} ← k{k_source}"
            );
            assert_eq!(
                transferred.actor[t], weights.actor[s],
                "{search:?}: k'{k_target} ← k{k_source}"
            );
        }
    }
}

#[test]
fn pursuit_rule_of_eqs_36_to_38_maps_to_the_rule_with_the_same_pursuer_1_and_heading_mfs() {
    let source = learner_rule_base("pursuit_1v1.toml", "evader");
    let target = learner_rule_base("pursuit_1v3.toml", "evader");
    assert_eq!((source.rules, target.rules), (490, 1_176_490));
    let plan = RuleTransfer::new(&source, &target, &FrtOptions::default()).unwrap();
    assert_eq!(
        plan.shared(0),
        vec![
            ("dx_pursuer1", "dx_pursuer1"),
            ("dy_pursuer1", "dy_pursuer1"),
            ("heading", "heading")
        ]
    );
    assert!(plan.fast_path(0));
    let weights = labelled(source.rules);
    let transferred = plan.apply(&weights).unwrap();

    // Eq. 36: every input at its first MF; eq. 37: the source rule with every input at its first MF.
    let r_m = target.rule_index(&[0; 7]);
    let r_n = source.rule_index(&[0; 3]);
    assert_eq!(plan.similarity(0, r_m, r_n), 1.0);
    assert_eq!(
        (transferred.critic[r_m], transferred.actor[r_m]),
        (weights.critic[r_n], weights.actor[r_n])
    );

    // The same holds for every target rule: pursuers 2 and 3 play no part.
    for t in 0..target.rules {
        let m = target.mf_indices(t);
        let s = source.rule_index(&[m[0], m[1], m[6]]);
        assert_eq!(
            transferred.critic[t], weights.critic[s],
            "target rule {t} {m:?}"
        );
        assert_eq!(
            transferred.actor[t], weights.actor[s],
            "target rule {t} {m:?}"
        );
    }
}

#[test]
fn source_variables_the_target_lacks_tie_and_the_policy_decides() {
    let source = rule_base(&[("a", 3), ("b", 2)]);
    let target = rule_base(&[("a", 3)]);
    let weights = labelled(source.rules);
    for search in SEARCHES {
        let first = RuleTransfer::new(
            &source,
            &target,
            &options(TiePolicy::First, Selection::All, search),
        )
        .unwrap();
        let mean = RuleTransfer::new(
            &source,
            &target,
            &options(TiePolicy::Mean, Selection::All, search),
        )
        .unwrap();
        let (first, mean) = (
            first.apply(&weights).unwrap(),
            mean.apply(&weights).unwrap(),
        );
        for a in 0..3 {
            // Source rules (a, 0) = 2a and (a, 1) = 2a + 1 are both at distance 0.
            assert_eq!(first.critic[a], (2 * a + 1) as f32, "{search:?}");
            assert_eq!(first.actor[a], -((2 * a + 1) as f32) / 2.0, "{search:?}");
            assert_eq!(mean.critic[a], (2 * a) as f32 + 1.5, "{search:?}");
            assert_eq!(mean.actor[a], -((2 * a) as f32 + 1.5) / 2.0, "{search:?}");
        }
    }
    let plan = RuleTransfer::new(&source, &target, &FrtOptions::default()).unwrap();
    assert_eq!(plan.similarity(0, 1, 2), 1.0);
    assert_eq!(plan.similarity(0, 1, 3), 1.0);
}

#[test]
fn identical_state_spaces_are_copied_even_with_inputs_reordered() {
    let source = rule_base(&[("a", 3), ("b", 4), ("c", 2)]);
    let weights = labelled(source.rules);
    for ties in [TiePolicy::First, TiePolicy::Mean] {
        for search in SEARCHES {
            let same = RuleTransfer::new(&source, &source, &options(ties, Selection::All, search))
                .unwrap();
            assert_eq!(
                same.apply(&weights).unwrap(),
                weights,
                "{ties:?} {search:?}"
            );

            let reordered = rule_base(&[("c", 2), ("a", 3), ("b", 4)]);
            let plan =
                RuleTransfer::new(&source, &reordered, &options(ties, Selection::All, search))
                    .unwrap();
            let transferred = plan.apply(&weights).unwrap();
            for t in 0..reordered.rules {
                let [c, a, b] = reordered.mf_indices(t)[..] else {
                    unreachable!()
                };
                let s = source.rule_index(&[a, b, c]);
                assert_eq!(transferred.critic[t], weights.critic[s]);
                assert_eq!(transferred.actor[t], weights.actor[s]);
            }
        }
    }
}

#[test]
fn territory_guards_are_copied_and_the_invader_transferred() {
    let source = Task::load(&config("territory_1v1.toml")).unwrap();
    let target = Task::load(&config("territory_1v2.toml")).unwrap();
    let sources: Vec<(&str, &RuleBase)> = source
        .learners
        .iter()
        .map(|l| (l.name.as_str(), &l.rule_base))
        .collect();
    let targets: Vec<(&str, &RuleBase)> = target
        .learners
        .iter()
        .map(|l| (l.name.as_str(), &l.rule_base))
        .collect();
    let section: TransferSection =
        toml::from_str("[learners.guard2]\nsource = \"guard1\"\n").unwrap();
    let plan = TaskPlan::new(&sources, &targets, &section).unwrap();
    let source_index = |name: &str| sources.iter().position(|(n, _)| *n == name).unwrap();
    let from: Vec<usize> = plan.learners().map(|(s, _)| s).collect();
    let expected: Vec<usize> = targets
        .iter()
        .map(|(name, _)| source_index(if *name == "guard2" { "guard1" } else { name }))
        .collect();
    assert_eq!(from, expected);
    assert!(plan.learners().all(|(_, p)| p.fast_path(0)));

    let source_weights: Vec<LearnerWeights> = sources
        .iter()
        .enumerate()
        .map(|(i, (_, rb))| {
            let mut w = labelled(rb.rules);
            w.critic.iter_mut().for_each(|c| *c += 1000.0 * i as f32);
            w
        })
        .collect();
    let transferred = plan.apply(&source_weights).unwrap();
    for (t, &(name, rb)) in targets.iter().enumerate() {
        match name {
            "guard1" | "guard2" => assert_eq!(
                transferred[t],
                source_weights[source_index("guard1")],
                "{name}"
            ),
            "invader" => {
                assert_eq!(rb.rules, 24_010);
                let w = &source_weights[source_index("invader")];
                let invader_source = &sources[source_index("invader")].1;
                for r in 0..rb.rules {
                    let m = rb.mf_indices(r);
                    let s = invader_source.rule_index(&[m[0], m[1], m[4]]);
                    assert_eq!(transferred[t].critic[r], w.critic[s]);
                }
            }
            other => panic!("unexpected learner {other}"),
        }
    }
}

#[test]
fn selective_transfer_takes_the_most_similar_updated_rule() {
    let source = rule_base(&[("x", 5)]);
    let target = rule_base(&[("x", 5), ("y", 2)]);
    // Updated: rule 0 (actor only), 2 and 4.
    let weights = LearnerWeights {
        critic: vec![0.0, 0.0, 3.0, 0.0, 7.0],
        actor: vec![0.25, 0.0, 1.0, 0.0, 0.0],
    };
    // Per target x: rule 1 ties between 0 and 2, rule 3 between 2 and 4.
    let first = [(0.0, 0.25), (0.0, 0.25), (3.0, 1.0), (3.0, 1.0), (7.0, 0.0)];
    let mean = [
        (0.0, 0.25),
        (1.5, 0.625),
        (3.0, 1.0),
        (5.0, 0.5),
        (7.0, 0.0),
    ];
    let all = [(0.0, 0.25), (0.0, 0.0), (3.0, 1.0), (0.0, 0.0), (7.0, 0.0)];
    for search in SEARCHES {
        for (ties, selection, expected) in [
            (TiePolicy::First, Selection::Updated, first),
            (TiePolicy::Mean, Selection::Updated, mean),
            (TiePolicy::First, Selection::All, all),
            (TiePolicy::Mean, Selection::All, all),
        ] {
            let plan =
                RuleTransfer::new(&source, &target, &options(ties, selection, search)).unwrap();
            let transferred = plan.apply(&weights).unwrap();
            for t in 0..target.rules {
                let x = target.mf_indices(t)[0] as usize;
                assert_eq!(
                    (transferred.critic[t], transferred.actor[t]),
                    expected[x],
                    "{search:?} {ties:?} {selection:?} target x = {x}"
                );
            }
        }
    }
    let never_updated = LearnerWeights::zeros(source.rules);
    let plan = RuleTransfer::new(
        &source,
        &target,
        &options(TiePolicy::First, Selection::Updated, Search::Auto),
    )
    .unwrap();
    assert_eq!(
        plan.apply(&never_updated).unwrap(),
        LearnerWeights::zeros(target.rules)
    );
}

#[test]
fn multi_source_views_average_each_pursuer_mapped_onto_the_source_pursuer() {
    let source = rule_base(&[("dx_pursuer1", 3), ("dy_pursuer1", 3), ("heading", 2)]);
    let target = rule_base(&[
        ("dx_pursuer1", 3),
        ("dy_pursuer1", 3),
        ("dx_pursuer2", 3),
        ("dy_pursuer2", 3),
        ("heading", 2),
    ]);
    let section: FrtOptions = toml::from_str(
        r#"views = [
            { dx_pursuer1 = "dx_pursuer1", dy_pursuer1 = "dy_pursuer1", heading = "heading" },
            { dx_pursuer2 = "dx_pursuer1", dy_pursuer2 = "dy_pursuer1", heading = "heading" },
        ]"#,
    )
    .unwrap();
    let weights = labelled(source.rules);
    for search in SEARCHES {
        let plan = RuleTransfer::new(
            &source,
            &target,
            &FrtOptions {
                search,
                ..section.clone()
            },
        )
        .unwrap();
        assert_eq!(plan.view_count(), 2);
        assert_eq!(
            plan.shared(1),
            vec![
                ("dx_pursuer2", "dx_pursuer1"),
                ("dy_pursuer2", "dy_pursuer1"),
                ("heading", "heading")
            ]
        );
        let transferred = plan.apply(&weights).unwrap();
        for t in 0..target.rules {
            let [a, b, c, d, h] = target.mf_indices(t)[..] else {
                unreachable!()
            };
            let (s1, s2) = (source.rule_index(&[a, b, h]), source.rule_index(&[c, d, h]));
            let mean = |w: &[f32]| ((w[s1] as f64 + w[s2] as f64) / 2.0) as f32;
            assert_eq!(
                transferred.critic[t],
                mean(&weights.critic),
                "{search:?} rule {t}"
            );
            assert_eq!(
                transferred.actor[t],
                mean(&weights.actor),
                "{search:?} rule {t}"
            );
        }
    }
}

#[test]
fn centre_distance_matches_refined_mf_sets_by_position() {
    // Source 3 MFs on [0, 2] (centres 0, 1, 2); target 5 MFs on [0, 2] (centres 0, 0.5, …, 2).
    let source = RuleBase::new(vec![grid("x", 3, 0.0, 2.0)]);
    let target = RuleBase::new(vec![grid("x", 5, 0.0, 2.0)]);
    let weights = labelled(source.rules);
    let centre = |ties| FrtOptions {
        ties,
        distance: Distance::Centre,
        ..FrtOptions::default()
    };
    let plan = RuleTransfer::new(&source, &target, &centre(TiePolicy::Mean)).unwrap();
    assert!(!plan.fast_path(0));
    // Target centres 0.5 and 1.5 lie halfway between two source centres: a tie.
    assert_eq!(
        plan.apply(&weights).unwrap().critic,
        vec![1.0, 1.5, 2.0, 2.5, 3.0]
    );
    let plan = RuleTransfer::new(&source, &target, &centre(TiePolicy::First)).unwrap();
    assert_eq!(
        plan.apply(&weights).unwrap().critic,
        vec![1.0, 1.0, 2.0, 2.0, 3.0]
    );
    // Eq. 23 on MF indices compares index 3 and 4 with the source's last index 2.
    let plan = RuleTransfer::new(&source, &target, &FrtOptions::default()).unwrap();
    assert_eq!(
        plan.apply(&weights).unwrap().critic,
        vec![1.0, 2.0, 3.0, 3.0, 3.0]
    );
    assert!((plan.similarity(0, 3, 2) - 0.5).abs() < 1e-12);
    assert!((plan.similarity(0, 4, 2) - 1.0 / 3.0).abs() < 1e-12);
}

fn ring(name: &str, mfs: u32) -> InputGrid {
    let pi = std::f32::consts::PI;
    InputGrid {
        periodic: true,
        ..grid(name, mfs, -pi, pi)
    }
}

#[test]
fn periodic_inputs_measure_similarity_the_short_way_round() {
    // 8 MFs on a ring: MF 0 and MF 7 are neighbours (distance 1, S = 1/2), MF 0 and MF 4 are the
    // farthest apart (distance 4), on indices and on centres alike.
    let source = RuleBase::new(vec![ring("angle", 8)]);
    let target = source.clone();
    for distance in [Distance::MfIndex, Distance::Centre] {
        let options = FrtOptions {
            distance,
            ..FrtOptions::default()
        };
        let plan = RuleTransfer::new(&source, &target, &options).unwrap();
        assert!(plan.fast_path(0));
        for (t, s, d) in [
            (0, 7, 1.0),
            (7, 0, 1.0),
            (0, 4, 4.0),
            (1, 6, 3.0),
            (2, 2, 0.0),
        ] {
            let expected = 1.0 / (1.0 + d);
            assert!(
                (plan.similarity(0, t, s) - expected).abs() < 1e-12,
                "{distance:?}: MFs {t}, {s}"
            );
        }
    }
    // On a line the same indices are 7 apart.
    let line = RuleBase::new(vec![grid("angle", 8, -3.0, 3.0)]);
    let plan = RuleTransfer::new(&line, &line, &FrtOptions::default()).unwrap();
    assert!((plan.similarity(0, 0, 7) - 1.0 / 8.0).abs() < 1e-12);
}

#[test]
fn a_periodic_target_from_a_source_with_ends_uses_the_target_ring() {
    // Source: 5 MFs on a line over [−π, π] (centres −π, −π/2, 0, π/2, π); target: 4 MFs on the
    // ring (centres −π, −π/2, 0, π/2). By centres, target MF 0 (−π) is at distance 0 from source
    // MFs 0 (−π) and 4 (π, the same angle on the target's ring): a tie, which `mean` averages.
    let pi = std::f32::consts::PI;
    let source = RuleBase::new(vec![grid("angle", 5, -pi, pi)]);
    let target = RuleBase::new(vec![ring("angle", 4)]);
    let weights = labelled(source.rules);
    let options = FrtOptions {
        distance: Distance::Centre,
        ties: TiePolicy::Mean,
        ..FrtOptions::default()
    };
    let plan = RuleTransfer::new(&source, &target, &options).unwrap();
    assert!(!plan.fast_path(0), "the MF sets differ in periodicity");
    let critic = plan.apply(&weights).unwrap().critic;
    assert_eq!(critic, vec![3.0, 2.0, 3.0, 4.0]);
    // The reverse: a target with ends measures on its line, so π is far from −π.
    let plan = RuleTransfer::new(&target, &source, &options).unwrap();
    assert_eq!(
        plan.apply(&labelled(target.rules)).unwrap().critic,
        vec![1.0, 2.0, 3.0, 4.0, 4.0]
    );
}

fn key_error(result: Result<RuleTransfer, KeyError>) -> KeyError {
    result.expect_err("expected a validation error")
}

#[test]
fn invalid_options_name_the_key_and_the_allowed_values() {
    let source = rule_base(&[("dx_pursuer1", 2), ("heading", 2)]);
    let target = rule_base(&[("dx_pursuer1", 2), ("dx_pursuer2", 2), ("heading", 2)]);
    let with_views = |text: &str| -> FrtOptions { toml::from_str(text).unwrap() };

    let e = key_error(RuleTransfer::new(
        &source,
        &target,
        &with_views(r#"views = [{ dx_pursuer4 = "dx_pursuer1" }]"#),
    ));
    assert_eq!(e.key, "views[0].dx_pursuer4");
    assert!(
        e.message.contains("no target variable")
            && e.message.contains("dx_pursuer1, dx_pursuer2, heading"),
        "{}",
        e.message
    );

    let e = key_error(RuleTransfer::new(
        &source,
        &target,
        &with_views(r#"views = [{}, { dx_pursuer2 = "dy" }]"#),
    ));
    assert_eq!(e.key, "views[0]");
    let e = key_error(RuleTransfer::new(
        &source,
        &target,
        &with_views(r#"views = [{ dx_pursuer2 = "dy" }]"#),
    ));
    assert_eq!(e.key, "views[0].dx_pursuer2");
    assert!(
        e.message
            .contains("no source variable `dy`; allowed: dx_pursuer1, heading"),
        "{}",
        e.message
    );

    let e = key_error(RuleTransfer::new(
        &source,
        &target,
        &with_views(r#"views = [{ dx_pursuer1 = "dx_pursuer1", dx_pursuer2 = "dx_pursuer1" }]"#),
    ));
    assert_eq!(e.key, "views[0].dx_pursuer2");
    assert!(
        e.message.contains("already matched to `dx_pursuer1`"),
        "{}",
        e.message
    );

    let disjoint = rule_base(&[("distance", 2)]);
    let e = key_error(RuleTransfer::new(
        &source,
        &disjoint,
        &FrtOptions::default(),
    ));
    assert_eq!(e.key, "views");
    assert!(e.message.contains("share no name"), "{}", e.message);

    let plan = RuleTransfer::new(&source, &target, &FrtOptions::default()).unwrap();
    let e = plan.apply(&LearnerWeights::zeros(3)).unwrap_err();
    assert_eq!(e.key, "critic");
}

#[test]
fn invalid_transfer_sections_name_the_key() {
    let source = rule_base(&[("a", 2)]);
    let targets = [("guard1", &source), ("guard2", &source)];
    let sources = [("guard1", &source)];

    let section: TransferSection =
        toml::from_str("[learners.guard3]\nsource = \"guard1\"").unwrap();
    let e = TaskPlan::new(&sources, &targets, &section).unwrap_err();
    assert_eq!(e.key, "learners.guard3");
    assert!(
        e.message.contains("allowed: guard1, guard2"),
        "{}",
        e.message
    );

    let e = TaskPlan::new(&sources, &targets, &TransferSection::default()).unwrap_err();
    assert_eq!(e.key, "learners.guard2.source");
    assert!(
        e.message
            .contains("no source learner `guard2`; allowed: guard1"),
        "{}",
        e.message
    );

    let section: TransferSection =
        toml::from_str("[learners.guard2]\nsource = \"guard1\"\nviews = [{ b = \"a\" }]").unwrap();
    let e = TaskPlan::new(&sources, &targets, &section).unwrap_err();
    assert_eq!(e.key, "learners.guard2.views[0].b");

    let section: TransferSection =
        toml::from_str("[learners.guard2]\nsource = \"guard1\"").unwrap();
    let plan = TaskPlan::new(&sources, &targets, &section).unwrap();
    let e = plan
        .apply(&[LearnerWeights {
            critic: vec![0.0; 2],
            actor: vec![0.0; 5],
        }])
        .unwrap_err();
    assert_eq!(e.key, "guard1.actor");
    assert!(plan.apply(&[]).is_err());

    // Unknown keys and values are refused with the key path and the allowed values.
    let bad = |text: &str| -> (String, String) {
        let table: toml::Table = text.parse().unwrap();
        match facl_core::config::deserialize::<TransferSection>(Path::new("experiment.toml"), table)
        {
            Err(Error::BadInput { key, message, .. }) => (key, message),
            other => panic!("expected bad input, got {other:?}"),
        }
    };
    let (key, message) = bad("[learners.evader]\ntie = \"mean\"");
    assert_eq!(key, "learners.evader.tie");
    assert!(
        message.contains("unknown field") && message.contains("ties"),
        "{message}"
    );
    let (key, message) = bad("ties = \"random\"");
    assert_eq!(key, "ties");
    assert!(
        message.contains("first") && message.contains("mean"),
        "{message}"
    );
    let (key, message) = bad("[learners.evader]\ndistance = \"cosine\"");
    assert_eq!(key, "learners.evader.distance");
    assert!(
        message.contains("mf_index") && message.contains("centre"),
        "{message}"
    );
}

#[test]
fn pursuit_three_pursuer_views_validate_on_the_shipped_configs() {
    let source = learner_rule_base("pursuit_1v1.toml", "evader");
    let target = learner_rule_base("pursuit_1v3.toml", "evader");
    let options: FrtOptions = toml::from_str(
        r#"views = [
            { dx_pursuer1 = "dx_pursuer1", dy_pursuer1 = "dy_pursuer1", heading = "heading" },
            { dx_pursuer2 = "dx_pursuer1", dy_pursuer2 = "dy_pursuer1", heading = "heading" },
            { dx_pursuer3 = "dx_pursuer1", dy_pursuer3 = "dy_pursuer1", heading = "heading" },
        ]"#,
    )
    .unwrap();
    let plan = RuleTransfer::new(&source, &target, &options).unwrap();
    assert!((0..3).all(|v| plan.fast_path(v)));
    let weights = labelled(source.rules);
    let transferred = plan.apply(&weights).unwrap();
    let t = target.rule_index(&[1, 2, 3, 4, 5, 6, 7]);
    let views =
        [[1, 2, 7], [3, 4, 7], [5, 6, 7]].map(|m| weights.critic[source.rule_index(&m)] as f64);
    assert_eq!(
        transferred.critic[t],
        (views.iter().sum::<f64>() / 3.0) as f32
    );
}

/// A variable pool: per name, (MF count, lo, width).
type Pool = Vec<(u32, i32, u32)>;

/// A pool whose variables may be periodic: per name, (MF count, lo, width, periodic).
type RingPool = Vec<(u32, i32, u32, bool)>;

fn ring_pool() -> impl Strategy<Value = RingPool> {
    prop::collection::vec((2u32..=4, -2i32..=2, 1u32..=4, any::<bool>()), NAMES.len())
}

fn build_rings(pool: &RingPool, picked: &[usize]) -> RuleBase {
    RuleBase::new(
        picked
            .iter()
            .map(|&i| {
                let (mfs, lo, width, periodic) = pool[i];
                InputGrid {
                    periodic,
                    ..grid(NAMES[i], mfs, lo as f32, (lo + width as i32) as f32)
                }
            })
            .collect(),
    )
}

const NAMES: [&str; 4] = ["a", "b", "c", "d"];

fn pool() -> impl Strategy<Value = Pool> {
    prop::collection::vec((2u32..=4, -2i32..=2, 1u32..=4), NAMES.len())
}

fn pick() -> impl Strategy<Value = Vec<usize>> {
    prop::sample::subsequence((0..NAMES.len()).collect::<Vec<_>>(), 1..=3).prop_shuffle()
}

fn build(pool: &Pool, picked: &[usize]) -> RuleBase {
    RuleBase::new(
        picked
            .iter()
            .map(|&i| {
                let (mfs, lo, width) = pool[i];
                grid(NAMES[i], mfs, lo as f32, (lo + width as i32) as f32)
            })
            .collect(),
    )
}

fn weight() -> impl Strategy<Value = f32> {
    prop_oneof![3 => Just(0.0f32), 4 => (-8i32..8).prop_map(|i| i as f32 * 0.25), 3 => -1.0f32..1.0]
}

/// Up to 4³ = 64 rules; the first `rules` values are used.
fn weights() -> impl Strategy<Value = (Vec<f32>, Vec<f32>)> {
    (
        prop::collection::vec(weight(), 64),
        prop::collection::vec(weight(), 64),
    )
}

fn settings() -> impl Strategy<Value = (TiePolicy, Selection, Distance)> {
    (
        prop_oneof![Just(TiePolicy::First), Just(TiePolicy::Mean)],
        prop_oneof![Just(Selection::All), Just(Selection::Updated)],
        prop_oneof![Just(Distance::MfIndex), Just(Distance::Centre)],
    )
}

fn transfer_all_ways(
    source: &RuleBase,
    target: &RuleBase,
    w: &(Vec<f32>, Vec<f32>),
    s: (TiePolicy, Selection, Distance),
) -> [Vec<u32>; 3] {
    let weights = LearnerWeights {
        critic: w.0[..source.rules].to_vec(),
        actor: w.1[..source.rules].to_vec(),
    };
    SEARCHES.map(|search| {
        let options = FrtOptions {
            ties: s.0,
            selection: s.1,
            distance: s.2,
            search,
            views: Vec::new(),
        };
        let out = RuleTransfer::new(source, target, &options)
            .unwrap()
            .apply(&weights)
            .unwrap();
        out.critic
            .iter()
            .chain(&out.actor)
            .map(|v| v.to_bits())
            .collect()
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// Shared variables with identical MF sets: the fast path, the general search and the literal
    /// loop agree bit for bit.
    #[test]
    fn fast_path_equals_general_search_and_naive_loop(
        pool in pool(), source in pick(), target in pick(), w in weights(), s in settings()
    ) {
        prop_assume!(source.iter().any(|i| target.contains(i)));
        let (source, target) = (build(&pool, &source), build(&pool, &target));
        prop_assert!(RuleTransfer::new(&source, &target, &FrtOptions::default()).unwrap().fast_path(0));
        let [auto, general, naive] = transfer_all_ways(&source, &target, &w, s);
        prop_assert_eq!(&auto, &general);
        prop_assert_eq!(&general, &naive);
    }

    /// Shared variables whose MF sets differ between source and target: the general search (which
    /// `Auto` falls back to) agrees with the literal loop.
    #[test]
    fn general_search_equals_naive_loop_on_differing_mf_sets(
        source_pool in pool(), target_pool in pool(), source in pick(), target in pick(), w in weights(), s in settings()
    ) {
        prop_assume!(source.iter().any(|i| target.contains(i)));
        let (source, target) = (build(&source_pool, &source), build(&target_pool, &target));
        let [auto, general, naive] = transfer_all_ways(&source, &target, &w, s);
        prop_assert_eq!(&auto, &general);
        prop_assert_eq!(&general, &naive);
    }

    /// Periodic variables among the shared ones, with identical MF sets: the fast path, the general
    /// search and the literal loop agree bit for bit (circular distances on the ring).
    #[test]
    fn fast_path_equals_general_search_and_naive_loop_with_periodic_inputs(
        pool in ring_pool(), source in pick(), target in pick(), w in weights(), s in settings()
    ) {
        prop_assume!(source.iter().any(|i| target.contains(i)));
        let (source, target) = (build_rings(&pool, &source), build_rings(&pool, &target));
        prop_assert!(RuleTransfer::new(&source, &target, &FrtOptions::default()).unwrap().fast_path(0));
        let [auto, general, naive] = transfer_all_ways(&source, &target, &w, s);
        prop_assert_eq!(&auto, &general);
        prop_assert_eq!(&general, &naive);
    }

    /// Periodic variables whose MF sets (or periodicity) differ between source and target: the
    /// general search agrees with the literal loop.
    #[test]
    fn general_search_equals_naive_loop_with_periodic_inputs_on_differing_mf_sets(
        source_pool in ring_pool(), target_pool in ring_pool(), source in pick(), target in pick(), w in weights(), s in settings()
    ) {
        prop_assume!(source.iter().any(|i| target.contains(i)));
        let (source, target) = (build_rings(&source_pool, &source), build_rings(&target_pool, &target));
        let [auto, general, naive] = transfer_all_ways(&source, &target, &w, s);
        prop_assert_eq!(&auto, &general);
        prop_assert_eq!(&general, &naive);
    }
}
