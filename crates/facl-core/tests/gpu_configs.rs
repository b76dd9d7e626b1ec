//! Every task file of `configs/` composes into a valid kernel and trains end to end on the GPU
//! path (a new game's task file is picked up by reading the folder); the GPU path's failures are
//! typed errors, and `--backend auto` trains on the CPU path only for a problem of the device.

mod common;

use std::borrow::Cow;
use std::sync::atomic::{AtomicUsize, Ordering};

use facl_core::engine::gpu::{self, GpuOptions};
use facl_core::engine::{LearnerWeights, StartWeights, TrialJob, cpu};
use facl_core::error::{Error, GpuErrorKind};
use facl_core::games::Outcome;
use facl_core::train::{self, Backend};

/// naga parses and validates each composed kernel (every variant the engine can compile, for
/// every task file of `configs/`), so a broken shader fails here with the WGSL error and its
/// location rather than at a user's first run. `tests/tint.rs` holds the same kernels to Tint.
/// No loop that counts to a shape constant (the learners, inputs, bodies, …) is left in one: the
/// composer writes each out (`unroll.rs`), which it does only to loops in its one form.
#[test]
fn every_composed_kernel_is_valid_wgsl() {
    const SHAPE_BOUNDS: [&str; 6] = [
        "LEARNERS",
        "INPUTS",
        "MAX_INPUTS",
        "BODIES",
        "LANDMARK_SLOTS",
        "DISTANCES",
    ];
    let kernels = common::composed_kernels();
    for (name, source) in &kernels {
        let rolled = source
            .lines()
            .map(|line| line.split("//").next().unwrap_or(""))
            .find(|line| {
                line.contains("for (")
                    && SHAPE_BOUNDS.iter().any(|bound| {
                        line.contains(&format!("< {bound};"))
                            || line.contains(&format!("<= {bound};"))
                    })
            });
        assert!(
            rolled.is_none(),
            "{name}: a loop the composer did not write out: {rolled:?}"
        );
        let module = naga::front::wgsl::parse_str(source)
            .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::all(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(source)));
    }
    eprintln!("naga validated {} kernels", kernels.len());
}

/// The bindings each composed kernel declares, as naga reflects them (group, binding, variable,
/// access, type), are those the host binds (`Variant::bindings`), in every variant the engine
/// can compile for every task file: no shader file declares one of its own.
#[test]
fn every_composed_kernel_declares_the_bindings_the_host_binds() {
    type Row = (u32, u32, String, gpu::Access, String);
    let (mut kernels, mut split) = (0, 0);
    for config in common::task_configs() {
        let task = common::task(&config, 1, 1, 10);
        for variant in gpu::kernel_variants(&task) {
            let source = gpu::kernel_source(&task, variant);
            let kernel = format!("{config} {variant:?}");
            let module = naga::front::wgsl::parse_str(&source)
                .unwrap_or_else(|e| panic!("{kernel}: {}", e.emit_to_string(&source)));
            let mut reflected: Vec<Row> = module
                .global_variables
                .iter()
                .filter_map(|(_, var)| {
                    let binding = var.binding.as_ref()?;
                    let name = var.name.clone().expect("bindings are named");
                    let ty = wgsl_type(&module, var.ty);
                    Some((binding.group, binding.binding, name, access(var.space), ty))
                })
                .collect();
            reflected.sort_by_key(|row| (row.0, row.1));
            let generated: Vec<Row> = variant
                .bindings()
                .into_iter()
                .map(|b| (b.group, b.binding, b.name, b.access, b.wgsl_type.into()))
                .collect();
            assert_eq!(reflected, generated, "{kernel}");
            kernels += 1;
            split += usize::from(variant.split_weights);
        }
    }
    // Both weight accessors are among them: 6 bindings with one weight binding, 9 with four.
    assert!(split > 0 && split < kernels, "{split} of {kernels}");
}

/// A binding's access, from naga's address space.
fn access(space: naga::AddressSpace) -> gpu::Access {
    let read_write = naga::StorageAccess::LOAD | naga::StorageAccess::STORE;
    match space {
        naga::AddressSpace::Uniform => gpu::Access::Uniform,
        naga::AddressSpace::Storage { access } if access == naga::StorageAccess::LOAD => {
            gpu::Access::Read
        }
        naga::AddressSpace::Storage { access } if access == read_write => gpu::Access::ReadWrite,
        other => panic!("a binding in {other:?}"),
    }
}

