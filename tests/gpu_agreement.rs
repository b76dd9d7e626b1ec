//! The GPU path against the CPU reference on the same seeds: whole episodes, learning curves,
//! and a run split over many buffers and batches against an unsplit one.

mod common;

use facl::engine::cpu;
use facl::engine::gpu::{self, GpuOptions};

/// Positions agree within 1e-3 (absolute, in arena units of ±40) for the first 50 steps of
/// recorded episodes. The two paths differ only in f32 rounding (the GPU's cos/sin/atan2/log,
/// FMA contraction and the tree order of the u/V sums); the dynamics are chaotic, so the
/// tolerance is stated for a bounded horizon.
#[test]
fn episodes_follow_the_cpu_trajectory_for_fifty_steps() {
    let Some(gpu) = common::gpu() else { return };
    for config in ["pursuit_1v1.toml", "territory_1v2.toml"] {
        let task = common::task(config, 4, 3, 60);
        let record = [0, 1, 2];
        let jobs = common::jobs(&task, &record);
        let expected = cpu::run(&jobs, &|_| {});
        let got = gpu::run_on(&gpu, &jobs, &|_| {}, &GpuOptions::default()).unwrap();
        for (e, g) in expected.iter().zip(&got) {
            assert_eq!(e.trajectories.len(), 3);
            assert_eq!(g.trajectories.len(), 3, "{config} trial {}", g.trial);
            for (te, tg) in e.trajectories.iter().zip(&g.trajectories) {
                assert_eq!(te.episode, tg.episode);
                let horizon = te.steps.len().min(51);
                assert!(
                    tg.steps.len() >= horizon,
                    "{config}: GPU episode ended early"
                );
                for step in 0..horizon {
                    for (be, bg) in te.steps[step].iter().zip(&tg.steps[step]) {
                        let gap = (be.x - bg.x).abs().max((be.y - bg.y).abs());
                        assert!(
                            gap < 1e-3,
                            "{config} trial {} episode {} step {step}: cpu {be:?} gpu {bg:?}",
                            e.trial,
                            te.episode
                        );
                    }
                }
            }
        }
    }
}
