//! What the planner knows of a device it cannot measure: public figures of common GPUs, matched
//! by adapter name, and a middle-sized default for an unknown one. The resident invocations
//! (compute units × threads each keeps resident) set how many lanes a trial gets; the clock,
//! issue width, last-level cache and bandwidths give the cost model's bounds (`engine::cost`).

use crate::engine::cost::DeviceRates;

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
    /// Boost clock, GHz.
    pub clock_ghz: f64,
    /// Invocations' instructions one compute unit issues per clock (an NVIDIA SM's four
    /// schedulers issue one 32-thread warp instruction each: 128). A software adapter's is
    /// calibrated (`source` says how).
    pub issue_per_clock: f64,
    /// Instructions one word of a dynamically indexed array costs beyond its instruction: a
    /// GPU's local-memory load or store is one more; a SIMD adapter loads and stores each lane's
    /// word apart (calibrated, `source` says how).
    pub instructions_per_local_word: f64,
    /// The smallest subgroup its compute shaders run in, for a device with subgroup operations
    /// (NVIDIA's warps and Apple's SIMD-groups of 32, RDNA's wave32, lavapipe's 8-wide vectors);
    /// `None`: planned without them. An open adapter's own report takes its place.
    pub subgroup_size: Option<u32>,
    /// Bytes of the last-level cache the device's memory traffic goes through (L2; AMD's
    /// Infinity Cache, Apple's system-level cache).
    pub l2_bytes: u64,
    /// That cache's bandwidth, GB/s.
    pub l2_gb_s: f64,
    /// Host–device copy bandwidth of a drain, GB/s (PCIe; a software adapter's is a memcpy).
    pub host_link_gb_s: f64,
    /// Device memory, GiB (a software adapter's is the host's).
    pub memory_gib: u64,
    /// Where the figures come from.
    pub source: &'static str,
}

impl DeviceProfile {
    /// What the cost model needs of the device.
    pub fn rates(&self) -> DeviceRates {
        DeviceRates {
            instructions_per_s: f64::from(self.compute_units)
                * self.clock_ghz
                * 1e9
                * self.issue_per_clock,
            instructions_per_local_word: self.instructions_per_local_word,
            l2_bytes: self.l2_bytes,
            l2_bytes_per_s: self.l2_gb_s * 1e9,
            memory_bytes_per_s: self.bandwidth_gb_s * 1e9,
            host_link_bytes_per_s: self.host_link_gb_s * 1e9,
        }
    }

    /// Invocations the device keeps resident at once.
    pub fn resident_invocations(&self) -> usize {
        self.compute_units as usize * self.resident_per_unit as usize
    }

    fn matches(&self, adapter_name: &str) -> bool {
        let name = adapter_name.to_lowercase();
        self.matches.iter().any(|piece| name.contains(piece))
    }
}

/// lavapipe's instructions per clock per core on this project's 2-core VM with nothing else
/// running: `facl bench`'s instruction probe read 138–154 G instructions/s through Vulkan in
/// six runs on 2026-12-24 (`docs/performance.md`), 146 G over 2 cores × 2.6 GHz (a host loaded
/// by other work read 23–30 G). (`facl bench` and `facl plan` on a software adapter measure it
/// afresh; this is what `--profile lavapipe` and a run's `-v` plan with.)
const LAVAPIPE_ISSUE_PER_CLOCK: f64 = 28.0;
/// lavapipe's instructions per word of a dynamically indexed array (read and written lane by
/// lane): the spill probe's median of three runs on this VM (6.7, 8.0, 22.7).
const LAVAPIPE_INSTRUCTIONS_PER_LOCAL_WORD: f64 = 8.0;

