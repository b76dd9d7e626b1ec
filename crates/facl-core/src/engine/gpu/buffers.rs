//! The fixed headers the host and the kernel exchange, one `#[repr(C)]` Pod struct each, and
//! their WGSL twins generated from them (as vello keeps `ConfigUniform` and `config.wgsl`):
//! `Control` becomes the kernel's uniform struct; every header's fields become word offsets
//! (`offset_of!` / 4) named `PREFIX_FIELD`, which the kernel indexes its `array<u32>` buffers
//! with (a trial's parameters, state and episode records are a header and then arrays whose
//! lengths depend on the task). The host writes and decodes them with bytemuck.

use std::fmt::Write;

use bytemuck::{Pod, Zeroable};

use crate::fuzzy::MAX_INPUTS;

/// A field type's WGSL name.
pub trait WgslType {
    const WGSL: &'static str;
}

impl WgslType for u32 {
    const WGSL: &'static str = "u32";
}

impl WgslType for f32 {
    const WGSL: &'static str = "f32";
}

impl<T: WgslType, const N: usize> WgslType for [T; N] {
    // Only offsets are generated for headers with arrays; a struct twin of one is never made.
    const WGSL: &'static str = "array";
}

/// Defines a Pod header struct and its WGSL twin: `wgsl_offsets()` (a `PREFIX_FIELD` constant
/// per field), `wgsl_struct()` (the struct, for a uniform) and `WORDS`.
macro_rules! kernel_header {
    (
        $(#[$meta:meta])*
        pub struct $name:ident, prefix $prefix:literal {
            $($(#[$field_meta:meta])* $field:ident: $ty:ty),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
        pub struct $name {
            $($(#[$field_meta])* pub $field: $ty),+
        }

        #[allow(dead_code, reason = "generated for every header; each uses what it needs")]
        impl $name {
            /// 32-bit words of the header.
            pub const WORDS: usize = size_of::<Self>() / 4;

            /// The WGSL constants `PREFIX_FIELD`: each field's word offset.
            pub fn wgsl_offsets() -> String {
                let mut wgsl = String::new();
                $(
                    let name = format!("{}_{}", $prefix, stringify!($field).to_uppercase());
                    let offset = std::mem::offset_of!($name, $field) / 4;
                    writeln!(wgsl, "const {name}: u32 = {offset}u;").expect("writing to a String");
                )+
                wgsl
            }

            /// The WGSL struct of the same fields.
            pub fn wgsl_struct() -> String {
                let mut wgsl = format!("struct {} {{\n", stringify!($name));
                $(
                    writeln!(wgsl, "    {}: {},", stringify!($field), <$ty as WgslType>::WGSL)
                        .expect("writing to a String");
                )+
                wgsl.push_str("}\n");
                wgsl
            }

            /// The header at the start of `words`.
            pub fn read(words: &[u32]) -> Self {
                bytemuck::pod_read_unaligned(bytemuck::cast_slice(&words[..Self::WORDS]))
            }

            /// The header's words.
            pub fn words(&self) -> &[u32] {
                bytemuck::cast_slice(std::slice::from_ref(self))
            }
        }
    };
}

kernel_header! {
    /// The kernel's uniform: what one dispatch of a batch runs.
    pub struct Control, prefix "CONTROL" {
        steps: u32,
        batch_trials: u32,
        record_capacity: u32,
        words_per_binding: u32,
        trajectory_stride: u32,
        records_base: u32,
        /// Nonzero when a checkpoint is due: a trial stops at the end of its episode and one
        /// between episodes does not start the next.
        pausing: u32,
        /// Iterations of the kernel's check, at the end of a dispatch, that the adapter ran
        /// every loop to its end (`StateHeader::loops_cut`).
        loop_check: u32,
    }
}

kernel_header! {
    /// The start of a trial's parameter block; its bodies, landmarks, learners
    /// (`LearnerParams`) and game parameters follow.
    pub struct TrialHeader, prefix "P" {
        trial: u32,
        seed: [u32; 2],
        max_steps: u32,
        /// The end of the trial's episode range.
        episodes: u32,
        dt: f32,
        /// Word of the batch's parameter buffer where the trial's recorded episodes are listed.
        record_list: u32,
        record_count: u32,
        /// The trial's slot in the trajectory buffer, `u32::MAX` for none.
        trajectory_slot: u32,
    }
}

kernel_header! {
    /// One learner's parameters in a trial's block.
    pub struct LearnerParams, prefix "P" {
        alpha0: f32,
        beta0: f32,
        gamma: f32,
        sigma0: f32,
        alpha_decay: f32,
        beta_decay: f32,
        sigma_decay: f32,
        /// (lo, hi) of each input's grid.
        ranges: [[f32; 2]; MAX_INPUTS],
    }
}

kernel_header! {
    /// The start of a trial's state, written by the kernel at the end of each dispatch (and by
    /// the host before the first, `episode` giving the trial's first); its bodies and the
    /// learners' returns follow.
    pub struct StateHeader, prefix "S" {
        episode: u32,
        step: u32,
        status: u32,
        diverged_learner: u32,
        diverged_episode: u32,
        diverged_step: u32,
        /// Nonzero when the adapter ended the trial's loops early in the last dispatch
        /// (llvmpipe's loop limiter, `trials.wgsl`): its results would be wrong.
        loops_cut: u32,
    }
}

kernel_header! {
    /// The start of an episode record; the learners' returns, the game's distances and the
    /// final bodies follow.
    pub struct RecordHeader, prefix "R" {
        episode: u32,
        steps: u32,
        outcome: u32,
    }
}

/// Every header's offsets, and the uniform's struct, for the kernel's generated header.
pub fn wgsl() -> String {
    [
        Control::wgsl_struct(),
        TrialHeader::wgsl_offsets(),
        LearnerParams::wgsl_offsets(),
        StateHeader::wgsl_offsets(),
        RecordHeader::wgsl_offsets(),
    ]
    .concat()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_and_the_uniform_struct_follow_the_rust_fields() {
        let wgsl = wgsl();
        for line in [
            "const P_SEED: u32 = 1u;",
            "const P_MAX_STEPS: u32 = 3u;",
            "const P_TRAJECTORY_SLOT: u32 = 8u;",
            "const P_RANGES: u32 = 7u;",
            "const S_LOOPS_CUT: u32 = 6u;",
            "const R_OUTCOME: u32 = 2u;",
            "    loop_check: u32,\n}",
        ] {
            assert!(wgsl.contains(line), "{line} in\n{wgsl}");
        }
        assert_eq!((TrialHeader::WORDS, StateHeader::WORDS), (9, 7));
        assert_eq!(LearnerParams::WORDS, 7 + 2 * MAX_INPUTS);
        let state = StateHeader {
            episode: 4,
            loops_cut: 1,
            ..Default::default()
        };
        assert_eq!(StateHeader::read(state.words()), state);
    }
}
