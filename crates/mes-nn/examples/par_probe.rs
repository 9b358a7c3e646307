use faer::{Accum, Mat, Par};
use std::num::NonZeroUsize;
use std::time::Instant;

fn time(f: &mut dyn FnMut()) -> f64 {
    for _ in 0..50 {
        f();
    }
    let mut best = f64::MAX;
    let mut samples = vec![];
    for _ in 0..15 {
        let t = Instant::now();
        for _ in 0..100 {
            f();
        }
        let dt = t.elapsed().as_secs_f64() / 100.0;
        samples.push(dt);
        best = best.min(dt);
    }
    samples.sort_by(|a, b| a.partial_cmp(b).unwrap());
    samples[samples.len() / 2] * 1e6
}

fn main() {
    for &(m, k, n) in
        &[(256, 256, 256), (256, 60, 256), (60, 256, 256), (256, 256, 60), (512, 256, 256), (1024, 256, 256)]
    {
        let a = Mat::<f32>::from_fn(m, k, |i, j| ((i * 7 + j) % 13) as f32 * 0.1);
        let b = Mat::<f32>::from_fn(k, n, |i, j| ((i * 3 + j) % 11) as f32 * 0.1);
        let mut c = Mat::<f32>::zeros(m, n);
        let mut res = vec![];
        for par in [Par::Seq, Par::Rayon(NonZeroUsize::new(2).unwrap())] {
            let us = time(&mut || {
                faer::linalg::matmul::matmul(c.as_mut(), Accum::Replace, a.as_ref(), b.as_ref(), 1.0, par)
            });
            let gf = 2.0 * (m * n * k) as f64 / us / 1e3;
            res.push(format!("{us:8.1} us ({gf:5.0} GF/s)"));
        }
        let seq = {
            let mut c2 = Mat::<f32>::zeros(m, n);
            faer::linalg::matmul::matmul(c2.as_mut(), Accum::Replace, a.as_ref(), b.as_ref(), 1.0, Par::Seq);
            c2
        };
        faer::linalg::matmul::matmul(
            c.as_mut(),
            Accum::Replace,
            a.as_ref(),
            b.as_ref(),
            1.0,
            Par::Rayon(NonZeroUsize::new(2).unwrap()),
        );
        println!("{m}x{k}x{n}: seq {} | rayon2 {} | identical {}", res[0], res[1], seq == c);
    }
    // Two independent 256^3 products with rayon::join vs sequentially.
    let a = Mat::<f32>::from_fn(256, 256, |i, j| ((i * 7 + j) % 13) as f32 * 0.1);
    let (mut c1, mut c2) = (Mat::<f32>::zeros(256, 256), Mat::<f32>::zeros(256, 256));
    let s = time(&mut || {
        faer::linalg::matmul::matmul(c1.as_mut(), Accum::Replace, a.as_ref(), a.as_ref(), 1.0, Par::Seq);
        faer::linalg::matmul::matmul(c2.as_mut(), Accum::Replace, a.as_ref(), a.as_ref(), 1.0, Par::Seq);
    });
    let j = time(&mut || {
        rayon::join(
            || faer::linalg::matmul::matmul(c1.as_mut(), Accum::Replace, a.as_ref(), a.as_ref(), 1.0, Par::Seq),
            || faer::linalg::matmul::matmul(c2.as_mut(), Accum::Replace, a.as_ref(), a.as_ref(), 1.0, Par::Seq),
        );
    });
    let e = time(&mut || {
        rayon::join(|| 1, || 2);
    });
    println!("two 256^3: seq {s:.1} us, join {j:.1} us; empty join {e:.2} us");
}
