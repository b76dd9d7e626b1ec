//! What the planner knows of a device it cannot measure: public figures of common GPUs, matched
//! by adapter name, and a middle-sized default for an unknown one. The resident invocations
//! (compute units × threads each keeps resident) set how many lanes a trial gets; the bandwidth
//! is reported beside a plan.

/// One kind of device.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct DeviceProfile {
    /// The name `facl plan --profile` takes.
    pub name: &'static str,
    /// Lower-case pieces of an adapter name that identify the device.
    #[serde(skip)]
    matches: &'static [&'static str],
    /// SMs (NVIDIA), CUs (AMD), GPU cores (Apple), CPU cores (a software adapter).
    pub compute_units: u32,
    /// Invocations one compute unit keeps resident at once.
    pub resident_per_unit: u32,
    /// Memory bandwidth, GB/s.
    pub bandwidth_gb_s: f64,
    /// FP32 arithmetic rate, GFLOP/s (a fused multiply-add counts two).
    pub gflops: f64,
    /// Device memory, GiB (a software adapter's is the host's).
    pub memory_gib: u64,
    /// Where the figures come from.
    pub source: &'static str,
}

impl DeviceProfile {
    /// Invocations the device keeps resident at once.
    pub fn resident_invocations(&self) -> usize {
        self.compute_units as usize * self.resident_per_unit as usize
    }

    fn matches(&self, adapter_name: &str) -> bool {
        let name = adapter_name.to_lowercase();
        self.matches.iter().any(|piece| name.contains(piece))
    }
}

/// The devices the planner knows (`docs/performance.md` lists them).
pub const PROFILES: &[DeviceProfile] = &[
    DeviceProfile {
        name: "h100",
        matches: &["h100"],
        compute_units: 132,
        resident_per_unit: 2048,
        bandwidth_gb_s: 3350.0,
        gflops: 66_900.0,
        memory_gib: 80,
        source: "NVIDIA H100 SXM5: 132 SMs, 2,048 threads per SM (compute capability 9.0), HBM3 3.35 TB/s, 66.9 TFLOP/s FP32",
    },
    DeviceProfile {
        name: "a100",
        matches: &["a100"],
        compute_units: 108,
        resident_per_unit: 2048,
        bandwidth_gb_s: 2039.0,
        gflops: 19_500.0,
        memory_gib: 80,
        source: "NVIDIA A100 80 GB SXM4: 108 SMs, 2,048 threads per SM (compute capability 8.0), HBM2e 2.04 TB/s, 19.5 TFLOP/s FP32",
    },
    DeviceProfile {
        name: "l4",
        matches: &["nvidia l4"],
        compute_units: 58,
        resident_per_unit: 1536,
        bandwidth_gb_s: 300.0,
        gflops: 30_300.0,
        memory_gib: 24,
        source: "NVIDIA L4: 58 SMs, 1,536 threads per SM (compute capability 8.9), GDDR6 300 GB/s, 30.3 TFLOP/s FP32",
    },
    DeviceProfile {
        name: "rtx4090",
        matches: &["rtx 4090"],
        compute_units: 128,
        resident_per_unit: 1536,
        bandwidth_gb_s: 1008.0,
        gflops: 82_600.0,
        memory_gib: 24,
        source: "NVIDIA GeForce RTX 4090: 128 SMs, 1,536 threads per SM (compute capability 8.9), GDDR6X 1.01 TB/s, 82.6 TFLOP/s FP32",
    },
    DeviceProfile {
        name: "apple-m2-max",
        matches: &["apple m"],
        compute_units: 38,
        resident_per_unit: 1024,
        bandwidth_gb_s: 400.0,
        gflops: 13_600.0,
        memory_gib: 32,
        source: "Apple M2 Max: 38 GPU cores, 400 GB/s, 13.6 TFLOP/s FP32; Apple publishes no resident-thread count, 1,024 per core (its threadgroup limit) is an estimate",
    },
    DeviceProfile {
        name: "rx7900xtx",
        matches: &["7900 xtx"],
        compute_units: 96,
        resident_per_unit: 1024,
        bandwidth_gb_s: 960.0,
        gflops: 61_400.0,
        memory_gib: 24,
        source: "AMD Radeon RX 7900 XTX (RDNA 3): 96 CUs, each 2 SIMD32 × 16 wave slots = 1,024 wave32 threads, GDDR6 960 GB/s, 61.4 TFLOP/s FP32 (no dual issue)",
    },
    DeviceProfile {
        name: "lavapipe",
        matches: &["llvmpipe"],
        compute_units: 2,
        resident_per_unit: 8,
        bandwidth_gb_s: 1.7,
        gflops: 49.5,
        memory_gib: 24,
        source: "Mesa lavapipe on this project's 2-core VM: one 8-wide (256-bit) SIMD op per core; bandwidth (triad) and multiply-add rate as facl bench measured them on the Vulkan adapter (AMD EPYC, 2 threads)",
    },
];

