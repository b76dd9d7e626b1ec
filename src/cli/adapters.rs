//! `facl adapters [--json]`: what wgpu sees, each adapter's limits, and what the engine would pick.

use std::fmt::Write;

use clap::Args;

use super::{json_error, print};
use crate::engine::gpu;
use crate::error::Result;

#[derive(Args, Debug)]
pub struct AdaptersArgs {
    /// Print the list as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The names wgpu 30 accepts in `WGPU_BACKEND` (`Backends::from_comma_list`, case-insensitive,
/// comma-separated); it skips any other name with only a log line, so a misspelt one looks like
/// a machine without adapters.
const WGPU_BACKEND_NAMES: [&str; 11] = [
    "vulkan", "vk", "dx12", "d3d12", "metal", "mtl", "opengl", "gles", "gl", "webgpu", "noop",
];

/// The entries of a `WGPU_BACKEND` value that wgpu does not recognise.
fn unknown_backends(value: &str) -> Vec<String> {
    value
        .to_lowercase()
        .split(',')
        .map(|name| name.trim().to_string())
        .filter(|name| !WGPU_BACKEND_NAMES.contains(&name.as_str()))
        .collect()
}

pub fn main(args: AdaptersArgs) -> Result<()> {
    if let Ok(value) = std::env::var("WGPU_BACKEND") {
        let unknown = unknown_backends(&value);
        if !unknown.is_empty() {
            eprintln!(
                "warning: WGPU_BACKEND={value}: wgpu ignores {}; it knows (comma-separated, any case): {}",
                unknown
                    .iter()
                    .map(|n| format!("`{n}`"))
                    .collect::<Vec<_>>()
                    .join(", "),
                WGPU_BACKEND_NAMES.join(", ")
            );
        }
    }
    let adapters = gpu::list_adapters();
    if args.json {
        print(&(serde_json::to_string_pretty(&adapters).map_err(json_error)? + "\n"));
        return Ok(());
    }
    let mut out = String::new();
    if adapters.is_empty() {
        out.push_str("wgpu sees no adapter: `--backend gpu` fails and `--backend auto` trains on the CPU path.\n");
    }
    for a in &adapters {
        let mark = if a.selected { "→" } else { " " };
        let _ = writeln!(
            out,
            "{mark} {} ({}, {}, driver {} {})",
            a.name, a.backend, a.device_type, a.driver, a.driver_info
        );
        let l = &a.limits;
        let _ = writeln!(
            out,
            "    max storage binding {} MiB, max buffer {} MiB, {} storage buffers per stage, {} invocations per workgroup, {} KiB workgroup memory",
            l.max_storage_buffer_binding_size >> 20,
            l.max_buffer_size >> 20,
            l.max_storage_buffers_per_shader_stage,
            l.max_compute_invocations_per_workgroup,
            l.max_compute_workgroup_storage_size >> 10
        );
        match a.subgroup_sizes {
            Some([min, max]) => {
                let _ = writeln!(out, "    subgroups of {min} to {max} invocations");
            }
            None => out.push_str("    no subgroup operations\n"),
        }
        if let Some(why) = &a.unusable {
            let _ = writeln!(out, "    unusable: {why}");
        }
    }
    if let Some(a) = adapters.iter().find(|a| a.selected) {
        let auto = if a.is_software() {
            "the CPU path (the adapter is a software one)"
        } else {
            "this adapter"
        };
        let _ = writeln!(
            out,
            "\n`--backend gpu` uses {}; `--backend auto` uses {auto}.",
            a.name
        );
    }
    print(&out);
    Ok(())
}