/// The devices the planner knows (`docs/performance.md` lists them).
pub const PROFILES: &[DeviceProfile] = &[
    DeviceProfile {
        name: "h100-pcie",
        matches: &["h100 pcie"],
        compute_units: 114,
        resident_per_unit: 2048,
        bandwidth_gb_s: 2000.0,
        gflops: 51_200.0,
        clock_ghz: 1.755,
        issue_per_clock: 128.0,
        instructions_per_local_word: 1.0,
        subgroup_size: Some(32),
        l2_bytes: 50 << 20,
        l2_gb_s: 5_500.0,
        host_link_gb_s: 50.0,
        memory_gib: 80,
        source: "NVIDIA H100 PCIe: 114 SMs, 2,048 threads per SM (compute capability 9.0), HBM2e 2.0 TB/s, 51.2 TFLOP/s FP32; boost 1.755 GHz, 4 schedulers × 32 threads per SM, 50 MB L2 (NVIDIA H100 datasheet); L2 5.5 TB/s as Chips and Cheese measured it; PCIe Gen5 x16",
    },
    DeviceProfile {
        name: "h100",
        matches: &["h100"],
        compute_units: 132,
        resident_per_unit: 2048,
        bandwidth_gb_s: 3350.0,
        gflops: 66_900.0,
        clock_ghz: 1.98,
        issue_per_clock: 128.0,
        instructions_per_local_word: 1.0,
        subgroup_size: Some(32),
        l2_bytes: 50 << 20,
        l2_gb_s: 7_200.0,
        host_link_gb_s: 50.0,
        memory_gib: 80,
        source: "NVIDIA H100 SXM5: 132 SMs, 2,048 threads per SM (compute capability 9.0), HBM3 3.35 TB/s, 66.9 TFLOP/s FP32; boost 1.98 GHz, 4 schedulers × 32 threads per SM, 50 MB L2 (NVIDIA H100 datasheet); L2 7.2 TB/s estimated from the 5.5 TB/s Chips and Cheese measured on the H100 PCIe (114 SMs, 1.755 GHz), scaled by SMs × clock; PCIe Gen5 x16",
    },
    DeviceProfile {
        name: "a100",
        matches: &["a100"],
        compute_units: 108,
        resident_per_unit: 2048,
        bandwidth_gb_s: 2039.0,
        gflops: 19_500.0,
        clock_ghz: 1.41,
        issue_per_clock: 128.0,
        instructions_per_local_word: 1.0,
        subgroup_size: Some(32),
        l2_bytes: 40 << 20,
        l2_gb_s: 7_219.0,
        host_link_gb_s: 25.0,
        memory_gib: 80,
        source: "NVIDIA A100 80 GB SXM4: 108 SMs, 2,048 threads per SM (compute capability 8.0), HBM2e 2.04 TB/s, 19.5 TFLOP/s FP32; boost 1.41 GHz, 4 schedulers × 32 threads per SM, 40 MB L2 read at 5,120 B per clock (NVIDIA A100 whitepaper); PCIe Gen4 x16",
    },
    DeviceProfile {
        name: "l4",
        matches: &["nvidia l4"],
        compute_units: 58,
        resident_per_unit: 1536,
        bandwidth_gb_s: 300.0,
        gflops: 30_300.0,
        clock_ghz: 2.04,
        issue_per_clock: 128.0,
        instructions_per_local_word: 1.0,
        subgroup_size: Some(32),
        l2_bytes: 48 << 20,
        l2_gb_s: 1_800.0,
        host_link_gb_s: 25.0,
        memory_gib: 24,
        source: "NVIDIA L4: 58 SMs, 1,536 threads per SM (compute capability 8.9), GDDR6 300 GB/s, 30.3 TFLOP/s FP32; boost 2.04 GHz, 4 schedulers × 32 threads per SM, 48 MB L2 (NVIDIA L4 datasheet); L2 1.8 TB/s estimated as the RTX 4090's per SM and clock; PCIe Gen4 x16",
    },
    DeviceProfile {
        name: "rtx4090",
        matches: &["rtx 4090"],
        compute_units: 128,
        resident_per_unit: 1536,
        bandwidth_gb_s: 1008.0,
        gflops: 82_600.0,
        clock_ghz: 2.52,
        issue_per_clock: 128.0,
        instructions_per_local_word: 1.0,
        subgroup_size: Some(32),
        l2_bytes: 72 << 20,
        l2_gb_s: 5_000.0,
        host_link_gb_s: 25.0,
        memory_gib: 24,
        source: "NVIDIA GeForce RTX 4090: 128 SMs, 1,536 threads per SM (compute capability 8.9), GDDR6X 1.01 TB/s, 82.6 TFLOP/s FP32; boost 2.52 GHz, 4 schedulers × 32 threads per SM, 72 MB L2 (NVIDIA Ada whitepaper); L2 about 5 TB/s (microbenchmarks); PCIe Gen4 x16",
    },
    DeviceProfile {
        name: "apple-m2-max",
        matches: &["apple m"],
        compute_units: 38,
        resident_per_unit: 1024,
        bandwidth_gb_s: 400.0,
        gflops: 13_600.0,
        clock_ghz: 1.398,
        issue_per_clock: 128.0,
        instructions_per_local_word: 1.0,
        subgroup_size: Some(32),
        l2_bytes: 48 << 20,
        l2_gb_s: 400.0,
        host_link_gb_s: 400.0,
        memory_gib: 32,
        source: "Apple M2 Max: 38 GPU cores, 400 GB/s, 13.6 TFLOP/s FP32; Apple publishes no resident-thread count, 1,024 per core (its threadgroup limit) is an estimate; 1.398 GHz, 128 ALUs per core, a 48 MB system-level cache whose bandwidth Apple does not publish (taken as the memory's); unified memory, so a drain's copy runs at memory speed",
    },
    DeviceProfile {
        name: "rx7900xtx",
        matches: &["7900 xtx"],
        compute_units: 96,
        resident_per_unit: 1024,
        bandwidth_gb_s: 960.0,
        gflops: 61_400.0,
        clock_ghz: 2.5,
        issue_per_clock: 64.0,
        instructions_per_local_word: 1.0,
        subgroup_size: Some(32),
        l2_bytes: 96 << 20,
        l2_gb_s: 5_300.0,
        host_link_gb_s: 25.0,
        memory_gib: 24,
        source: "AMD Radeon RX 7900 XTX (RDNA 3): 96 CUs, each 2 SIMD32 × 16 wave slots = 1,024 wave32 threads, GDDR6 960 GB/s, 61.4 TFLOP/s FP32 (no dual issue); boost 2.5 GHz, 2 SIMD32 per CU issuing one wave32 instruction each per clock, 96 MB Infinity Cache at 5.3 TB/s peak (AMD RDNA 3 figures); PCIe Gen4 x16",
    },
    DeviceProfile {
        name: "lavapipe",
        matches: &["llvmpipe"],
        compute_units: 2,
        resident_per_unit: 8,
        bandwidth_gb_s: 1.7,
        gflops: 49.5,
        clock_ghz: 2.6,
        issue_per_clock: LAVAPIPE_ISSUE_PER_CLOCK,
        instructions_per_local_word: LAVAPIPE_INSTRUCTIONS_PER_LOCAL_WORD,
        subgroup_size: Some(8),
        l2_bytes: 32 << 20,
        l2_gb_s: 100.0,
        host_link_gb_s: 10.0,
        memory_gib: 24,
        source: "Mesa lavapipe on this project's 2-core VM: one 8-wide (256-bit) SIMD op per core; bandwidth (triad) and multiply-add rate as facl bench measured them on the Vulkan adapter (AMD EPYC, 2 threads); clock 2.6 GHz (/proc/cpuinfo), a 32 MiB last-level cache; the issue width and a spilled word's cost are calibrated by facl bench's instruction probes (shaders/bench/issue.wgsl, counted as the kernel is) on this VM: 146 G instructions/s on both cores with nothing else running, 8 instructions per spilled word; L2 and memcpy bandwidth are estimates",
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
    clock_ghz: 1.725,
    issue_per_clock: 128.0,
    instructions_per_local_word: 1.0,
    subgroup_size: None,
    l2_bytes: 4 << 20,
    l2_gb_s: 2_000.0,
    host_link_gb_s: 25.0,
    memory_gib: 8,
    source: "a mid-range default (NVIDIA RTX 3070: 46 SMs × 1,536 threads, 448 GB/s, 20.3 TFLOP/s FP32); boost 1.725 GHz, 4 schedulers × 32 threads per SM, 4 MB L2 at an estimated 2 TB/s, PCIe Gen4 x16",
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
    /// What the cost model prices with: the profile's rates, or, on a software adapter, with
    /// the instruction rate and bandwidth `facl bench`'s probes measured (`GpuMachine::applied`).
    pub rates: DeviceRates,
    /// The dispatches of one round of a wave (a dispatch per batch, each its own buffers) run
    /// side by side: on Vulkan and Direct3D 12, whose barriers wgpu places per buffer, not on
    /// Metal, whose compute encoder wgpu 30 opens serial, nor on a software adapter (waves of
    /// one batch).
    pub dispatches_overlap: bool,
    /// The smallest subgroup of the device, if it has subgroup operations (wgpu's `SUBGROUP`):
    /// the rule lanes then sum by shuffles within it.
    pub subgroup_size: Option<usize>,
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
            rates: self.rates(),
            // Apple's GPUs run wgpu's Metal backend.
            dispatches_overlap: !software && !self.name.starts_with("apple-"),
            subgroup_size: self.subgroup_size.map(|size| size as usize),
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
        assert_eq!(for_adapter("NVIDIA H100 PCIe").name, "h100-pcie");
        assert_eq!(named("h100"), Some(&PROFILES[1]));
        assert_eq!(named("nope"), None);
    }
}
