//! Every task file of `configs/` composes into a valid kernel and trains end to end on the GPU
//! path (a new game's task file is picked up by reading the folder).

mod common;

use facl_core::engine::gpu;
use facl_core::games::Outcome;

/// naga parses and validates each composed kernel (every variant the engine can compile, for
/// every task file of `configs/`), so a broken shader fails here with the WGSL error and its
/// location rather than at a user's first run. `tests/tint.rs` holds the same kernels to Tint.
#[test]
fn every_composed_kernel_is_valid_wgsl() {
    let kernels = common::composed_kernels();
    for (name, source) in &kernels {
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
    let error = gpu.check().unwrap_err().to_string();
    assert!(error.starts_with("GPU error: "), "{error}");
}