/// The WGSL spelling of a binding's type: a struct's name, a scalar, a vector, a runtime array.
fn wgsl_type(module: &naga::Module, ty: naga::Handle<naga::Type>) -> String {
    let scalar = |s: naga::Scalar| match (s.kind, s.width) {
        (naga::ScalarKind::Uint, 4) => "u32",
        (naga::ScalarKind::Float, 4) => "f32",
        other => panic!("a binding of scalars {other:?}"),
    };
    match &module.types[ty].inner {
        naga::TypeInner::Struct { .. } => module.types[ty].name.clone().expect("a named struct"),
        naga::TypeInner::Scalar(s) => scalar(*s).to_string(),
        naga::TypeInner::Vector { size, scalar: s } => {
            format!("vec{}<{}>", *size as u8, scalar(*s))
        }
        naga::TypeInner::Array {
            base,
            size: naga::ArraySize::Dynamic,
            ..
        } => format!("array<{}>", wgsl_type(module, *base)),
        other => panic!("a binding of type {other:?}"),
    }
}

#[test]
fn every_task_file_trains_on_the_gpu() {
    let Some(gpu) = common::gpu() else { return };
    let files = common::task_configs();
    for (layout, options) in common::layouts() {
        for file in &files {
            let config = &format!("{file} ({layout:?})");
            let task = common::task(file, 3, 4, 300);
            let jobs = common::jobs(&task, &[]);
            let results = gpu::run_on(&gpu, &jobs, &|_| {}, &options).unwrap();
            assert_eq!(results.len(), 3, "{config}");
            for (trial, result) in results.iter().enumerate() {
                assert_eq!(result.trial, trial as u32);
                assert_eq!(result.diverged, None, "{config}");
                assert_eq!(result.episodes.len(), 4, "{config}");
                for (k, episode) in result.episodes.iter().enumerate() {
                    assert_eq!(episode.episode, k as u32);
                    assert!(
                        episode.steps >= 1 && episode.steps <= 300,
                        "{config}: {episode:?}"
                    );
                    assert_ne!(episode.outcome, Outcome::Running);
                    assert!(
                        episode.returns.iter().all(|r| r.is_finite()),
                        "{config}: {episode:?}"
                    );
                }
                for (weights, learner) in result.weights.iter().zip(&task.learners) {
                    assert_eq!(weights.critic.len(), learner.rule_base.rules);
                    assert!(
                        weights.critic.iter().any(|&w| w != 0.0),
                        "{config}: {} learned nothing",
                        learner.name
                    );
                }
            }
        }
    }
}

/// `list_adapters` marks exactly the adapter that `Gpu::open` opens, and reports its limits.
#[test]
fn adapter_list_marks_the_engines_choice() {
    let Some(gpu) = common::gpu() else { return };
    let adapters = gpu::list_adapters();
    let selected: Vec<_> = adapters.iter().filter(|a| a.selected).collect();
    assert_eq!(selected.len(), 1, "{adapters:#?}");
    assert_eq!(selected[0].name, gpu.report.name);
    assert_eq!(selected[0].backend, gpu.report.backend);
    assert!(selected[0].unusable.is_none());
    assert_eq!(
        selected[0].limits.max_storage_buffer_binding_size,
        gpu.limits.max_storage_buffer_binding_size
    );
    eprintln!(
        "engine picks {} ({}, {})",
        gpu.report.name, gpu.report.backend, gpu.report.device_type
    );
}

/// An error no error scope catches (here a buffer larger than the device allows) is kept and
/// returned by the engine's next wait, instead of wgpu's default handler panicking.
#[test]
fn device_errors_outside_a_scope_are_errors_not_panics() {
    let Some(gpu) = common::gpu() else {
        return;
    };
    assert!(gpu.check().is_ok());
    let _too_large = gpu.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("too large"),
        size: gpu.limits.max_buffer_size.saturating_add(4),
        usage: wgpu::BufferUsages::STORAGE,
        mapped_at_creation: false,
    });
    let Err(facl_core::error::Error::Gpu(error)) = gpu.check() else {
        panic!("the buffer past the device's limit was not a GPU error");
    };
    assert!(
        matches!(error.kind, facl_core::error::GpuErrorKind::Validation(_)),
        "{error:?}"
    );
    assert_eq!(error.adapter.as_deref(), Some(gpu.report.name.as_str()));
    // wgpu's message of several lines ("Caused by:") is one line of the error.
    let message = error.to_string();
    assert!(!message.contains('\n'), "{message}");
    assert!(message.contains("Caused by: "), "{message}");
}

/// `train_auto_on` with one CPU thread, whose 8 SIMD lanes the 8 trials' invocations of the
/// tests below match: `auto` then takes the adapter, as it would a hardware GPU.
fn auto_on_one_thread(
    gpu: &gpu::Gpu,
    jobs: &[TrialJob],
    options: &GpuOptions,
) -> facl_core::error::Result<train::Training> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| train::train_auto_on(gpu, jobs, options, &|_| {}))
}

