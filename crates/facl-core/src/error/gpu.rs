//! What goes wrong on the GPU path, typed, so that `--backend auto` can tell a problem of the
//! device (no adapter, too little memory, a lost device: the CPU path can do the work) from one
//! of the request, which the CPU path must not be asked to repeat.

use std::time::Duration;

/// A failure of the GPU path: what went wrong, on which adapter, while doing what.
#[derive(Clone, Debug, PartialEq)]
pub struct GpuError {
    /// What went wrong.
    pub kind: GpuErrorKind,
    /// The adapter's name, once one was chosen.
    pub adapter: Option<String>,
    /// What the engine was doing, in words: `compiling the trials kernel`.
    pub doing: Option<String>,
}

/// The kinds of [`GpuError`].
#[derive(Clone, Debug, PartialEq)]
pub enum GpuErrorKind {
    /// No adapter the engine can use, or one that would not open a device: why, in words.
    NoAdapter(String),
    /// The device had too little memory for `bytes` bytes (when the engine knows them).
    OutOfMemory {
        /// The bytes of buffers asked for.
        bytes: Option<u64>,
        /// wgpu's words.
        message: String,
    },
    /// The device was lost (a driver reset, a GPU gone), or lost what it held.
    DeviceLost(String),
    /// The device did not finish its work within `after`.
    Timeout {
        /// How long the engine waited.
        after: Duration,
    },
    /// The adapter ended the kernel's loops early (llvmpipe's limit on one invocation's loop
    /// iterations), so the results would be wrong.
    LoopsCut {
        /// The steps of the dispatch that ran past the limit.
        steps_per_dispatch: u32,
    },
    /// The adapter's subgroups did not hold a trial's rule lanes as consecutive invocations in
    /// order, as the subgroup sums take them, so the results would be wrong.
    LanesOutOfOrder,
    /// wgpu or the driver refused a shader, a pipeline or a command (validation, an internal
    /// error): a defect of the engine or the driver, not of the task.
    Validation(String),
    /// The task needs more than the adapter's limits allow (a trial larger than its bindings).
    Limits(String),
    /// A count among the GPU engine's options that is 0, which would never finish a batch: the
    /// request's fault, on any device.
    BadOption {
        /// The option's name in `GpuOptions`.
        option: &'static str,
    },
}

impl GpuErrorKind {
    /// Whether the failure is the device's, so that the CPU path can do what the GPU path could
    /// not. A bad option is the request's: the same request is not to be quietly run elsewhere.
    pub fn is_device_problem(&self) -> bool {
        match self {
            Self::NoAdapter(_)
            | Self::OutOfMemory { .. }
            | Self::DeviceLost(_)
            | Self::Timeout { .. }
            | Self::LoopsCut { .. }
            | Self::LanesOutOfOrder
            | Self::Validation(_)
            | Self::Limits(_) => true,
            Self::BadOption { .. } => false,
        }
    }
}

impl GpuError {
    /// An error of `kind`, its adapter and what it was doing not yet said.
    pub fn new(kind: GpuErrorKind) -> Self {
        Self {
            kind,
            adapter: None,
            doing: None,
        }
    }

    /// The same error, on adapter `name` (kept where one is named already).
    pub fn on(mut self, name: &str) -> Self {
        self.adapter.get_or_insert_with(|| name.to_string());
        self
    }

    /// The same error, met while doing `doing` (kept where one is said already: the innermost
    /// is the most precise).
    pub fn doing(mut self, doing: impl Into<String>) -> Self {
        self.doing.get_or_insert_with(|| doing.into());
        self
    }
}

