//! The replay page in a real browser (issue 17): headless Chromium opens the
//! page of a 20 s baseline trot at two times; the robot is drawn, it moved,
//! and the page logged nothing. `.ci/run` installs Chromium and sets
//! `MES_REQUIRE_BROWSER=1`; elsewhere the test says it skipped.

use std::path::{Path, PathBuf};
use std::process::Command;

use clap::Parser;

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    play: crate::play::PlayArgs,
}

fn play(args: &[&str]) {
    let cli = Cli::try_parse_from(std::iter::once("play").chain(args.iter().copied())).unwrap();
    crate::play::run(&cli.play).unwrap();
}

fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("MES_CHROMIUM") {
        return Some(p.into());
    }
    ["/usr/bin/chromium", "/usr/bin/chromium-browser"].iter().map(PathBuf::from).find(|p| p.is_file())
}

/// Runs headless Chromium on `url` with `extra` flags; returns its stdout
/// and the console lines it logged.
fn browse(browser: &Path, profile: &Path, url: &str, extra: &[&str]) -> (String, Vec<String>) {
    let out = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--enable-logging=stderr",
            "--v=0",
            "--window-size=1000,900",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(extra)
        .arg(url)
        .output()
        .expect("starting chromium");
    assert!(out.status.success(), "chromium failed: {}", String::from_utf8_lossy(&out.stderr));
    let console = String::from_utf8_lossy(&out.stderr)
        .lines()
        .filter(|l| l.contains(":CONSOLE"))
        // SwiftShader's note that reading the frame back for the screenshot stalls.
        .filter(|l| !l.contains("GL Driver Message (OpenGL, Performance"))
        .map(str::to_owned)
        .collect();
    (String::from_utf8_lossy(&out.stdout).into_owned(), console)
}

/// The screenshot's 3D view (above the controls) as RGB rows.
fn view_pixels(path: &Path) -> (usize, usize, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let (w, h) = (info.width as usize, info.height as usize * 55 / 100);
    let px = (0..w * h).map(|i| [buf[i * channels], buf[i * channels + 1], buf[i * channels + 2]]).collect();
    (w, h, px)
}

/// The links' orange under any shading: red over green over blue.
fn is_robot([r, g, b]: [u8; 3]) -> bool {
    r > 100 && (r as i32) > g as i32 + 40 && (g as i32) > b as i32 + 20
}

