//! The fuzzy controller against the paper's rule counts, hand-computed strengths, and the
//! partition-of-unity property that makes eq. 4's normaliser 1.

use std::path::Path;

use facl::config::Task;
use facl::fuzzy::{self, Consequents, FiredRules, InputGrid, RuleBase};
use proptest::prelude::*;

fn task(name: &str) -> Task {
    Task::load(&Path::new("configs").join(name)).expect("shipped config loads")
}

#[test]
fn rule_counts_match_the_paper() {
    // Tables 3/5: 7·7·10 = 490; Table 4: 7^6·10 = 1,176,490; Table 6: 7^4·10 = 24,010.
    assert_eq!(
        task("pursuit_1v1.toml")
            .learner("evader")
            .unwrap()
            .rule_base
            .rules,
        490
    );
    assert_eq!(
        task("pursuit_1v3.toml")
            .learner("evader")
            .unwrap()
            .rule_base
            .rules,
        1_176_490
    );
    let t11 = task("territory_1v1.toml");
    assert_eq!(t11.learner("invader").unwrap().rule_base.rules, 490);
    assert_eq!(t11.learner("guard1").unwrap().rule_base.rules, 490);
    let t12 = task("territory_1v2.toml");
    assert_eq!(t12.learner("invader").unwrap().rule_base.rules, 24_010);
    assert_eq!(t12.learner("guard1").unwrap().rule_base.rules, 490);
    assert_eq!(t12.learner("guard2").unwrap().rule_base.rules, 490);
}

#[test]
fn fired_rules_are_two_to_the_n() {
    for (config, fired) in [
        ("pursuit_1v1.toml", 8),
        ("pursuit_1v3.toml", 128),
        ("territory_1v2.toml", 32),
    ] {
        let t = task(config);
        assert_eq!(t.learners[0].rule_base.fired_count(), fired, "{config}");
    }
}

#[test]
fn strengths_match_hand_computed_values_for_the_pursuit_evader() {
    // State (dx, dy, heading) = (10, -30, 1.0). Spacing 80/6 = 13.333…:
    //   dx: t = 50/13.333 = 3.75 → MFs 3, 4 with degrees 0.25, 0.75
    //   dy: t = 10/13.333 = 0.75 → MFs 0, 1 with degrees 0.25, 0.75
    //   heading: spacing 2π/9, t = (1 + π)/(2π/9) = 5.9324… → MFs 5, 6 with 0.0676…, 0.9324…
    let t = task("pursuit_1v1.toml");
    let rb = &t.learner("evader").unwrap().rule_base;
    let mut fired = FiredRules::for_rule_base(rb);
    fuzzy::fire(rb, &[10.0, -30.0, 1.0], &mut fired);
    let th = (1.0 + std::f64::consts::PI) / (2.0 * std::f64::consts::PI / 9.0) - 5.0;
    let degrees = [[0.25, 0.75], [0.25, 0.75], [1.0 - th, th]];
    let lower = [3u32, 0, 5];
    for corner in 0..8usize {
        let bits = [(corner >> 2) & 1, (corner >> 1) & 1, corner & 1];
        let mf: Vec<u32> = (0..3).map(|i| lower[i] + bits[i] as u32).collect();
        let strength: f64 = (0..3).map(|i| degrees[i][bits[i]]).product();
        assert_eq!(fired.index[corner] as usize, rb.rule_index(&mf));
        assert_eq!(fired.index[corner], mf[0] * 70 + mf[1] * 10 + mf[2]);
        assert!(
            (fired.strength[corner] as f64 - strength).abs() < 1e-6,
            "corner {corner}"
        );
    }
}

#[test]
fn outer_mfs_act_as_shoulders() {
    let rb = RuleBase::new(vec![InputGrid {
        name: "x".into(),
        mfs: 7,
        lo: -40.0,
        hi: 40.0,
    }]);
    let mut fired = FiredRules::for_rule_base(&rb);
    for (x, rule, degree) in [
        (-1e6, 0, 1.0),
        (-40.0, 0, 1.0),
        (40.0, 6, 1.0),
        (1e6, 6, 1.0),
    ] {
        fuzzy::fire(&rb, &[x], &mut fired);
        let at = fired
            .index
            .iter()
            .position(|&i| i == rule)
            .expect("shoulder MF fires");
        assert_eq!(fired.strength[at], degree, "x = {x}");
        assert_eq!(fired.strength.iter().sum::<f32>(), 1.0);
    }
}

