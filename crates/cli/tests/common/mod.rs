//! Helpers shared by the command-line tests.
#![allow(dead_code)]

use assert_cmd::Command;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The `canalid` binary of this package.
pub fn canalid() -> Command {
    Command::cargo_bin("canalid").expect("the canalid binary is built")
}

/// The data file of `canalid demo` (columns `time_s,gate_cm,level`, 420 rows at 60 s),
/// generated once per test binary and shared read-only by its tests.
pub fn demo_csv() -> &'static Path {
    static FILE: OnceLock<PathBuf> = OnceLock::new();
    FILE.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("{}-demo-data", env!("CARGO_CRATE_NAME")));
        let _ = std::fs::remove_dir_all(&dir);
        let out = canalid()
            .args(["demo", "--no-study", "--out"])
            .arg(&dir)
            .output()
            .expect("run canalid demo");
        assert!(
            out.status.success(),
            "canalid demo failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let file = dir.join("bocal-prbs.csv");
        assert!(file.is_file(), "the demo did not write {}", file.display());
        file
    })
}

/// The lines of the demo data file (line 1 is the header, line k+1 the sample at (k-1)*60 s).
pub fn demo_lines() -> Vec<String> {
    std::fs::read_to_string(demo_csv())
        .expect("read the demo data")
        .lines()
        .map(str::to_owned)
        .collect()
}

/// Writes `lines` as a file `name` in `dir`.
pub fn write_lines(dir: &Path, name: &str, lines: &[String]) -> PathBuf {
    let path = dir.join(name);
    let mut text = lines.join("\n");
    text.push('\n');
    std::fs::write(&path, text).expect("write a test file");
    path
}

/// The demo data with 1-based file line `line` replaced by `text`.
pub fn demo_with_line(line: usize, text: &str) -> Vec<String> {
    let mut lines = demo_lines();
    lines[line - 1] = text.to_owned();
    lines
}

/// `canalid identify` on `data` with the channels `input`, `output` and the time column
/// `time_s`.
pub fn identify_channels(data: &Path, input: &str, output: &str) -> Command {
    let mut cmd = canalid();
    cmd.arg("identify")
        .arg("--data")
        .arg(data)
        .args(["--input", input, "--output", output, "--time", "time_s"]);
    cmd
}

/// `canalid identify` on `data` with the demo's channels and the time column.
pub fn identify(data: &Path) -> Command {
    identify_channels(data, "gate_cm", "level")
}

/// The ARMAX(2,2,2,6) of paper 000 on `data`.
pub fn armax(data: &Path) -> Command {
    let mut cmd = identify(data);
    cmd.args([
        "--structure",
        "armax",
        "--na",
        "2",
        "--nb",
        "2",
        "--nc",
        "2",
        "--nk",
        "6",
    ]);
    cmd
}

/// Runs `cmd`, expects it to fail with exit `code`, with a one-line-or-more `error:` message on
/// stderr that contains every one of `needles`, nothing on stdout and no panic. Returns stderr.
#[track_caller]
pub fn expect_failure(cmd: &mut Command, code: i32, needles: &[&str]) -> String {
    let out = cmd.output().expect("run canalid");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(
        out.status.code(),
        Some(code),
        "exit code\nstderr:\n{stderr}\nstdout:\n{stdout}"
    );
    assert!(!stderr.contains("panicked"), "a panic:\n{stderr}");
    assert!(
        stderr.starts_with("error:"),
        "stderr does not start with `error:`:\n{stderr}"
    );
    assert!(
        stdout.is_empty(),
        "a failed run printed on stdout:\n{stdout}"
    );
    for n in needles {
        assert!(stderr.contains(n), "stderr lacks {n:?}:\n{stderr}");
    }
    stderr
}

/// Runs `cmd`, expects success without a panic, and returns (stdout, stderr).
#[track_caller]
pub fn expect_success(cmd: &mut Command) -> (String, String) {
    let out = cmd.output().expect("run canalid");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(
        out.status.success(),
        "exit {:?}\nstderr:\n{stderr}",
        out.status.code()
    );
    assert!(!stderr.contains("panicked"), "a panic:\n{stderr}");
    (stdout, stderr)
}

/// The PNG file signature.
pub const PNG_SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";

/// Paper 000's experiment simulated in the tests themselves (not by `canalid demo`, so that it
/// does not follow the demo's changes): eq. (17), `A y = B u(t - 6) + C e` at 60 s, a
/// PRBS-like gate of +-100 cm held 10 to 50 samples, white innovations of standard deviation
/// 0.05, 420 samples; columns `time_s,gate_cm,level`. Written once per test binary.
pub fn eq17_experiment() -> &'static Path {
    static FILE: OnceLock<PathBuf> = OnceLock::new();
    FILE.get_or_init(|| {
        let path = Path::new(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("{}-eq17.csv", env!("CARGO_CRATE_NAME")));
        // SplitMix64 and Box-Muller: a fixed, self-contained sequence.
        let mut state = 0x5eed_u64;
        let mut uniform = || {
            state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
        };
        let n = 420;
        let (mut u, mut e) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let mut level = 100.0;
        while u.len() < n {
            let hold = 10 + (uniform() * 41.0) as usize;
            for _ in 0..hold {
                u.push(level);
            }
            level = -level;
        }
        u.truncate(n);
        for _ in 0..n {
            let (a, b) = (uniform().max(1e-300), uniform());
            e.push(0.05 * (-2.0 * a.ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos());
        }
        let (a, b, c) = ([-1.412, 0.4464], [0.01232, -0.01094], [-0.9772, 0.1741]);
        let at = |v: &[f64], k: isize| if k < 0 { 0.0 } else { v[k as usize] };
        let mut y = vec![0.0; n];
        for k in 0..n {
            let i = k as isize;
            y[k] = -a[0] * at(&y, i - 1) - a[1] * at(&y, i - 2)
                + b[0] * at(&u, i - 6)
                + b[1] * at(&u, i - 7)
                + e[k]
                + c[0] * at(&e, i - 1)
                + c[1] * at(&e, i - 2);
        }
        let mut text = String::from("time_s,gate_cm,level\n");
        for k in 0..n {
            text.push_str(&format!("{},{},{}\n", 60 * k, u[k], y[k]));
        }
        std::fs::write(&path, text).expect("write the experiment");
        path
    })
}