#[test]
fn the_replay_page_draws_the_robot_moving_in_headless_chromium() {
    let dir = std::env::temp_dir().join(format!("mes-replay-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let page = dir.join("trot.html");
    play(&["--controller", "baseline-trot", "--seconds", "20", "--html", page.to_str().unwrap()]);
    let size = std::fs::metadata(&page).unwrap().len();
    assert!(size < 5 << 20, "the 20 s page is {size} bytes");

    let Some(browser) = chromium() else {
        assert!(std::env::var_os("MES_REQUIRE_BROWSER").is_none(), "MES_REQUIRE_BROWSER is set but no chromium found");
        eprintln!("skipped: no chromium (apt-get install chromium, or set MES_CHROMIUM)");
        return;
    };
    let url = |t: f64| format!("file://{}#t={t}&paused=1&follow=0", page.display());
    // The script ran to the end and honoured the time in the address.
    let (dom, console) = browse(&browser, &dir.join("profile-dom"), &url(2.0), &["--dump-dom"]);
    assert!(console.is_empty(), "console output: {console:#?}");
    assert!(dom.contains("data-frame=\"50\""), "the page did not draw frame 50 at t = 2 s");
    let mut centroids = Vec::new();
    let mut masks = Vec::new();
    for (i, t) in [2.0, 4.0].into_iter().enumerate() {
        let shot = dir.join(format!("t{i}.png"));
        let (_, console) = browse(
            &browser,
            &dir.join(format!("profile-{i}")),
            &url(t),
            &["--virtual-time-budget=2000", &format!("--screenshot={}", shot.display())],
        );
        assert!(console.is_empty(), "console output at t = {t}: {console:#?}");
        let (w, _, px) = view_pixels(&shot);
        let robot: Vec<usize> = (0..px.len()).filter(|&i| is_robot(px[i])).collect();
        assert!(robot.len() > 800, "at t = {t} s only {} robot-coloured pixels", robot.len());
        let cx = robot.iter().map(|&i| (i % w) as f64).sum::<f64>() / robot.len() as f64;
        let cy = robot.iter().map(|&i| (i / w) as f64).sum::<f64>() / robot.len() as f64;
        centroids.push((cx, cy));
        masks.push(px.iter().map(|&p| is_robot(p)).collect::<Vec<bool>>());
    }
    // The camera stays put (follow=0) and the robot trots ~0.9 m in 2 s.
    let ((x0, y0), (x1, y1)) = (centroids[0], centroids[1]);
    let moved = (x1 - x0).hypot(y1 - y0);
    assert!(moved > 40.0, "the robot's image moved {moved:.0} px between t = 2 s and 4 s");
    let changed = masks[0].iter().zip(&masks[1]).filter(|(a, b)| a != b).count();
    assert!(changed > 2000, "only {changed} pixels changed between the frames");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_mes_policy_page_plots_every_experts_gate_weight() {
    let dir = std::env::temp_dir().join(format!("mes-replay-mes-{}", std::process::id()));
    let root = mes_pipeline::workspace_root();
    let policy = root.join("assets/policies/robust_mela");
    let out = dir.join("out");
    play(&["--checkpoint", policy.to_str().unwrap(), "--seconds", "4", "--out", out.to_str().unwrap()]);
    let text = std::fs::read_to_string(out.join("recording.json")).unwrap();
    let rec = mes_sim::Recording::from_json(&text, "recording.json").unwrap();
    assert_eq!(rec.times.len(), 101);
    let gate: Vec<&mes_sim::SeriesRecord> = rec.series.iter().filter(|s| s.group == "gate").collect();
    let names: Vec<&str> = gate.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names, ["gait_recovery", "trot"]);
    // Weights of a softmax: each frame's sum is one (to the file's rounding).
    for k in 0..rec.times.len() {
        let sum: f64 = gate.iter().map(|s| s.values[k]).sum();
        assert!((sum - 1.0).abs() < 1e-3, "frame {k}: {sum}");
    }
    assert!(rec.series.iter().any(|s| s.group == "reward"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_shipped_grasp_expert_plays_and_grasps() {
    // assets/experts/grasp_standoff through `play --checkpoint` on held-out
    // cell 101: its files are there, and the episode runs its full 6 s and
    // ends with both fingers on the box (its success rate over cells
    // 101-160 is the grasp suite's, `evaluate/grasp.rs`).
    let dir = std::env::temp_dir().join(format!("mes-grasp-expert-{}", std::process::id()));
    let expert = mes_pipeline::workspace_root().join("assets/experts/grasp_standoff");
    for file in ["README.md", "observation.json", "config.toml", "actor.safetensors", "state.json"] {
        assert!(expert.join(file).exists(), "no {file}");
    }
    let ck = expert.to_str().unwrap();
    play(&[
        "--robot",
        "dual-arm",
        "--checkpoint",
        ck,
        "--seconds",
        "6",
        "--seed",
        "101",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!((&summary["grasped"], &summary["duration_s"]), (&true.into(), &6.0.into()), "{summary}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_dual_arm_rollout_records_both_arms_and_the_box() {
    let dir = std::env::temp_dir().join(format!("mes-replay-dual-{}", std::process::id()));
    let out = dir.join("out");
    let page = dir.join("cell.html");
    play(&[
        "--robot",
        "dual-arm",
        "--controller",
        "baseline",
        "--seconds",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--html",
        page.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(out.join("recording.json")).unwrap();
    let rec = mes_sim::Recording::from_json(&text, "recording.json").unwrap();
    assert_eq!(rec.times.len(), 51);
    assert!(rec.shapes.iter().any(|s| s.name == "grasp_finger_left"));
    assert_eq!(rec.shapes.iter().filter(|s| s.role == mes_sim::ShapeRole::Object).count(), 1);
    assert!(rec.camera.is_some());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["success"], false, "2 s is too short to lift the box");
    // Without --baseline and --cell: the shipped near-end pair on the low wall.
    assert_eq!(summary["baseline"]["grasp_at"], "near_end");
    assert_eq!(summary["cell"]["wall_height"], 0.08);
    assert!(std::fs::metadata(&page).unwrap().len() > 10_000);
    assert!(std::fs::read_to_string(out.join("trace.csv")).unwrap().lines().count() == 52);
    let _ = std::fs::remove_dir_all(&dir);
}
