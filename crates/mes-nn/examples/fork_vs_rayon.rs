//! Why `mes_nn::join` exists: one 256x256x256 product cut in two halves,
//! after a few microseconds of sequential work (as between the products of
//! a SAC update), run one after the other, under `rayon::join` from
//! outside rayon's pool, under `rayon::join` inside it, and under
//! `mes_nn::join`. Prints microseconds per round.
//!
//!     cargo run --release -p mes-nn --example fork_vs_rayon

use std::time::Instant;

use mes_nn::{Tensor, seeded_rng, set_threads, uniform};

const REPS: usize = 3000;

fn busy(v: &mut [f32]) {
    for x in v.iter_mut() {
        *x = (*x * 1.0001 + 0.5).max(0.0);
    }
}

/// Runs two halves somehow: one after the other, or on two threads.
type Join<'a> = &'a dyn Fn(&mut (dyn FnMut() + Send), &mut (dyn FnMut() + Send));

fn per_round(mut f: impl FnMut()) -> f64 {
    let t = Instant::now();
    for _ in 0..REPS {
        f();
    }
    t.elapsed().as_secs_f64() / REPS as f64 * 1e6
}

fn main() {
    let mut rng = seeded_rng(0);
    let a: Tensor = uniform(256, 256, -1.0, 1.0, &mut rng);
    let b: Tensor = uniform(256, 256, -1.0, 1.0, &mut rng);
    let top = Tensor::from_fn(128, 256, |r, c| a.get(r, c));
    let bottom = Tensor::from_fn(128, 256, |r, c| a.get(128 + r, c));
    let mut work = vec![0.5f32; 64 * 1024];
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().expect("a rayon pool");
    set_threads(1);
    for round in 0..3 {
        let whole = per_round(|| {
            busy(&mut work);
            std::hint::black_box(a.matmul(&b));
        });
        let mut halves = |join: Join<'_>| {
            per_round(|| {
                busy(&mut work);
                join(&mut || drop(std::hint::black_box(top.matmul(&b))), &mut || {
                    drop(std::hint::black_box(bottom.matmul(&b)))
                });
            })
        };
        let sequential = halves(&|x, y| {
            x();
            y();
        });
        let rayon_cold = halves(&|x, y| {
            rayon::join(x, y);
        });
        let rayon_installed = pool.install(|| {
            halves(&|x, y| {
                rayon::join(x, y);
            })
        });
        let fork = halves(&|x, y| {
            mes_nn::join(x, y);
        });
        println!(
            "round {round}: whole {whole:.1} us, halves one after the other {sequential:.1} us, \
             rayon::join {rayon_cold:.1} us, rayon::join in the pool {rayon_installed:.1} us, mes_nn::join {fork:.1} us"
        );
    }
}
