//! Fuzzy Actor-Critic Learning (paper Algorithm 1, eqs. 2, 8, 12) and the per-episode decay of
//! the learning rates and exploration noise. Mirrored function for function by `shaders/facl.wgsl`.

use bytemuck::{Pod, Zeroable};
use serde::{Deserialize, Serialize};

use crate::error::{KeyError, check};
use crate::fuzzy::{Consequents, FiredRules};

/// Defines `Hyper` from one list of (field = the paper's default, the range check a task file's
/// value must pass), so that its GPU twin (the kernel's WGSL struct and the reader of a trial's
/// parameter block, `engine::gpu::buffers`), a task file's `[learning]` section
/// (`HyperOverrides`: every field optional, resolved over the enclosing level) and the check of
/// its values are generated from it: a new hyperparameter is one line here.
macro_rules! hyperparameters {
    (
        $(#[$meta:meta])*
        pub struct $name:ident / $overrides:ident {
            $($(#[$field_meta:meta])* $field:ident = $default:literal, $check:ident);+ $(;)?
        }
    ) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Pod, Zeroable)]
        pub struct $name {
            $($(#[$field_meta])* pub $field: f32),+
        }

        impl Default for $name {
            /// The paper's values (§4.1.1).
            fn default() -> Self {
                Self { $($field: $default),+ }
            }
        }

        impl $name {
            /// The fields' names in memory order, one f32 word each.
            pub const FIELDS: &[&str] = &[$(stringify!($field)),+];

            /// Every value within its range; an error names `prefix.FIELD`.
            pub fn check(&self, prefix: &str) -> Result<(), KeyError> {
                $(check::$check(&format!("{prefix}.{}", stringify!($field)), self.$field)?;)+
                Ok(())
            }
        }

        const _: () = assert!(size_of::<$name>() == 4 * $name::FIELDS.len());

        /// A task file's hyperparameters (`[learning]`, `[learners.NAME.learning]`): any left out
        /// takes the value of the enclosing level.
        #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $overrides {
            $($(#[$field_meta])* pub $field: Option<f32>),+
        }

        impl From<$name> for $overrides {
            /// Every value given: the section that sets exactly `hyper`.
            fn from(hyper: $name) -> Self {
                Self { $($field: Some(hyper.$field)),+ }
            }
        }

        impl $overrides {
            /// These values over `base`'s.
            pub fn over(&self, base: $name) -> $name {
                $name { $($field: self.$field.unwrap_or(base.$field)),+ }
            }
        }
    };
}

hyperparameters! {
    /// The hyperparameters of one learning agent. `sigma0` is the standard deviation of the
    /// exploration noise (the paper calls it a variance, in rad/s).
    pub struct Hyper / HyperOverrides {
        /// The critic's rate α at episode 0 (eq. 12).
        alpha0 = 0.1, non_negative;
        /// The actor's rate β at episode 0 (eq. 8); 0 freezes the actor.
        beta0 = 0.05, non_negative;
        /// The discount γ of the TD error (eq. 2), in [0, 1).
        gamma = 0.25, discount;
        /// The exploration noise's standard deviation at episode 0, in the action's unit.
        sigma0 = 3.0, non_negative;
        /// α's factor per episode, in (0, 1].
        alpha_decay = 0.999, unit_interval;
        /// β's factor per episode, in (0, 1].
        beta_decay = 0.995, unit_interval;
        /// σ's factor per episode, in (0, 1].
        sigma_decay = 0.994, unit_interval;
    }
}

/// Rates in force during one episode: `α_k = α0·decay^k` with `k` the episode index from 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rates {
    /// Critic learning rate α_k (eq. 12).
    pub alpha: f32,
    /// Actor learning rate β_k (eq. 8).
    pub beta: f32,
    /// Exploration noise's standard deviation σ_k.
    pub sigma: f32,
}

/// The rates of episode `episode` (from 0): each initial value times its decay to the k-th
/// power.
pub fn episode_rates(hyper: &Hyper, episode: u32) -> Rates {
    let k = episode as i32;
    Rates {
        alpha: hyper.alpha0 * hyper.alpha_decay.powi(k),
        beta: hyper.beta0 * hyper.beta_decay.powi(k),
        sigma: hyper.sigma0 * hyper.sigma_decay.powi(k),
    }
}

/// TD error (eq. 2). `next_value` is 0 on a terminal transition (escape, capture, reach); the
/// step cap is a truncation and bootstraps from `V(x_{t+1})`.
#[inline]
pub fn td_error(reward: f32, gamma: f32, next_value: f32, value: f32) -> f32 {
    reward + gamma * next_value - value
}

/// The steps of the critic (eq. 12) and actor (eq. 8) updates before the firing strength:
/// `α δ` and `β δ ε`, with `noise` the exploration term `ε = a_t − u_t`.
#[inline]
pub fn td_steps(rates: &Rates, delta: f32, noise: f32) -> Consequents {
    Consequents {
        actor: rates.beta * delta * noise,
        critic: rates.alpha * delta,
    }
}

/// Critic and actor updates on the fired rules of `x_t` only, in each lane: rule `k` moves by
/// `steps · Φ_k`. `rules` holds the lanes' rule tables one after another
/// (`fuzzy::lane_rules`); the fired rules of one lane are distinct, so no update is lost. Where
/// the fired rules come in adjacent pairs, each lane reads and writes a pair's two rules (16
/// bytes) at once: the same sums, half the accesses.
#[inline(always)] // into the engine's AVX2 build of the step (engine::cpu)
pub fn update<const W: usize>(
    fired: &FiredRules<W>,
    steps: &[Consequents; W],
    rules: &mut [Consequents],
) {
    let per_lane = rules.len() / W;
    let (index, _) = fired.index.as_chunks::<W>();
    let (strength, _) = fired.strength.as_chunks::<W>();
    let moved = |k: Consequents, step: Consequents, strength: f32| Consequents {
        actor: k.actor + step.actor * strength,
        critic: k.critic + step.critic * strength,
    };
    if fired.adjacent_pairs {
        let (index, _) = index.as_chunks::<2>();
        let (strength, _) = strength.as_chunks::<2>();
        for ([lower, _], [s0, s1]) in index.iter().zip(strength) {
            for l in 0..W {
                let at = l * per_lane + lower[l] as usize;
                let pair: &mut [Consequents; 2] = (&mut rules[at..at + 2]).try_into().unwrap();
                *pair = [
                    moved(pair[0], steps[l], s0[l]),
                    moved(pair[1], steps[l], s1[l]),
                ];
            }
        }
        return;
    }
    for (index, strength) in index.iter().zip(strength) {
        for l in 0..W {
            let k = &mut rules[l * per_lane + index[l] as usize];
            *k = moved(*k, steps[l], strength[l]);
        }
    }
}