impl std::fmt::Display for GpuErrorKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoAdapter(why) => f.write_str(why),
            Self::OutOfMemory {
                bytes: Some(bytes),
                message,
            } => write!(
                f,
                "the GPU has too little memory for {} of buffers: {message}",
                crate::text::bytes(*bytes)
            ),
            Self::OutOfMemory {
                bytes: None,
                message,
            } => write!(f, "the GPU ran out of memory: {message}"),
            Self::DeviceLost(message) => write!(f, "the GPU device was lost: {message}"),
            Self::Timeout { after } => write!(f, "the GPU did not finish within {after:?}"),
            Self::LoopsCut { steps_per_dispatch } => write!(
                f,
                "the adapter ended the kernel's loops early ({steps_per_dispatch} steps per \
                 dispatch ran past its limit on loop iterations), so the results would be \
                 wrong; pass a smaller --steps-per-dispatch"
            ),
            Self::LanesOutOfOrder => f.write_str(
                "the adapter's subgroups did not hold each trial's lanes as consecutive \
                 invocations in order, as the kernel's subgroup sums take them, so the results \
                 would be wrong; pass --lanes 1 (one invocation per trial sums with no subgroup)",
            ),
            Self::Validation(message) => f.write_str(message),
            Self::Limits(message) => f.write_str(message),
            Self::BadOption { option } => write!(f, "GPU option {option} must be at least 1"),
        }
    }
}

/// `GPU `adapter`: doing: kind`, each part where known: one line.
impl std::fmt::Display for GpuError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let Some(adapter) = &self.adapter {
            write!(f, "GPU `{adapter}`: ")?;
        }
        if let Some(doing) = &self.doing {
            write!(f, "{doing}: ")?;
        }
        write!(f, "{}", self.kind)
    }
}

impl std::error::Error for GpuError {}

impl From<GpuErrorKind> for GpuError {
    fn from(kind: GpuErrorKind) -> Self {
        Self::new(kind)
    }
}

/// A driver's message of several lines (wgpu's "Validation Error\n\nCaused by:\n  …") as one:
/// its non-empty lines, trimmed, joined by ": " (by a space after a line ending in a colon).
pub fn one_line(message: &str) -> String {
    let mut out = String::new();
    for line in message.lines().map(str::trim).filter(|l| !l.is_empty()) {
        if !out.is_empty() {
            out += if out.ends_with(':') { " " } else { ": " };
        }
        out += line;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gpu_error_is_one_line_naming_the_adapter_what_ran_and_the_bytes() {
        let error = GpuError::new(GpuErrorKind::OutOfMemory {
            bytes: Some(3 << 30),
            message: one_line("Out of Memory\n\nCaused by:\n   allocation failed\n"),
        })
        .doing("a batch of 64 trials")
        .doing("training")
        .on("NVIDIA H100")
        .on("other");
        assert_eq!(
            error.to_string(),
            "GPU `NVIDIA H100`: a batch of 64 trials: the GPU has too little memory for \
             3.0 GiB of buffers: Out of Memory: Caused by: allocation failed"
        );
        let bare = GpuError::new(GpuErrorKind::NoAdapter(
            "no usable GPU adapter; adapters seen: none".into(),
        ));
        assert_eq!(
            bare.to_string(),
            "no usable GPU adapter; adapters seen: none"
        );
        let timeout = GpuError::new(GpuErrorKind::Timeout {
            after: Duration::from_secs(600),
        });
        assert_eq!(timeout.to_string(), "the GPU did not finish within 600s");
    }

    #[test]
    fn a_bad_gpu_option_is_bad_input_and_a_device_problem_a_failure() {
        use crate::error::Error;
        let bad = Error::from(GpuErrorKind::BadOption {
            option: "steps_per_dispatch",
        });
        assert_eq!(bad.exit_code(), 2);
        assert_eq!(
            bad.to_string(),
            "GPU option steps_per_dispatch must be at least 1"
        );
        let lost =
            Error::from(GpuErrorKind::DeviceLost("Destroyed: gone".into())).on_adapter("lavapipe");
        assert_eq!(lost.exit_code(), 1);
        assert_eq!(
            lost.to_string(),
            "GPU `lavapipe`: the GPU device was lost: Destroyed: gone"
        );
    }
}
