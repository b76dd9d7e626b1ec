//! Memory planning: how many trials go into one batch so that every buffer of the batch fits
//! the adapter's binding and buffer limits, and how a batch's weights are spread over the
//! kernel's weight bindings. A batch too large for one binding is split, never truncated.

use std::ops::Range;

use crate::error::{Error, Result};

/// Weight bindings of the kernel (`weights0` … `weights3` in `shaders/trials.wgsl`).
pub const WEIGHT_BINDINGS: u64 = 4;

/// What one trial needs, in bytes, besides its weights.
#[derive(Clone, Copy, Debug)]
pub struct TrialFootprint {
    pub weight_words: u64,
    pub param_bytes: u64,
    pub state_bytes: u64,
    pub record_bytes: u64,
    pub trajectory_bytes: u64,
}

impl TrialFootprint {
    /// Device bytes of one trial, weights included.
    pub fn bytes(&self) -> u64 {
        4 * self.weight_words
            + self.param_bytes
            + self.state_bytes
            + self.record_bytes
            + self.trajectory_bytes
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// Trial ranges, in job order, one per batch.
    pub batches: Vec<Range<usize>>,
    /// f32 words per weight binding; a batch's weights fill binding 0 first, then 1, …
    pub words_per_binding: u64,
    /// Weight bindings the largest batch fills (1 to `WEIGHT_BINDINGS`).
    pub weight_bindings: u64,
}

/// Splits `trials` trials into batches. `binding_bytes` is the most one storage binding may
/// hold (the adapter's limit, or less to force splitting); `max_trials_per_batch` is the most
/// trials one dispatch can reach (workgroups per dimension² × trials per workgroup). With
/// `one_weight_binding`, a batch's weights stay in one binding whenever a trial fits one: more
/// batches instead of the split accessor, whose switch a SIMD software adapter executes in
/// full (all four bindings' loads) at every access.
pub fn plan(
    trials: usize,
    footprint: TrialFootprint,
    binding_bytes: u64,
    max_trials_per_batch: usize,
    one_weight_binding: bool,
) -> Result<Plan> {
    // Word addresses are u32 in the kernel: the four bindings together stay below 2^32 words.
    // Even, so that no rule's (actor, critic) pair straddles two bindings.
    let words_per_binding = (binding_bytes / 4).min(u64::from(u32::MAX) / WEIGHT_BINDINGS) & !1;
    let weight_capacity = WEIGHT_BINDINGS * words_per_binding;
    if footprint.weight_words > weight_capacity {
        return Err(Error::Run(format!(
            "one trial holds {} MiB of weights, more than the {} weight bindings of this adapter can hold ({} MiB each); \
             use the CPU backend for this rule base",
            (footprint.weight_words * 4) >> 20,
            WEIGHT_BINDINGS,
            (words_per_binding * 4) >> 20
        )));
    }
    let mut per_batch = (weight_capacity / footprint.weight_words.max(1)) as usize;
    if one_weight_binding && footprint.weight_words <= words_per_binding {
        per_batch = per_batch.min((words_per_binding / footprint.weight_words.max(1)) as usize);
    }
    if footprint.param_bytes > binding_bytes {
        return Err(Error::Run(format!(
            "one trial's parameters take {} bytes, more than one storage binding of this adapter holds",
            footprint.param_bytes
        )));
    }
    per_batch = per_batch.min((binding_bytes / footprint.param_bytes.max(1)) as usize);
    for (what, bytes) in [
        ("state", footprint.state_bytes),
        ("episode records", footprint.record_bytes),
        ("trajectory", footprint.trajectory_bytes),
    ] {
        if bytes == 0 {
            continue;
        }
        if bytes > binding_bytes {
            return Err(Error::Run(format!(
                "one trial's {what} take {bytes} bytes, more than one storage binding of this adapter ({binding_bytes} bytes)"
            )));
        }
        per_batch = per_batch.min((binding_bytes / bytes) as usize);
    }
    let per_batch = per_batch.min(max_trials_per_batch).max(1);
    let batches = (0..trials)
        .step_by(per_batch)
        .map(|start| start..(start + per_batch).min(trials))
        .collect();
    let batch_words = per_batch.min(trials) as u64 * footprint.weight_words;
    Ok(Plan {
        batches,
        words_per_binding,
        weight_bindings: batch_words.div_ceil(words_per_binding).max(1),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn footprint(weight_words: u64) -> TrialFootprint {
        TrialFootprint {
            weight_words,
            param_bytes: 400,
            state_bytes: 60,
            record_bytes: 1_000,
            trajectory_bytes: 0,
        }
    }

    #[test]
    fn pursuit_1v3_on_lavapipe_fits_fourteen_trials_per_binding() {
        // 2 × 1,176,490 f32 per trial; 128 MiB per binding → 14 trials per binding, 57 in four.
        let plan = plan(100, footprint(2 * 1_176_490), 128 << 20, usize::MAX, false).unwrap();
        assert_eq!(plan.words_per_binding, 32 << 20);
        assert_eq!(plan.batches, vec![0..57, 57..100]);
        assert_eq!(plan.weight_bindings, 4);
    }

    #[test]
    fn small_bindings_split_into_more_batches_without_losing_trials() {
        let plan = plan(20, footprint(980), 8_000, usize::MAX, false).unwrap();
        // 2,000 words per binding, 8,000 in four: 8 trials by weights, 8 by records.
        assert_eq!(plan.batches, vec![0..8, 8..16, 16..20]);
        assert_eq!(plan.weight_bindings, 4);
        assert_eq!(
            super::plan(8, footprint(980), 64_000, usize::MAX, false)
                .unwrap()
                .weight_bindings,
            1
        );
    }

    #[test]
    fn software_adapters_keep_each_batch_in_one_weight_binding() {
        // Territory 1v2: 2 × 25,000 f32 per trial; 128 MiB per binding → 671 trials per
        // binding: 1,024 trials run as two single-binding batches instead of one split batch.
        let split = plan(1024, footprint(50_000), 128 << 20, usize::MAX, false).unwrap();
        assert_eq!((split.batches.len(), split.weight_bindings), (1, 2));
        let one = plan(1024, footprint(50_000), 128 << 20, usize::MAX, true).unwrap();
        assert_eq!(one.batches, vec![0..671, 671..1024]);
        assert_eq!(one.weight_bindings, 1);
        // A trial larger than one binding still splits.
        let big = plan(100, footprint(2 * 1_176_490), 8 << 20, usize::MAX, true).unwrap();
        assert_eq!(big.weight_bindings, 4);
    }

    #[test]
    fn a_trial_larger_than_all_weight_bindings_is_an_error() {
        assert!(plan(1, footprint(10_000), 8_000, usize::MAX, false).is_err());
    }
}
