//! Fuzzes the parsers of mes-sim that read user files, with mutations of the
//! shipped files: the trot reference CSV (`Reference::from_csv` / `load`) and
//! the robot URDF (`QuadrupedModel::from_urdf_str` / `load`). No panic, no
//! hang, every failure an error naming the file; what is accepted must be
//! usable (finite frames; a robot a world can be built from and stepped).
//! `MES_FUZZ_CASES` sets the case count (see `mutate.rs`).

use super::mutate;

use std::path::{Path, PathBuf};

use mes_sim::{PhysicsConfig, QuadrupedModel, Reference, Scene, World};

fn asset(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/quadruped").join(name)
}

/// A scratch file for inputs that are not UTF-8, which go through `load`.
fn scratch(name: &str) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("mes-fuzz-sim-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    (dir.join(name), dir)
}

fn check_reference(r: &Reference) {
    assert!(r.period_s().is_finite() && r.period_s() > 0.0, "period {} accepted", r.period_s());
    assert!(r.frames().len() >= 2, "{} frames accepted", r.frames().len());
    assert!(r.frames().windows(2).all(|w| w[0].phase < w[1].phase), "phases out of order accepted");
    for p in [0.0, 0.37, 0.999] {
        let f = r.at(p);
        let values = f.q.iter().chain(&f.qdot).chain(f.foot_pos.iter().flatten()).chain(&f.base_vel);
        assert!(values.chain([&f.base_height]).all(|v| v.is_finite()), "non-finite frame at {p} accepted");
    }
}

#[test]
fn fuzz_reference_csv() {
    let real = std::fs::read(asset("trot_reference.csv")).unwrap();
    let (file, dir) = scratch("fuzz.csv");
    mutate::run(
        "reference-csv",
        mutate::cases(3000),
        "fuzz.csv",
        |rng| mutate::mutate_all(rng, &real),
        |bytes| {
            let r = match std::str::from_utf8(bytes) {
                Ok(text) => Reference::from_csv(text, "fuzz.csv"),
                Err(_) => {
                    std::fs::write(&file, bytes).unwrap();
                    Reference::load(&file)
                }
            };
            check_reference(&r.map_err(|e| e.to_string())?);
            Ok(())
        },
    );
    std::fs::remove_dir_all(dir).unwrap();
}

/// An accepted robot must build into a world that steps without panicking.
fn check_model(m: &QuadrupedModel) {
    assert!(m.total_mass().is_finite() && m.total_mass() > 0.0, "total mass {} accepted", m.total_mass());
    assert!(m.foot_radius().is_finite() && m.foot_radius() > 0.0, "foot radius {} accepted", m.foot_radius());
    for j in m.joints() {
        assert!(j.lower < j.upper && j.effort.is_finite() && j.effort > 0.0, "joint `{}` accepted: {j:?}", j.name);
        assert!(j.axis.is_finite() && j.origin.translation.is_finite(), "joint `{}` pose accepted: {j:?}", j.name);
    }
    for (com, mass, inertia) in m.link_inertials() {
        assert!(com.is_finite() && mass.is_finite() && inertia.is_finite(), "inertial {com:?} {mass} {inertia:?}");
    }
    let [lo, hi] = m.base_aabb();
    assert!(lo.is_finite() && hi.is_finite(), "base box {lo:?} {hi:?} accepted");
    let mut w = World::new(m, &PhysicsConfig::default(), &Scene::Flat, 1.0 / 400.0).expect("an accepted robot builds");
    for _ in 0..4 {
        w.step();
    }
}

#[test]
fn fuzz_urdf() {
    let real = std::fs::read(QuadrupedModel::default_path()).unwrap();
    let (file, dir) = scratch("fuzz.urdf");
    mutate::run(
        "urdf",
        mutate::cases(2000),
        "fuzz.urdf",
        |rng| mutate::mutate_all(rng, &real),
        |bytes| {
            let m = match std::str::from_utf8(bytes) {
                Ok(text) => QuadrupedModel::from_urdf_str(text, Path::new("fuzz.urdf")),
                Err(_) => {
                    std::fs::write(&file, bytes).unwrap();
                    QuadrupedModel::load(&file)
                }
            };
            check_model(&m.map_err(|e| e.to_string())?);
            Ok(())
        },
    );
    std::fs::remove_dir_all(dir).unwrap();
}
