//! What the host and the kernel exchange, each defined once in Rust with its WGSL twin generated
//! from it (as vello keeps `ConfigUniform` and `config.wgsl`): the kernel's bindings
//! (`bindings`); the fixed headers, one `#[repr(C)]` Pod struct each (`kernel_header!`), of
//! which `Control` becomes the kernel's uniform struct and every header's fields become word
//! offsets (`offset_of!` / 4) named `PREFIX_FIELD`, which the kernel indexes its `array<u32>`
//! buffers and its `STRUCTURE` with; `Hyper`, a learner's parameters; and the blocks whose
//! sections' lengths depend on the task (`kernel_block!`: a trial's parameters, state and
//! episode records are a header and then such sections). The host writes and decodes them with
//! bytemuck.

use std::fmt::Write;

use bytemuck::{Pod, Zeroable};

use crate::facl::Hyper;
use crate::fuzzy::MAX_INPUTS;

/// Weight bindings of a kernel whose weights are split (`weights0` … `weights3`,
/// `shaders/weights/split.wgsl`).
pub const WEIGHT_BINDINGS: u64 = 4;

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

impl WgslType for Hyper {
    const WGSL: &'static str = "Hyper";
}

impl<T: WgslType, const N: usize> WgslType for [T; N] {
    // Only offsets are generated for headers with arrays; a struct twin of one is never made.
    const WGSL: &'static str = "array";
}