/// llvmpipe cutting the kernel's loops is the device's problem: `auto` trains the same jobs on
/// the CPU path, says why, and gives the CPU path's results.
#[test]
fn auto_trains_on_the_cpu_when_the_adapter_cuts_the_kernels_loops() {
    let Some(gpu) = common::gpu() else { return };
    if !gpu.is_cpu() {
        return;
    }
    let task = common::task("pursuit_1v3.toml", 8, 2, 1000);
    let options = GpuOptions {
        layout: gpu::Layout::TrialPerInvocation,
        // As if the limit were far higher: dispatches of the full 1,000 steps.
        loop_limit: Some(1 << 40),
        steps_per_dispatch: 1000,
        ..GpuOptions::default()
    };
    let jobs = TrialJob::every_trial(&task);
    let training = auto_on_one_thread(&gpu, &jobs, &options).unwrap();
    assert_eq!(training.backend, Backend::Cpu);
    let note = training.note.expect("auto says why it left the GPU");
    assert!(
        note.starts_with(&format!("the GPU path failed (GPU `{}`: ", gpu.report.name)),
        "{note}"
    );
    assert!(note.contains("ended the kernel's loops early"), "{note}");
    assert!(note.ends_with("; trained on the CPU path"), "{note}");
    assert_eq!(training.results, cpu::run(&jobs, &|_| {}).unwrap());
}

/// A trial's start read from a file of f32s (critic and actor of each rule) when an engine asks
/// for it, as `--init` reads a row of a weight file; counts the asks.
struct FromFile<'a> {
    path: std::path::PathBuf,
    rules: usize,
    asked: &'a AtomicUsize,
}

impl StartWeights for FromFile<'_> {
    fn weights(&self) -> facl_core::error::Result<Cow<'_, [LearnerWeights]>> {
        use std::io::Read;
        self.asked.fetch_add(1, Ordering::SeqCst);
        let mut bytes = vec![0u8; 8 * self.rules];
        std::fs::File::open(&self.path)
            .and_then(|mut file| file.read_exact(&mut bytes))
            .map_err(|e| Error::io(&self.path, e))?;
        let values: Vec<f32> = bytes
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
            .collect();
        let (critic, actor) = values.split_at(self.rules);
        Ok(Cow::Owned(vec![LearnerWeights {
            critic: critic.to_vec(),
            actor: actor.to_vec(),
        }]))
    }
}

/// A start file cut short (after a run checked it, say) fails the GPU path as it would the CPU
/// path: `auto` reports the file, and the CPU path never asks for a start again.
#[test]
fn auto_reports_an_unreadable_start_file_instead_of_retrying_it_on_the_cpu() {
    let Some(gpu) = common::gpu() else { return };
    let task = common::task("pursuit_1v1.toml", 8, 2, 100);
    let rules = task.learners[0].rule_base.rules;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("init.f32");
    // Half of one trial's weights: the critic, not the actor.
    std::fs::write(&path, vec![0u8; 4 * rules]).unwrap();
    let asked = AtomicUsize::new(0);
    let starts: Vec<FromFile> = (0..8)
        .map(|_| FromFile {
            path: path.clone(),
            rules,
            asked: &asked,
        })
        .collect();
    let jobs: Vec<TrialJob> = starts
        .iter()
        .enumerate()
        .map(|(t, start)| TrialJob {
            initial: Some(start),
            ..TrialJob::new(&task, t as u32)
        })
        .collect();
    let Err(error) = auto_on_one_thread(&gpu, &jobs, &GpuOptions::default()) else {
        panic!("a run from a cut start file trained");
    };
    assert!(
        matches!(&error, Error::Io { path: at, source } if at == &path
            && source.kind() == std::io::ErrorKind::UnexpectedEof),
        "{error:?}"
    );
    assert_eq!(error.exit_code(), 1);
    // The GPU path asked for the first trial's start, and nothing asked again.
    assert_eq!(asked.load(Ordering::SeqCst), 1);
}

/// A GPU option of 0, which would never finish a batch, is the request's fault on any device:
/// `auto` reports it as bad input rather than training on the CPU path without it.
#[test]
fn auto_reports_a_gpu_option_of_zero_instead_of_training_on_the_cpu() {
    let Some(gpu) = common::gpu() else { return };
    let task = common::task("pursuit_1v1.toml", 8, 2, 100);
    let jobs = TrialJob::every_trial(&task);
    let options = GpuOptions {
        steps_per_dispatch: 0,
        ..GpuOptions::default()
    };
    let Err(error) = auto_on_one_thread(&gpu, &jobs, &options) else {
        panic!("auto trained with 0 steps per dispatch");
    };
    assert!(
        matches!(
            &error,
            Error::Gpu(e) if e.kind == GpuErrorKind::BadOption { option: "steps_per_dispatch" }
        ),
        "{error:?}"
    );
    assert_eq!(error.exit_code(), 2);
    assert_eq!(
        error.to_string(),
        "GPU option steps_per_dispatch must be at least 1"
    );
}
