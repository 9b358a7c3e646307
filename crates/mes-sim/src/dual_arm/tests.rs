//! The dual-arm cell's models, kinematics and physics (issue 13).

use std::path::PathBuf;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::prelude::nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::baseline::iso;
use super::*;

fn asset(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets/dual_arm").join(name)
}

fn models() -> (ArmModel, ArmModel) {
    (ArmModel::load(asset("panda_pregrasp.urdf")).unwrap(), ArmModel::load(asset("panda_grasp.urdf")).unwrap())
}

fn random_q(model: &ArmModel, rng: &mut ChaCha8Rng, around: [f64; ARM_JOINTS], spread: f64) -> [f64; ARM_JOINTS] {
    std::array::from_fn(|i| {
        let j = &model.joints()[i];
        (around[i] + rng.random_range(-spread..spread)).clamp(j.lower + 0.05, j.upper - 0.05)
    })
}

#[test]
fn both_arms_load_with_the_pandas_limits() {
    let (pre, grasp) = models();
    assert!(pre.fingers().is_none());
    let f = grasp.fingers().unwrap();
    assert_eq!((f[0].lower, f[0].upper, f[0].effort), (0.0, 0.04, 100.0));
    for m in [&pre, &grasp] {
        assert_eq!(m.joints().len(), 7);
        assert_eq!((m.joints()[3].lower, m.joints()[3].upper), (-3.0718, -0.0698));
        assert_eq!(m.joints()[4].effort, 12.0);
    }
    // A chain broken in the middle is refused by name.
    let text = std::fs::read_to_string(asset("panda_pregrasp.urdf")).unwrap();
    let broken = text.replace("<child link=\"pregrasp_link4\"/>", "<child link=\"pregrasp_link9\"/>");
    let err = ArmModel::from_urdf_str(&broken, std::path::Path::new("broken.urdf")).unwrap_err().to_string();
    assert!(err.contains("broken.urdf") && err.contains("pregrasp_link9"), "{err}");
}