/// Defines a Pod header struct and its WGSL twin: `wgsl_offsets()` (a `PREFIX_FIELD` constant
/// per field, and with `words "NAME"` a constant `NAME` of its words, for arrays of it),
/// `wgsl_struct()` (the struct, for a uniform) and `WORDS`.
macro_rules! kernel_header {
    (
        $(#[$meta:meta])*
        pub struct $name:ident, prefix $prefix:literal $(, words $words:literal)? {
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
                $(
                    writeln!(wgsl, "const {}: u32 = {}u;", $words, Self::WORDS)
                        .expect("writing to a String");
                )?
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

        impl WgslType for $name {
            const WGSL: &'static str = stringify!($name);
        }
    };
}

/// Defines a block of words that starts with `after` header words and goes on with sections
/// whose lengths depend on the task's shape, one after another: `of(shape)` gives each
/// section's word range and the block's `words`; `wgsl()` a constant `PREFIX_SECTION` of each
/// section's first word, and the block's words named `stride`.
macro_rules! kernel_block {
    (
        $(#[$meta:meta])*
        pub struct $name:ident of $shape:ident: $input:ty,
            prefix $prefix:literal, stride $stride:literal {
            after $header:expr;
            $($(#[$field_meta:meta])* $field:ident: $len:expr),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Debug, PartialEq)]
        pub struct $name {
            $($(#[$field_meta])* pub $field: std::ops::Range<usize>,)+
            /// Words of the whole block.
            pub words: usize,
        }

        impl $name {
            /// The block's sections for `shape`.
            pub fn of($shape: &$input) -> Self {
                let mut words = $header;
                $(
                    let start = words;
                    words += $len;
                    let $field = start..words;
                )+
                Self { $($field,)+ words }
            }

            /// The WGSL constants of the sections' first words and of the block's words.
            pub fn wgsl(&self) -> String {
                let mut wgsl = String::new();
                $(
                    let name = format!("{}_{}", $prefix, stringify!($field).to_uppercase());
                    writeln!(wgsl, "const {name}: u32 = {}u;", self.$field.start)
                        .expect("writing to a String");
                )+
                writeln!(wgsl, "const {}: u32 = {}u;", $stride, self.words)
                    .expect("writing to a String");
                wgsl
            }
        }
    };
}
pub(super) use kernel_block;

kernel_header! {
    /// The kernel's uniform: what one dispatch of a batch runs.
    pub struct Control, prefix "CONTROL" {
        steps: u32,
        batch_trials: u32,
        record_capacity: u32,
        words_per_binding: u32,
        trajectory_stride: u32,
        /// Word of `Records::words` where the trials' record counts begin, after the record
        /// slots; their pause flags follow (`plan::BatchLayout::record_heads`).
        record_heads: u32,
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
    pub struct LearnerParams, prefix "P", words "P_LEARNER_STRIDE" {
        hyper: Hyper,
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
        /// Nonzero when the trial's rule lanes were not the consecutive subgroup invocations the
        /// subgroup sums take (`shaders/layouts/sums/subgroup.wgsl`): its sums would be wrong.
        lanes_out_of_order: u32,
    }
}

kernel_header! {
    /// The start of an episode record; the learners' returns, the game's distances and the
    /// final bodies follow.
    pub struct RecordHeader, prefix "R" {
        episode: u32,
        steps: u32,
        outcome: u32,
        /// The trial's index in its batch: records of all trials share the drain's slots in
        /// the order they were written, and the host routes each to its trial.
        trial: u32,
    }
}

kernel_header! {
    /// How a body moves, in the task's structure (`STRUCTURE`, a constant of the kernel).
    pub struct DriveLayout, prefix "D", words "DRIVE_LAYOUT_STRIDE" {
        /// `DRIVE_*`.
        kind: u32,
        /// The body a pure pursuer chases.
        target: u32,
    }
}

kernel_header! {
    /// One learner in the task's structure: its body, its inputs, and the word offset of its
    /// weights inside a trial's.
    pub struct LearnerLayout, prefix "L", words "LEARNER_LAYOUT_STRIDE" {
        body: u32,
        input_count: u32,
        weight_offset: u32,
        inputs: [InputLayout; MAX_INPUTS],
    }
}

kernel_header! {
    /// One input of a learner in the task's structure.
    pub struct InputLayout, prefix "I", words "INPUT_LAYOUT_STRIDE" {
        mfs: u32,
        stride: u32,
        /// `FEATURE_*`.
        feature: u32,
        /// `REFERENCE_*`, and which body or landmark.
        target_kind: u32,
        target: u32,
        /// 1 for a periodic input, else 0.
        periodic: u32,
    }
}

/// A buffer of a batch that the kernel binds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BatchBuffer {
    /// The uniform `Control` of a dispatch.
    Control,
    /// The trials' parameter blocks and lists of recorded episodes.
    Params,
    /// The trials' states.
    States,
    /// The episode records of the drain in flight (one of the record sets): `Records`, a
    /// cursor and then the records appended through it.
    Records,
    /// The recorded episodes' trajectories.
    Trajectories,
    /// The k-th weight binding.
    Weights(usize),
}

/// How the kernel accesses a binding: its WGSL address space and access mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    /// `var<uniform>`.
    Uniform,
    /// `var<storage, read>`.
    Read,
    /// `var<storage, read_write>`.
    ReadWrite,
}

/// One binding of the kernel.
#[derive(Clone, Debug, PartialEq)]
pub struct Binding {
    /// The batch's buffer bound there.
    pub buffer: BatchBuffer,
    /// `@group`, always 0.
    pub group: u32,
    /// `@binding`, its index in the list.
    pub binding: u32,
    /// The WGSL variable.
    pub name: String,
    /// How the kernel accesses it.
    pub access: Access,
    /// The WGSL type of the variable.
    pub wgsl_type: &'static str,
}

impl Binding {
    fn wgsl(&self) -> String {
        let space = match self.access {
            Access::Uniform => "uniform",
            Access::Read => "storage, read",
            Access::ReadWrite => "storage, read_write",
        };
        format!(
            "@group({}) @binding({}) var<{space}> {}: {};\n",
            self.group, self.binding, self.name, self.wgsl_type
        )
    }
}

/// The kernel's bindings, all in group 0 and numbered in order from 0 (as
/// `Gpu::bind_buffers` binds them): the uniform, the batch's buffers, then `weight_bindings`
/// weight bindings (1, or `WEIGHT_BINDINGS` when split).
pub fn bindings(weight_bindings: u64) -> Vec<Binding> {
    let fixed = [
        (BatchBuffer::Control, "control", Access::Uniform, "Control"),
        (BatchBuffer::Params, "params", Access::Read, "array<u32>"),
        (
            BatchBuffer::States,
            "states",
            Access::ReadWrite,
            "array<u32>",
        ),
        (
            BatchBuffer::Records,
            "records",
            Access::ReadWrite,
            "Records",
        ),
        (
            BatchBuffer::Trajectories,
            "trajectories",
            Access::ReadWrite,
            "array<f32>",
        ),
    ]
    .map(|(buffer, name, access, wgsl_type)| (buffer, name.to_string(), access, wgsl_type));
    let weights = (0..weight_bindings as usize).map(|k| {
        let name = format!("weights{k}");
        (
            BatchBuffer::Weights(k),
            name,
            Access::ReadWrite,
            "array<vec2<f32>>",
        )
    });
    fixed
        .into_iter()
        .chain(weights)
        .enumerate()
        .map(|(binding, (buffer, name, access, wgsl_type))| Binding {
            buffer,
            group: 0,
            binding: binding as u32,
            name,
            access,
            wgsl_type,
        })
        .collect()
}

/// Words of a record set before `Records::words`: the cursor, the slots appended so far.
pub const RECORD_CURSOR_WORDS: usize = 1;

/// The record set's WGSL struct: the cursor (`RECORD_CURSOR_WORDS`) that `record_episode`
/// appends through, an atomic shared by the batch's trials, then the records and the trials'
/// heads (`Control::record_heads`).
const RECORDS_STRUCT: &str =
    "struct Records {\n    cursor: atomic<u32>,\n    words: array<u32>,\n}\n";

/// `Hyper`'s WGSL struct, from its Rust fields (facl.wgsl's `episode_rates` reads it).
pub fn hyper_struct() -> String {
    let mut wgsl = String::from("struct Hyper {\n");
    for field in Hyper::FIELDS {
        writeln!(wgsl, "    {field}: f32,").expect("writing to a String");
    }
    wgsl.push_str("}\n");
    wgsl
}

/// The kernel's `read_hyper(at)`: the `Hyper` at word `at` of the trial's parameter block
/// (`trial_f32` of trials.wgsl), its f32 fields one word each, in order.
fn hyper_reader() -> String {
    let fields: Vec<String> = (0..Hyper::FIELDS.len())
        .map(|k| format!("trial_f32(at + {k}u)"))
        .collect();
    format!(
        "fn read_hyper(at: u32) -> Hyper {{\n    return Hyper({});\n}}\n",
        fields.join(", ")
    )
}

/// The bindings, the uniform's and `Hyper`'s structs, the reader of a `Hyper` and every
/// header's offsets, for the kernel's generated header.
pub fn wgsl(weight_bindings: u64) -> String {
    let bindings: String = bindings(weight_bindings)
        .iter()
        .map(Binding::wgsl)
        .collect();
    [
        Control::wgsl_struct(),
        RECORDS_STRUCT.to_string(),
        bindings,
        hyper_struct(),
        hyper_reader(),
        TrialHeader::wgsl_offsets(),
        LearnerParams::wgsl_offsets(),
        StateHeader::wgsl_offsets(),
        RecordHeader::wgsl_offsets(),
        DriveLayout::wgsl_offsets(),
        LearnerLayout::wgsl_offsets(),
        InputLayout::wgsl_offsets(),
    ]
    .concat()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_and_the_uniform_struct_follow_the_rust_fields() {
        let wgsl = wgsl(1);
        for line in [
            "const P_SEED: u32 = 1u;",
            "const P_MAX_STEPS: u32 = 3u;",
            "const P_TRAJECTORY_SLOT: u32 = 8u;",
            "const P_HYPER: u32 = 0u;",
            "const P_RANGES: u32 = 7u;",
            "const P_LEARNER_STRIDE: u32 = 23u;",
            "const L_INPUTS: u32 = 3u;",
            "const LEARNER_LAYOUT_STRIDE: u32 = 51u;",
            "const I_PERIODIC: u32 = 5u;",
            "const INPUT_LAYOUT_STRIDE: u32 = 6u;",
            "const DRIVE_LAYOUT_STRIDE: u32 = 2u;",
            "    sigma_decay: f32,\n}",
            "return Hyper(trial_f32(at + 0u), trial_f32(at + 1u),",
            "trial_f32(at + 6u));",
            "const S_LOOPS_CUT: u32 = 6u;",
            "const S_LANES_OUT_OF_ORDER: u32 = 7u;",
            "const R_OUTCOME: u32 = 2u;",
            "const R_TRIAL: u32 = 3u;",
            "struct Records {\n    cursor: atomic<u32>,\n    words: array<u32>,\n}",
            "    loop_check: u32,\n}",
        ] {
            assert!(wgsl.contains(line), "{line} in\n{wgsl}");
        }
        assert_eq!((TrialHeader::WORDS, StateHeader::WORDS), (9, 8));
        assert_eq!(LearnerParams::WORDS, 7 + 2 * MAX_INPUTS);
        let state = StateHeader {
            episode: 4,
            loops_cut: 1,
            ..Default::default()
        };
        assert_eq!(StateHeader::read(state.words()), state);
    }

    #[test]
    fn bindings_are_numbered_in_order_with_the_weights_last() {
        let split = bindings(WEIGHT_BINDINGS);
        let named: Vec<(u32, &str)> = split.iter().map(|b| (b.binding, b.name.as_str())).collect();
        assert_eq!(
            named,
            [
                (0, "control"),
                (1, "params"),
                (2, "states"),
                (3, "records"),
                (4, "trajectories"),
                (5, "weights0"),
                (6, "weights1"),
                (7, "weights2"),
                (8, "weights3"),
            ]
        );
        assert_eq!(split[8].buffer, BatchBuffer::Weights(3));
        assert_eq!(bindings(1).len(), 6);
        let wgsl = wgsl(1);
        assert!(wgsl.contains("@group(0) @binding(0) var<uniform> control: Control;\n"));
        assert!(wgsl.contains("@group(0) @binding(1) var<storage, read> params: array<u32>;\n"));
        assert!(
            wgsl.contains("@group(0) @binding(3) var<storage, read_write> records: Records;\n")
        );
        assert!(wgsl.contains(
            "@group(0) @binding(5) var<storage, read_write> weights0: array<vec2<f32>>;\n"
        ));
        assert!(!wgsl.contains("weights1"));
    }
}