#[test]
fn rule_index_and_mf_vector_round_trip() {
    let rb = task("pursuit_1v3.toml").learners[0].rule_base.clone();
    for rule in [0, 1, 9, 10, 489, 123_456, 1_176_489] {
        assert_eq!(rb.rule_index(&rb.mf_indices(rule)), rule);
    }
}

fn arb_rule_base() -> impl Strategy<Value = RuleBase> {
    prop::collection::vec((2u32..12, -50.0f32..50.0, 0.1f32..80.0), 1..=7).prop_map(|inputs| {
        RuleBase::new(
            inputs
                .into_iter()
                .enumerate()
                .map(|(i, (mfs, lo, width))| InputGrid {
                    name: format!("x{i}"),
                    mfs,
                    lo,
                    hi: lo + width,
                })
                .collect(),
        )
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// Exactly 2^n distinct rules fire, all in range, with non-negative strengths that sum to 1,
    /// for states inside and far outside the ranges.
    #[test]
    fn fired_rules_partition_unity(rb in arb_rule_base(), xs in prop::collection::vec(-200.0f32..200.0, 7)) {
        let mut fired = FiredRules::for_rule_base(&rb);
        fuzzy::fire(&rb, &xs[..rb.inputs.len()], &mut fired);
        prop_assert_eq!(fired.index.len(), 1 << rb.inputs.len());
        let mut sorted = fired.index.clone();
        sorted.sort_unstable();
        sorted.dedup();
        prop_assert_eq!(sorted.len(), fired.index.len());
        prop_assert!(fired.index.iter().all(|&i| (i as usize) < rb.rules));
        prop_assert!(fired.strength.iter().all(|&s| (0.0..=1.0).contains(&s)));
        let sum: f32 = fired.strength.iter().sum();
        prop_assert!((sum - 1.0).abs() < 1e-5, "sum {}", sum);
        // Each fired rule's MFs are adjacent to the state's position on every input.
        for &rule in &fired.index {
            for (i, m) in rb.mf_indices(rule as usize).into_iter().enumerate() {
                let (lower, _) = fuzzy::membership(&rb.inputs[i], xs[i]);
                prop_assert!(m == lower || m == lower + 1);
            }
        }
    }

    /// The controller output interpolates: with consequents equal to a linear function of the
    /// MF centres, the output reproduces that function inside the ranges.
    #[test]
    fn evaluate_interpolates_linear_consequents(rb in arb_rule_base(), unit in prop::collection::vec(0.0f32..1.0, 7)) {
        prop_assume!(rb.rules <= 100_000);
        let centres: Vec<Vec<f32>> = rb.inputs.iter().map(|i| i.centres()).collect();
        // Actor: Σ of the rule's MF centres; critic: its negation.
        let rules: Vec<Consequents> = (0..rb.rules)
            .map(|r| {
                let sum: f32 = rb.mf_indices(r).iter().enumerate().map(|(i, &m)| centres[i][m as usize]).sum();
                Consequents { actor: sum, critic: -sum }
            })
            .collect();
        let xs: Vec<f32> = rb.inputs.iter().zip(&unit).map(|(i, u)| i.lo + u * (i.hi - i.lo)).collect();
        let mut fired = FiredRules::for_rule_base(&rb);
        fuzzy::fire(&rb, &xs, &mut fired);
        let expected: f32 = xs.iter().sum();
        let scale = 1.0 + rb.inputs.iter().map(|i| i.lo.abs().max(i.hi.abs())).sum::<f32>();
        let [outputs] = fuzzy::evaluate(&fired, &rules);
        prop_assert!((outputs.actor - expected).abs() < 1e-4 * scale);
        prop_assert!((outputs.critic + expected).abs() < 1e-4 * scale);
    }
}