/// An unknown discrete GPU: a mid-range part (an RTX 3070's 46 SMs × 1,536 threads), so that a
/// plan neither starves a large device nor queues most lanes on a small one.
pub const UNKNOWN_GPU: DeviceProfile = DeviceProfile {
    name: "unknown-gpu",
    matches: &[],
    compute_units: 46,
    resident_per_unit: 1536,
    bandwidth_gb_s: 448.0,
    gflops: 20_300.0,
    memory_gib: 8,
    source: "a mid-range default (NVIDIA RTX 3070: 46 SMs × 1,536 threads, 448 GB/s, 20.3 TFLOP/s FP32)",
};

/// What planning needs of a device: its limits, whether it is a software adapter, and its
/// profile; from an open adapter (`Gpu::model`) or from a profile alone (`facl plan --profile`).
#[derive(Clone, Debug)]
pub struct DeviceModel {
    /// The adapter's name as wgpu reports it, or the profile's name for a device planned without
    /// opening it (`facl plan --profile`).
    pub name: String,
    /// The limits batches and workgroups are sized by: the open adapter's, or those
    /// `DeviceProfile::model` assumes for the profile.
    pub limits: wgpu::Limits,
    /// A CPU-type (software) adapter: one invocation per trial, and llvmpipe's loop limit.
    pub software: bool,
    /// The device's profile (compute units, resident invocations, bandwidth, arithmetic rate),
    /// matched by adapter name; `UNKNOWN_GPU` for a device not in the table.
    pub profile: &'static DeviceProfile,
}

impl DeviceModel {
    /// The resident invocations to fill, on a GPU.
    pub fn resident(&self) -> Option<usize> {
        (!self.software).then(|| self.profile.resident_invocations())
    }
}

impl DeviceProfile {
    /// The device as wgpu 30's Vulkan backend presents it, without opening it: lavapipe's limits
    /// as measured here (128 MiB per storage binding), a GPU's as its drivers report them (2 GiB
    /// per storage binding, workgroups of 1,024 invocations and 32 KiB of shared memory).
    pub fn model(&'static self) -> DeviceModel {
        let software = self.name == "lavapipe";
        let limits = wgpu::Limits {
            max_storage_buffer_binding_size: if software { 128 << 20 } else { (1 << 31) - 4 },
            max_buffer_size: if software {
                2 << 30
            } else {
                self.memory_gib << 30
            },
            max_compute_invocations_per_workgroup: 1024,
            max_compute_workgroup_size_x: 1024,
            max_compute_workgroup_storage_size: 32 << 10,
            max_compute_workgroups_per_dimension: 65_535,
            ..wgpu::Limits::default()
        };
        DeviceModel {
            name: self.name.to_string(),
            limits,
            software,
            profile: self,
        }
    }
}

/// The profile of the adapter named `adapter_name`, or `UNKNOWN_GPU`.
pub fn for_adapter(adapter_name: &str) -> &'static DeviceProfile {
    PROFILES
        .iter()
        .find(|p| p.matches(adapter_name))
        .unwrap_or(&UNKNOWN_GPU)
}

/// The profile called `name` (`facl plan --profile`).
pub fn named(name: &str) -> Option<&'static DeviceProfile> {
    PROFILES
        .iter()
        .chain([&UNKNOWN_GPU])
        .find(|p| p.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adapters_are_matched_by_name() {
        assert_eq!(for_adapter("NVIDIA H100 80GB HBM3").name, "h100");
        assert_eq!(for_adapter("NVIDIA A100-SXM4-80GB").name, "a100");
        assert_eq!(for_adapter("NVIDIA L4").name, "l4");
        assert_eq!(for_adapter("NVIDIA GeForce RTX 4090").name, "rtx4090");
        assert_eq!(for_adapter("Apple M2 Max").name, "apple-m2-max");
        assert_eq!(for_adapter("AMD Radeon RX 7900 XTX").name, "rx7900xtx");
        assert_eq!(
            for_adapter("llvmpipe (LLVM 15.0.6, 256 bits)").name,
            "lavapipe"
        );
        assert_eq!(for_adapter("Some Future GPU").name, "unknown-gpu");
        assert_eq!(named("h100"), Some(&PROFILES[0]));
        assert_eq!(named("nope"), None);
    }
}
