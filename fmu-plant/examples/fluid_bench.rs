//! Cost per call of the fluid-property functions on the plant's hot path.
//! `cargo run --release -p fmu-plant --example fluid_bench`

use std::hint::black_box;
use std::time::Instant;

use fmu_plant::fluid::{self, secondary};

const N: usize = 2_000_000;

fn bench(name: &str, mut f: impl FnMut(usize) -> f64) {
    let mut acc = 0.0;
    for i in 0..N / 20 {
        acc += f(i); // warm-up
    }
    let t0 = Instant::now();
    for i in 0..N {
        acc += f(i);
    }
    let ns = t0.elapsed().as_secs_f64() * 1e9 / N as f64;
    black_box(acc);
    println!("{name:<26} {ns:8.1} ns/call");
}

fn main() {
    let t0 = Instant::now();
    fluid::preload();
    println!(
        "table load (parse + slopes): {:.1} ms",
        t0.elapsed().as_secs_f64() * 1e3
    );
    // Cold: pressures and enthalpies jumping over the whole operating region, so most calls miss
    // the cache (the table is ~1 MB in memory); a pessimistic figure.
    let ps: Vec<f64> = (0..1024)
        .map(|i| 1.0e5 + 23.0e5 * ((i * 37 % 1024) as f64 / 1024.0))
        .collect();
    let sats: Vec<_> = ps.iter().map(|&p| fluid::saturation(p).unwrap()).collect();
    let k = |i: usize| i & 1023;
    let frac = |i: usize| ((i * 61) % 97) as f64 / 97.0;
    // The loop, input selection and accumulation alone, to subtract from the figures below.
    bench("baseline (loop only)", |i| black_box(ps[k(i)]) * frac(i));
    bench("f64::ln (reference)", |i| black_box(ps[k(i)]).ln());
    bench("f64::exp (reference)", |i| (black_box(frac(i))).exp());
    bench("cold: saturation", |i| {
        fluid::saturation(black_box(ps[k(i)])).unwrap().t
    });
    bench("cold: vapour", |i| {
        let s = &sats[k(i)];
        fluid::vapour(black_box(s.p), s.h_g + 60e3 * frac(i))
            .unwrap()
            .rho
    });
    bench("cold: liquid", |i| {
        let s = &sats[k(i)];
        fluid::liquid(black_box(s.p), s.h_f - 15e3 * frac(i))
            .unwrap()
            .rho
    });
    bench("cold: h_from_p_s_vapour", |i| {
        let s = &sats[k(i)];
        fluid::h_from_p_s_vapour(black_box(s.p), s.s_g + 100.0 * frac(i)).unwrap()
    });
    bench("cold: h_vapour_from_p_t", |i| {
        let s = &sats[k(i)];
        fluid::h_vapour_from_p_t(black_box(s.p), s.t + 40.0 * frac(i)).unwrap()
    });
    // Plant-like access: the state moves little between calls, so the same cells stay in cache.
    let s15 = fluid::saturation(1.5e5).unwrap();
    let s158 = fluid::saturation(15.8e5).unwrap();
    bench("hot: saturation", |i| {
        fluid::saturation(black_box(1.5e5 * (1.0 + 0.01 * frac(i))))
            .unwrap()
            .t
    });
    bench("hot: vapour", |i| {
        fluid::vapour(
            black_box(1.5e5 * (1.0 + 0.01 * frac(i))),
            s15.h_g + 20e3 + 5e3 * frac(i),
        )
        .unwrap()
        .rho
    });
    bench("hot: liquid", |i| {
        fluid::liquid(
            black_box(15.8e5 * (1.0 + 0.01 * frac(i))),
            s158.h_f - 5e3 * frac(i),
        )
        .unwrap()
        .rho
    });
    bench("hot: h_from_p_s_vapour", |i| {
        fluid::h_from_p_s_vapour(
            black_box(15.8e5 * (1.0 + 0.01 * frac(i))),
            s15.s_g + 50.0 * frac(i),
        )
        .unwrap()
    });
    bench("glycol (all props)", |i| {
        secondary::glycol(black_box(233.15 + 30.0 * frac(i)))
            .unwrap()
            .cp
    });
    bench("air_cp", |i| {
        secondary::air_cp(black_box(283.15 + 40.0 * frac(i)))
    });
}
