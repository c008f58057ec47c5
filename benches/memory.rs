//! Memory per particle of the SPH hot loops at N = 10⁶ in 3-D (M4,
//! η = 1.2, periodic unit cube, a jittered lattice): the particle arrays,
//! the neighbour grid with its cache, and the peak of each pass's
//! temporaries. Exact byte counts from the containers' capacities, checked
//! against the process's resident set (VmRSS, and VmHWM reset through
//! /proc/self/clear_refs before each pass; Linux only, skipped elsewhere).
//!
//! Not a criterion bench: it prints a table once (`cargo bench --bench
//! memory`).

mod common;

use common::{lattice, particles, uniform, unit_box, K};
use hydrokit_grid::GridCache;
use hydrokit_kernel::Kernel;
use hydrokit_sph::*;
use nalgebra::Vector3;
use std::mem::size_of;

/// (VmRSS, VmHWM) in bytes, if the kernel tells.
fn rss() -> Option<(u64, u64)> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let field = |name: &str| -> Option<u64> {
        let line = s.lines().find(|l| l.starts_with(name))?;
        let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some(kb * 1024)
    };
    Some((field("VmRSS:")?, field("VmHWM:")?))
}

/// Resets VmHWM to the current VmRSS.
fn reset_peak() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

fn bytes_of(p: &Particles<3>) -> usize {
    let v = size_of::<Vector3<f64>>();
    let s = size_of::<f64>();
    v * (p.x.capacity() + p.v.capacity() + p.dvdt.capacity())
        + s * (p.m.capacity()
            + p.h.capacity()
            + p.rho.capacity()
            + p.thermal.capacity()
            + p.p.capacity()
            + p.c.capacity()
            + p.f.capacity()
            + p.dthermal_dt.capacity()
            + p.div_v.capacity()
            + p.curl_v.capacity()
            + p.v_sig.capacity())
}

fn main() {
    let side = 100;
    let n = side * side * side;
    let d = 1.0 / side as f64;
    let mut next = uniform(3);
    let x: Vec<Vector3<f64>> = lattice(side)
        .into_iter()
        .map(|x| {
            let j = Vector3::new(next(), next(), next()) - Vector3::repeat(0.5);
            let mut y = x + j * (0.2 * d);
            unit_box().wrap(&mut y);
            y
        })
        .collect();
    let b = unit_box();
    let eos = Eos::adiabatic(5.0 / 3.0).expect("eos");
    let config = common::config();
    let per = |bytes: f64| bytes / n as f64;

    let before = rss();
    let mut p = particles(x);
    let after_particles = rss();
    let particle_bytes = bytes_of(&p);
    // The pipeline's skin: 0.3 of the support at the largest h.
    let h_max = p.h.iter().copied().fold(0.0, f64::max);
    let mut cache = GridCache::new(0.3 * 2.0 * h_max).expect("cache");
    // One step's passes first: they converge h and touch every array (the
    // zeroed ones are not resident until written), so what the measured
    // passes add is their temporaries alone.
    compute_density_cached(&K, &b, &mut p, &config, &mut cache).expect("density");
    compute_forces_cached(&K, &b, &eos, &mut p, &(), &mut cache).expect("forces");
    cache.invalidate();

    let rss_density = rss().map(|(r, _)| r);
    reset_peak();
    compute_density_cached(&K, &b, &mut p, &config, &mut cache).expect("density");
    let peak_density = rss().map(|(_, hwm)| hwm);
    // The grid as the density pass built it (search radii 1.3 × support):
    // asking again with the same radii reuses it.
    let search: Vec<f64> =
        p.h.iter()
            .map(|&h| <common::Kernel3 as Kernel<3>>::SUPPORT * h * 1.3)
            .collect();
    let grid_bytes = cache.get(&b, &p.x, &search).expect("grid").bytes();
    // GridCache keeps the build's positions and radii for its skin test.
    let cache_bytes = n * (size_of::<Vector3<f64>>() + size_of::<f64>());

    let rss_forces = rss().map(|(r, _)| r);
    reset_peak();
    compute_forces_cached(&K, &b, &eos, &mut p, &(), &mut cache).expect("forces");
    let peak_forces = rss().map(|(_, hwm)| hwm);

    println!("memory per particle, 3-D, N = {n}, M4, eta = 1.2 (bytes/particle)");
    println!(
        "  particle arrays (15 fields, exact)        {:8.1}",
        per(particle_bytes as f64)
    );
    println!(
        "  neighbour grid (order, offsets, reaches)  {:8.1}",
        per(grid_bytes as f64)
    );
    println!(
        "  grid cache (build positions + radii)      {:8.1}",
        per(cache_bytes as f64)
    );
    println!(
        "  resident total                            {:8.1}",
        per((particle_bytes + grid_bytes + cache_bytes) as f64)
    );
    if let (Some(b0), Some(b1)) = (before, after_particles) {
        println!(
            "  VmRSS growth building the particles (the zeroed arrays not yet resident) {:8.1}",
            per(b1.0 as f64 - b0.0 as f64)
        );
    }
    if let (Some(r), Some(hwm)) = (rss_density, peak_density) {
        println!(
            "  density pass: peak over resident (VmHWM)  {:8.1}",
            per(hwm as f64 - r as f64)
        );
    }
    if let (Some(r), Some(hwm)) = (rss_forces, peak_forces) {
        println!(
            "  force pass: peak over resident (VmHWM)    {:8.1}",
            per(hwm as f64 - r as f64)
        );
    }
}
