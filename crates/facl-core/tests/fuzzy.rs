//! The fuzzy controller against the paper's rule counts, hand-computed strengths, and the
//! partition-of-unity property that makes eq. 4's normaliser 1.

mod common;

use facl_core::config::Task;
use facl_core::fuzzy::{self, Consequents, FiredRules, InputGrid, RuleBase};
use proptest::prelude::*;

fn task(name: &str) -> Task {
    Task::load(&common::configs().join(name)).expect("shipped config loads")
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
        periodic: false,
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
                    periodic: false,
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

fn periodic_grid(mfs: u32) -> InputGrid {
    let pi = std::f32::consts::PI;
    InputGrid {
        name: "angle".into(),
        mfs,
        lo: -pi,
        hi: pi,
        periodic: true,
    }
}

#[test]
fn a_periodic_input_is_a_ring_of_mfs() {
    let pi = std::f32::consts::PI;
    let grid = periodic_grid(8);
    // Centres lo + k·(hi − lo)/mfs: π is −π, at MF 0; the spacing is 2π/8.
    assert_eq!(grid.gaps(), 8);
    assert_eq!(grid.spacing(), 2.0 * pi / 8.0);
    let centres = grid.centres();
    assert_eq!(centres.len(), 8);
    assert_eq!(centres[0], -pi);
    assert!((centres[7] - (pi - pi / 4.0)).abs() < 1e-6);
    // −π and π (and −π ± 2π) are MF 0 with degree 1: the same point.
    for x in [-pi, pi, 3.0 * pi, -3.0 * pi] {
        let (lower, upper) = fuzzy::membership(&grid, x);
        let degree_of_0 = if lower == 0 { 1.0 - upper } else { upper };
        assert!(lower == 0 || lower == 7, "x = {x}: lower {lower}");
        assert!(
            (degree_of_0 - 1.0).abs() < 1e-6,
            "x = {x}: MF 0 at {degree_of_0}"
        );
    }
    // Across the seam the fired pair is (mfs − 1, 0): halfway between MF 7's centre and π.
    let x = pi - pi / 8.0;
    assert_eq!(fuzzy::membership(&grid, x).0, 7);
    let rb = RuleBase::new(vec![grid.clone()]);
    let mut fired = FiredRules::for_rule_base(&rb);
    fuzzy::fire(&rb, &[x], &mut fired);
    assert_eq!(fired.index, vec![7, 0]);
    assert!((fired.strength[0] - 0.5).abs() < 1e-6 && (fired.strength[1] - 0.5).abs() < 1e-6);
    // A state wrapped by whole turns fires what the state itself fires.
    let mut wrapped = FiredRules::for_rule_base(&rb);
    fuzzy::fire(&rb, &[x - 2.0 * pi], &mut wrapped);
    assert_eq!(wrapped.index, fired.index);
    assert!((wrapped.strength[0] - fired.strength[0]).abs() < 1e-6);
}

#[test]
fn a_periodic_input_among_others_fires_across_the_seam_with_its_stride() {
    // Inputs (x: 3 MFs with ends, angle: 6 MFs on a ring, y: 4 MFs with ends): the angle's stride
    // is 4, so across its seam the upper MF's rule is 5·4 below the lower one's.
    let pi = std::f32::consts::PI;
    let line = |name: &str, mfs| InputGrid {
        name: name.into(),
        mfs,
        lo: 0.0,
        hi: 1.0,
        periodic: false,
    };
    let rb = RuleBase::new(vec![line("x", 3), periodic_grid(6), line("y", 4)]);
    assert_eq!(rb.strides, vec![24, 4, 1]);
    let mut fired = FiredRules::for_rule_base(&rb);
    let angle = pi - 0.1; // in the seam's gap: MFs 5 and 0
    fuzzy::fire(&rb, &[0.25, angle, 0.5], &mut fired);
    for (corner, &index) in fired.index.iter().enumerate() {
        let bits = [(corner >> 2) & 1, (corner >> 1) & 1, corner & 1];
        let mf = [bits[0] as u32, [5, 0][bits[1]], 1 + bits[2] as u32];
        assert_eq!(index as usize, rb.rule_index(&mf), "corner {corner}");
    }
    assert!((fired.strength.iter().sum::<f32>() - 1.0).abs() < 1e-6);
}

fn arb_mixed_rule_base() -> impl Strategy<Value = RuleBase> {
    arb_mixed_rule_base_of(2..12, 7)
}

/// Rule bases of 1 to `inputs` inputs of `mfs` MFs each, some periodic.
fn arb_mixed_rule_base_of(
    mfs: std::ops::Range<u32>,
    inputs: usize,
) -> impl Strategy<Value = RuleBase> {
    prop::collection::vec(
        (mfs, -50.0f32..50.0, 0.1f32..80.0, any::<bool>()),
        1..=inputs,
    )
    .prop_map(|inputs| {
        RuleBase::new(
            inputs
                .into_iter()
                .enumerate()
                .map(|(i, (mfs, lo, width, periodic))| InputGrid {
                    name: format!("x{i}"),
                    mfs,
                    lo,
                    hi: lo + width,
                    periodic,
                })
                .collect(),
        )
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// With periodic inputs among the others: exactly 2^n distinct rules fire, strengths sum to
    /// 1, each fired MF is the state's lower MF or the next one on the ring, and a periodic
    /// input's state moved by whole periods fires the same rules.
    #[test]
    fn periodic_inputs_partition_unity_on_the_ring(
        rb in arb_mixed_rule_base(),
        xs in prop::collection::vec(-200.0f32..200.0, 7),
        turns in -3i32..=3,
    ) {
        let mut fired = FiredRules::for_rule_base(&rb);
        fuzzy::fire(&rb, &xs[..rb.inputs.len()], &mut fired);
        let mut sorted = fired.index.clone();
        sorted.sort_unstable();
        sorted.dedup();
        prop_assert_eq!(sorted.len(), fired.index.len());
        prop_assert!(fired.index.iter().all(|&i| (i as usize) < rb.rules));
        let sum: f32 = fired.strength.iter().sum();
        prop_assert!((sum - 1.0).abs() < 1e-5, "sum {}", sum);
        for &rule in &fired.index {
            for (i, m) in rb.mf_indices(rule as usize).into_iter().enumerate() {
                let input = &rb.inputs[i];
                let (lower, _) = fuzzy::membership(input, xs[i]);
                let upper = if input.periodic { (lower + 1) % input.mfs } else { lower + 1 };
                prop_assert!(m == lower || m == upper);
            }
        }
        // Whole periods on the periodic inputs inside their range: the same fired rules.
        let inside: Vec<f32> = rb.inputs.iter().zip(&xs).map(|(g, &x)| {
            g.lo + (x + 200.0) / 400.0 * (g.hi - g.lo) * 0.999
        }).collect();
        let moved: Vec<f32> = rb.inputs.iter().zip(&inside).map(|(g, &x)| {
            if g.periodic { x + turns as f32 * (g.hi - g.lo) } else { x }
        }).collect();
        let (mut a, mut b) = (FiredRules::for_rule_base(&rb), FiredRules::for_rule_base(&rb));
        fuzzy::fire(&rb, &inside, &mut a);
        fuzzy::fire(&rb, &moved, &mut b);
        for (k, (sa, sb)) in a.strength.iter().zip(&b.strength).enumerate() {
            // Rounding of x + k·period may move a state on a centre to the neighbouring pair,
            // with the rule that differs at degree 0.
            if a.index[k] == b.index[k] {
                prop_assert!((sa - sb).abs() < 1e-3, "corner {} {} vs {}", k, sa, sb);
            } else {
                prop_assert!(sa.abs() < 1e-3 && sb.abs() < 1e-3);
            }
        }
    }

    /// The CPU engine's lanes: `fire` over 8 lanes, periodic inputs among them, equals each lane
    /// fired alone, bit for bit.
    #[test]
    fn periodic_lanes_equal_single_states(rb in arb_mixed_rule_base(), xs in prop::collection::vec(-200.0f32..200.0, 56)) {
        let n = rb.inputs.len();
        let mut lanes = FiredRules::<8>::for_lanes(&rb);
        let mut x = vec![0f32; n * 8];
        for i in 0..n {
            for l in 0..8 {
                x[i * 8 + l] = xs[l * 7 + i];
            }
        }
        fuzzy::fire::<8>(&rb, &x, &mut lanes);
        for l in 0..8 {
            let state: Vec<f32> = (0..n).map(|i| xs[l * 7 + i]).collect();
            let mut one = FiredRules::for_rule_base(&rb);
            fuzzy::fire(&rb, &state, &mut one);
            for c in 0..rb.fired_count() {
                prop_assert_eq!(lanes.index[c * 8 + l], one.index[c]);
                prop_assert_eq!(lanes.strength[c * 8 + l].to_bits(), one.strength[c].to_bits());
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    /// Corners 2j and 2j + 1 fire adjacent rules whenever the last input has ends, in every
    /// lane (`FiredRules::adjacent_pairs`), and `facl_core::update` over such pairs moves every rule
    /// by the bits of the one-rule-at-a-time update; with a periodic last input it is not
    /// claimed, and the update goes rule by rule.
    #[test]
    fn adjacent_pairs_fire_adjacent_rules_and_update_as_single_rules(
        // At most 5^7 = 78,125 rules in each of the 8 lanes' tables.
        rb in arb_mixed_rule_base_of(2..6, 7),
        xs in prop::collection::vec(-200.0f32..200.0, 56),
        steps in prop::collection::vec(-3.0f32..3.0, 16),
        start in -1.0f32..1.0,
    ) {
        let n = rb.inputs.len();
        let mut lanes = FiredRules::<8>::for_lanes(&rb);
        let x: Vec<f32> = (0..n * 8).map(|k| xs[(k % 8) * 7 + k / 8]).collect();
        fuzzy::fire::<8>(&rb, &x, &mut lanes);
        prop_assert_eq!(lanes.adjacent_pairs, !rb.inputs[n - 1].periodic);
        if lanes.adjacent_pairs {
            for (c, pair) in lanes.index.chunks(16).enumerate() {
                for l in 0..8 {
                    prop_assert_eq!(pair[8 + l], pair[l] + 1, "corners {} and {}, lane {}", 2 * c, 2 * c + 1, l);
                }
            }
        }
        let steps: [Consequents; 8] =
            std::array::from_fn(|l| Consequents { actor: steps[2 * l], critic: steps[2 * l + 1] });
        let table: Vec<Consequents> = (0..8 * rb.rules)
            .map(|k| Consequents { actor: start * k as f32, critic: -start / (1 + k) as f32 })
            .collect();
        let (mut paired, mut single) = (table.clone(), table);
        let mut one_by_one = lanes.clone();
        one_by_one.adjacent_pairs = false;
        facl_core::facl::update(&lanes, &steps, &mut paired);
        facl_core::facl::update(&one_by_one, &steps, &mut single);
        let bits = |t: &[Consequents]| -> Vec<(u32, u32)> {
            t.iter().map(|k| (k.actor.to_bits(), k.critic.to_bits())).collect()
        };
        prop_assert_eq!(bits(&paired), bits(&single));
    }
}