#[test]
fn forward_kinematics_agree_with_rapiers_bodies() {
    let (pre, grasp) = models();
    let mut cell = Cell::new(&pre, &grasp, &CellConfig::default(), 1.0 / 400.0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..5 {
        for (side, m) in [(Side::Pregrasp, &pre), (Side::Grasp, &grasp)] {
            let q = random_q(m, &mut rng, m.ready(), 1.0);
            let mut all = q.to_vec();
            all.extend(m.fingers().map_or(vec![], |_| vec![0.02, 0.02]));
            cell.set_arm(side, &all);
            let mut read = vec![0.0; all.len()];
            cell.arm_state(side, &mut read, &mut vec![0.0; all.len()]);
            assert!(read.iter().zip(&all).all(|(a, b)| (a - b).abs() < 1e-4), "{read:?} vs {all:?}");
            let expected = iso(&cell.base_pose(side)) * m.link7(&q);
            let got = iso(&cell.flange_pose(side));
            let dp = (expected.translation.vector - got.translation.vector).norm();
            let dr = expected.rotation.angle_to(&got.rotation);
            assert!(dp < 1e-4 && dr < 1e-3, "{side:?}: {dp} m, {dr} rad");
        }
    }
}

#[test]
fn ik_reaches_reachable_poses_within_a_millimetre_and_a_degree_and_reports_unreachable_ones() {
    let (pre, grasp) = models();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let config = IkConfig::default();
    for m in [&pre, &grasp] {
        for _ in 0..30 {
            let target = m.forward(&random_q(m, &mut rng, m.ready(), 0.6));
            let r = m.inverse(&target, &m.ready(), &config);
            assert!(r.reached, "{r:?}");
            assert!(r.position_error < 1e-3 && r.rotation_error < 1f64.to_radians());
            let joints = m.joints();
            assert!(r.q.iter().zip(joints).all(|(q, j)| *q >= j.lower && *q <= j.upper));
        }
        let far = Isometry3::from_parts(Translation3::new(2.0, 0.0, 0.5), UnitQuaternion::identity());
        let r = m.inverse(&far, &m.ready(), &config);
        assert!(!r.reached && r.position_error > 0.8, "{r:?}");
    }
    // The Jacobian is the derivative of the tool point's position.
    let q = pre.ready();
    let jac = pre.jacobian(&q);
    for i in 0..ARM_JOINTS {
        let (mut a, mut b) = (q, q);
        a[i] += 1e-6;
        b[i] -= 1e-6;
        let d: Vector3<f64> = (pre.forward(&a).translation.vector - pre.forward(&b).translation.vector) / 2e-6;
        assert!((d - jac.fixed_view::<3, 1>(0, i)).norm() < 1e-5, "column {i}");
    }
}

/// The cell with both arms in the ready pose (fingers open), held by the
/// PD loop, and those ready targets.
fn held_cell() -> (ArmModel, ArmModel, Cell, ArmControl, Vec<f64>) {
    let (pre, grasp) = models();
    let (cell, control) = ready_cell(&pre, &grasp, &CellConfig::default()).unwrap();
    let targets: Vec<f64> = pre.ready().into_iter().chain(grasp.ready()).chain([0.04, 0.04]).collect();
    (pre, grasp, cell, control, targets)
}

#[test]
fn the_box_at_rest_for_ten_seconds_moves_less_than_a_millimetre() {
    let (_, _, mut cell, mut control, targets) = held_cell();
    // Let the contact settle for a moment, then measure.
    for _ in 0..5 {
        control.step(&mut cell, &targets).unwrap();
    }
    let start = cell.object_pose().translation;
    for _ in 0..250 {
        control.step(&mut cell, &targets).unwrap();
    }
    let moved = (cell.object_pose().translation - start).length();
    assert!(moved < 1e-3, "the box moved {moved} m");
    assert!(cell.object_pitch() < 1e-3 && !cell.exploded());
}

#[test]
fn the_pd_loop_holds_the_arms_and_tracks_an_ik_target() {
    let (pre, _, mut cell, mut control, mut targets) = held_cell();
    for _ in 0..25 {
        control.step(&mut cell, &targets).unwrap();
    }
    let (q, _) = control.observation();
    let err = q.iter().zip(&targets).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(err < 0.01, "holding the ready pose: {err} rad off");
    // Move the pregrasp arm's tool 10 cm forward and 5 cm down.
    let base = pre.forward(&pre.ready());
    let target = Isometry3::from_parts(
        Translation3::from(base.translation.vector + Vector3::new(0.1, 0.0, -0.05)),
        base.rotation,
    );
    let ik = pre.inverse(&target, &pre.ready(), &IkConfig::default());
    assert!(ik.reached);
    targets[..ARM_JOINTS].copy_from_slice(&ik.q);
    for _ in 0..50 {
        control.step(&mut cell, &targets).unwrap();
    }
    let mut q = [0.0; ARM_JOINTS];
    cell.arm_state(Side::Pregrasp, &mut q, &mut [0.0; ARM_JOINTS]);
    let reached = pre.forward(&q);
    let off = (reached.translation.vector - target.translation.vector).norm();
    assert!(off < 5e-3, "the tool stopped {off} m from the target");
    assert!(!cell.exploded());
}

/// The baseline's run on the nominal cell, with the box's position in the
/// hand's frame over the hold phase.
fn nominal_run(seconds: f64) -> (DualArmSummary, Vec<DualArmSample>, Vec<Vector3<f64>>) {
    let (pre, grasp) = models();
    let mut hold: Vec<Vector3<f64>> = Vec::new();
    let (summary, trace) =
        run_baseline(&pre, &grasp, &CellConfig::default(), BaselineConfig::default(), seconds, &mut |cell, s| {
            if s.phase == "hold" {
                let hand = iso(&cell.flange_pose(Side::Grasp));
                let object = iso(&cell.object_pose());
                hold.push((hand.inverse() * object).translation.vector);
            }
        })
        .unwrap();
    (summary, trace, hold)
}

#[test]
fn the_baseline_tilts_grasps_and_lifts_the_nominal_box() {
    let (summary, trace, hold) = nominal_run(16.0);
    assert!(
        summary.tilt_deg_max >= TILT_FLOOR_DEG && summary.grasped && summary.lifted_m >= LIFT_FLOOR_M,
        "{summary:?}"
    );
    assert!(summary.held_s >= HOLD_FLOOR_S && hold.len() as f64 / 25.0 > 4.0, "{summary:?}");
    assert!(trace.iter().any(|s| s.pusher_on), "the pusher touched the box");
    // The hand passes through the pusher's wrist on its way in (arm links
    // do not collide with each other in the simulation), so the run does
    // not count as a success.
    assert!(summary.arms_collided && !summary.success, "{summary:?}");
}

/// A shipped scene and baseline config (under `configs/dual_arm/`), validated.
fn shipped_pair(scene: &str, baseline: &str) -> (CellConfig, BaselineConfig) {
    let configs = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/dual_arm");
    let read = |f: &str| std::fs::read_to_string(configs.join(f)).unwrap();
    let cell: CellConfig = toml::from_str(&read(scene)).unwrap();
    let baseline: BaselineConfig = toml::from_str(&read(baseline)).unwrap();
    cell.validate().unwrap();
    baseline.validate().unwrap();
    (cell, baseline)
}

#[test]
fn taken_at_its_end_beside_the_pusher_the_box_is_lifted_with_no_arm_overlap() {
    // The shipped pair on the first ten randomised cells (training ranges;
    // `xtask play --seed S` draws the same): all succeed, no arm overlap.
    let (pre, grasp) = models();
    let (nominal, baseline) = shipped_pair("scenes/low_wall.toml", "baseline/near_end.toml");
    assert_eq!(baseline.grasp_at, GraspAt::NearEnd);
    for seed in 1..=10 {
        let cell = nominal.randomise(seed, &CellRanges::default());
        let (summary, _) = run_baseline(&pre, &grasp, &cell, baseline, 16.0, &mut |_, _| {}).unwrap();
        assert!(summary.success && !summary.arms_collided, "seed {seed}: {summary:?}");
    }
}

#[test]
fn the_test_scenes_are_lifted_by_their_shipped_baselines() {
    // Section 5.5's scenes on their nominal cells (`xtask play --seed 0`),
    // each with the baseline config shipped for it: each succeeds with no
    // arm overlap, and without `first_reach_s` the torus's pusher swings
    // through the waiting hand in seed 4 (the reason the field exists).
    let (pre, grasp) = models();
    for (scene, pair) in [
        ("scenes/torus_low_wall.toml", "baseline/torus.toml"),
        ("scenes/round_wall_low.toml", "baseline/near_end.toml"),
        ("scenes/grasp_base.toml", "baseline/grasp_base.toml"),
    ] {
        let (cell, baseline) = shipped_pair(scene, pair);
        let (summary, _) = run_baseline(&pre, &grasp, &cell, baseline, 16.0, &mut |_, _| {}).unwrap();
        assert!(summary.success && !summary.arms_collided, "{scene} with {pair}: {summary:?}");
    }
    let (torus, reaching) = shipped_pair("scenes/torus_low_wall.toml", "baseline/torus.toml");
    let jump = BaselineConfig { first_reach_s: 0.0, ..reaching };
    let cell = torus.randomise(4, &CellRanges::default());
    let (summary, _) = run_baseline(&pre, &grasp, &cell, jump, 16.0, &mut |_, _| {}).unwrap();
    assert!(summary.arms_collided, "{summary:?}");
}

#[test]
fn a_held_box_slips_less_than_a_centimetre_in_five_seconds() {
    // The box swings for about a second as it leaves the wall and the
    // pusher; the slip is measured over the 5 s after that.
    let (summary, _, hold) = nominal_run(17.5);
    assert!(summary.grasped && hold.len() >= 6 * 25, "held {} s", hold.len() as f64 / 25.0);
    let (from, to) = (hold[25], hold[6 * 25]);
    let slip = (to - from).norm();
    println!("slip over 5 s: {slip:.4} m; while settling: {:.4} m", (from - hold[0]).norm());
    assert!(slip < 0.01, "the box moved {slip} m in the hand over 5 s");
}

#[test]
fn randomised_cells_differ_by_seed_and_stay_in_range() {
    let ranges = CellRanges::default();
    let (a, b) = (CellConfig::randomised(1, &ranges), CellConfig::randomised(2, &ranges));
    assert_ne!(a, b);
    assert_eq!(a, CellConfig::randomised(1, &ranges));
    for c in [a, b] {
        c.validate().unwrap();
        assert!((ranges.box_mass[0]..=ranges.box_mass[1]).contains(&c.box_mass));
        assert!(c.box_x.abs() <= ranges.box_x && c.base_offset.iter().flatten().all(|v| v.abs() <= 0.01));
    }
    let bad = CellConfig { box_mass: f64::NAN, ..CellConfig::default() };
    let err = bad.validate().unwrap_err().to_string();
    assert!(err.contains("cell.box_mass") && err.contains("NaN"), "{err}");
}

#[test]
fn baseline_configs_come_from_toml_and_bad_values_name_their_field() {
    let c: BaselineConfig = toml::from_str("close_s = 2.0").unwrap();
    assert_eq!((c.close_s, c.push_depth), (2.0, BaselineConfig::default().push_depth));
    c.validate().unwrap();
    let bad: BaselineConfig = toml::from_str("push_depth = 0.5").unwrap();
    let err = bad.validate().unwrap_err().to_string();
    assert!(err.contains("baseline.push_depth") && err.contains("0.5"), "{err}");
    let bad: BaselineConfig = toml::from_str("first_reach_s = -1.0").unwrap();
    let err = bad.validate().unwrap_err().to_string();
    assert!(err.contains("baseline.first_reach_s") && err.contains("-1"), "{err}");
    assert!(toml::from_str::<BaselineConfig>("push_dept = 0.01").is_err());
}
