//! The demo report as a reader sees it: rendered by headless Chromium, which parses the page
//! (every figure inline, no external resource, no console error) and takes a screenshot.
//!
//! Skipped (with a line saying so) when no Chromium is installed. To run it:
//! `apt-get install chromium` (or set `CANALID_CHROMIUM` to a Chromium or Chrome binary),
//! then `cargo test -p canalid --test cli_report_browser -- --nocapture`; the screenshot is
//! written to `target/report-screenshot.png`.

mod common;

use common::*;
use std::path::{Path, PathBuf};
use std::process::Command;

fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("CANALID_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    [
        "/usr/bin/chromium",
        "/usr/bin/chromium-browser",
        "/usr/bin/google-chrome",
    ]
    .into_iter()
    .map(PathBuf::from)
    .find(|p| p.is_file())
}

/// Chromium started as the machine allows: no sandbox (root in a container), no network
/// chatter, a fresh profile.
fn headless(browser: &Path, profile: &Path) -> Command {
    let mut c = Command::new(browser);
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
        "--enable-logging=stderr",
        "--v=0",
    ])
    .arg(format!("--user-data-dir={}", profile.display()));
    c
}

#[test]
fn the_demo_report_renders_in_a_browser_with_its_figures() {
    let Some(browser) = chromium() else {
        eprintln!("skipped: no Chromium (apt-get install chromium, or set CANALID_CHROMIUM)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    expect_success(canalid().arg("demo").arg("--out").arg(&out));
    let page = out.join("report.html");
    let url = format!("file://{}", page.display());

    // The DOM as the browser parsed it: every figure is there, inline.
    let dom = headless(&browser, &dir.path().join("p1"))
        .arg("--dump-dom")
        .arg(&url)
        .output()
        .expect("run chromium");
    assert!(
        dom.status.success(),
        "{}",
        String::from_utf8_lossy(&dom.stderr)
    );
    let html = String::from_utf8_lossy(&dom.stdout);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let figures = json["files"]["figures"].as_array().unwrap().len();
    assert!(figures >= 15, "{figures} figures");
    assert_eq!(
        html.matches("<figure>").count(),
        figures,
        "one <figure> per file"
    );
    for needle in [
        "the raw data, input gate_cm and output level",
        "frequency response of the discrete model",
        "unit step responses of the experiments' models overlaid",
        "<a href=\"report.json\">",
    ] {
        assert!(html.contains(needle), "missing: {needle}");
    }
    // The raw data come first, before any model.
    let data = html.find("the raw data, input").unwrap();
    assert!(html.find("compare-nominal.svg").unwrap() > data);
    let log = String::from_utf8_lossy(&dom.stderr);
    assert!(
        !log.contains("CONSOLE") && !log.contains("Uncaught"),
        "console messages: {log}"
    );

    // And a screenshot, for a human to look at.
    let shot = Path::new(env!("CARGO_TARGET_TMPDIR")).join("report-screenshot.png");
    let _ = std::fs::remove_file(&shot);
    let s = headless(&browser, &dir.path().join("p2"))
        .arg("--window-size=1280,6000")
        .arg(format!("--screenshot={}", shot.display()))
        .arg(&url)
        .output()
        .expect("run chromium");
    assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
    let png = std::fs::read(&shot).expect("the screenshot");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // A blank page compresses to a few kB; a page of figures and tables does not.
    assert!(png.len() > 100_000, "{} bytes", png.len());
    eprintln!("screenshot: {}", shot.display());
}
