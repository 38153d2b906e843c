//! The exported PI against canalid's own: the generated C compiled by the system C compiler
//! and run on a recorded sequence that exercises every limit, the anti-windup, a manual to
//! automatic switch and feedforward pulses, equal to the Rust reference step to 1e-12; the
//! reference step equal to the sampled PI of `digital_step`; the Structured Text by a
//! snapshot and by the shared description of the fields.

use canalid_design::digital::{
    digital_step, pi_coefficients, DiscretePlant, Discretization, Limits,
};
use canalid_design::plc::{
    generate_c, generate_json, generate_st, Design, Export, ExportedPi, FieldKind, FieldType,
    PiBlock, PiInputs, PiOutputs, PiParams, FIELDS,
};
use canalid_design::tune::Pi;
use std::path::{Path, PathBuf};
use std::process::Command;

fn params_zoh() -> PiParams {
    PiParams {
        kp: 2.0,
        ki: 0.02,
        ts_s: 10.0,
        tustin: false,
        u_min: Some(0.0),
        u_max: Some(5.0),
        rate_max_per_s: Some(0.05),
        min_move: 0.02,
    }
}

fn params_tustin() -> PiParams {
    PiParams {
        kp: 0.7,
        ki: 0.013,
        ts_s: 30.0,
        tustin: true,
        u_min: Some(-1.0),
        u_max: Some(2.5),
        rate_max_per_s: Some(0.01),
        min_move: 0.003,
    }
}

fn fixture() -> Export {
    let design = |source: &str| Design {
        source: source.into(),
        output: "gate flow set point (m3/s)".into(),
        plant: Some("0.0021/(1+1800*s)*exp(-600*s)".into()),
        wc_rad_s: Some(0.0012),
        phase_margin_deg: Some(60.0),
        gain_margin: Some(2.9),
        delay_margin_s: Some(830.0),
        ms: Some(1.6),
        notes: vec!["a note with */ and *) inside".into()],
    };
    Export {
        canalid_version: "0.0.0-test".into(),
        generated: "2026-01-01 00:00:00 UTC".into(),
        source_file: "fixture.toml".into(),
        source_kind: "canal controllers".into(),
        controllers: vec![
            ExportedPi {
                name: "pool 1".into(),
                params: params_zoh(),
                design: design("test, zoh"),
            },
            ExportedPi {
                name: "pool 2".into(),
                params: params_tustin(),
                design: design("test, tustin"),
            },
        ],
    }
}

/// The recorded sequence: reset; a long positive error (rate limit, then the upper limit);
/// a reversal (anti-windup: the output leaves the limit at once) down to the lower limit;
/// manual (one value beyond the limits); back to automatic; small errors (deadband);
/// feedforward pulses (one large enough for the rate limit); the read-back tracked with a
/// lagging gate; an unlimited stretch; a second reset.
fn sequence() -> Vec<PiInputs> {
    let mut v = Vec::new();
    let sp = 3.2;
    for k in 0..260usize {
        let kf = k as f64;
        let mut i = PiInputs {
            sp,
            pv: sp,
            u_applied: 1.0 + 0.37 * (0.21 * kf).sin(),
            ..PiInputs::default()
        };
        match k {
            0 => {
                i.reset = true;
                i.u_init = 1.0;
            }
            1..=59 => i.pv = sp - 0.8 - 0.01 * (kf * 0.7).cos(),
            60..=109 => i.pv = sp + 0.6 + 0.013 * (kf * 0.3).sin(),
            110..=129 => {
                i.manual = true;
                i.u_manual = if (115..118).contains(&k) {
                    7.0
                } else {
                    2.0 + 0.01 * kf.sin()
                };
                i.pv = sp + 0.05;
            }
            130 => i.pv = sp + 0.05,
            131..=169 => {
                i.pv = sp + 1e-4 * (kf * 1.3).sin();
                if k == 140 {
                    i.ff = 0.3;
                }
                if k == 150 {
                    i.ff = -3.0;
                }
                if k == 160 {
                    i.ff = 0.01;
                }
            }
            170..=219 => {
                i.track_applied = true;
                i.pv = sp - 0.05 * (kf * 0.1).sin();
            }
            220 => {
                i.reset = true;
                i.u_init = 9.0;
            }
            _ => i.pv = sp - 0.2 * (kf * 0.05).cos(),
        }
        v.push(i);
    }
    v
}

fn reference(p: PiParams, seq: &[PiInputs]) -> Vec<PiOutputs> {
    let mut b = PiBlock::new(p, 0.0);
    seq.iter().map(|i| b.step(i)).collect()
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("canalid-plc-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create a scratch folder");
    d
}

const DRIVER: &str = r#"#include <stdio.h>
#include <stdlib.h>
#include "canalid_pi.h"

/* Reads lines "pool sp pv ff manual u_manual track_applied u_applied reset u_init" and prints
 * "u err limited_high limited_low rate_limited in_deadband" for each, the outputs %.17g. */
int main(int argc, char **argv)
{
    canalid_pi_t blocks[CANALID_PI_N_POOLS];
    double v[10];
    int k;
    FILE *f;
    if (argc != 2) {
        return 2;
    }
    f = fopen(argv[1], "r");
    if (f == NULL) {
        return 3;
    }
    for (k = 0; k < CANALID_PI_N_POOLS; k++) {
        canalid_pi_init(&blocks[k], &canalid_pi_pools[k], 0.0);
    }
    for (;;) {
        canalid_pi_inputs_t in;
        canalid_pi_outputs_t out;
        int j;
        for (j = 0; j < 10; j++) {
            if (fscanf(f, "%lf", &v[j]) != 1) {
                fclose(f);
                return j == 0 ? 0 : 4;
            }
        }
        in.sp = v[1];
        in.pv = v[2];
        in.ff = v[3];
        in.manual = v[4] != 0.0;
        in.u_manual = v[5];
        in.track_applied = v[6] != 0.0;
        in.u_applied = v[7];
        in.reset = v[8] != 0.0;
        in.u_init = v[9];
        canalid_pi_step(&blocks[(int)v[0]], &in, &out);
        printf("%.17g %.17g %d %d %d %d\n", out.u, out.err, out.limited_high, out.limited_low,
               out.rate_limited, out.in_deadband);
    }
}
"#;

fn compiler() -> String {
    std::env::var("CC")
        .ok()
        .filter(|c| !c.trim().is_empty())
        .unwrap_or_else(|| "cc".into())
}

fn compile(dir: &Path, sources: &[&str], exe: &str) -> PathBuf {
    let cc = compiler();
    let out = dir.join(exe);
    let mut cmd = Command::new(&cc);
    cmd.current_dir(dir)
        .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-o"])
        .arg(&out)
        .args(sources);
    let r = cmd.output().unwrap_or_else(|e| {
        panic!(
            "no C compiler: cannot run `{cc}` ({e}); this test needs one (install cc, or set CC)"
        )
    });
    assert!(
        r.status.success(),
        "`{cc}` failed on the generated code:\n{}{}",
        String::from_utf8_lossy(&r.stdout),
        String::from_utf8_lossy(&r.stderr)
    );
    out
}

fn b(x: bool) -> u8 {
    u8::from(x)
}

#[test]
fn the_generated_c_equals_the_reference_step() {
    let x = fixture();
    let dir = scratch("c");
    let (h, c) = generate_c(&x);
    std::fs::write(dir.join("canalid_pi.h"), &h).unwrap();
    std::fs::write(dir.join("canalid_pi.c"), &c).unwrap();
    std::fs::write(dir.join("driver.c"), DRIVER).unwrap();
    let exe = compile(&dir, &["canalid_pi.c", "driver.c"], "driver");

    let seq = sequence();
    let mut lines = String::new();
    for pool in 0..x.controllers.len() {
        for i in &seq {
            lines.push_str(&format!(
                "{pool} {:?} {:?} {:?} {} {:?} {} {:?} {} {:?}\n",
                i.sp,
                i.pv,
                i.ff,
                b(i.manual),
                i.u_manual,
                b(i.track_applied),
                i.u_applied,
                b(i.reset),
                i.u_init
            ));
        }
    }
    let input = dir.join("sequence.txt");
    std::fs::write(&input, lines).unwrap();
    let r = Command::new(&exe)
        .arg(&input)
        .output()
        .expect("run the driver");
    assert!(r.status.success(), "driver: {:?}", r.status);
    let text = String::from_utf8(r.stdout).unwrap();
    let got: Vec<&str> = text.lines().collect();
    assert_eq!(got.len(), seq.len() * x.controllers.len());

    for (pool, c) in x.controllers.iter().enumerate() {
        let want = reference(c.params, &seq);
        let (mut high, mut low, mut rate, mut dead) = (0, 0, 0, 0);
        for (k, w) in want.iter().enumerate() {
            let line = got[pool * seq.len() + k];
            let f: Vec<&str> = line.split_whitespace().collect();
            let u: f64 = f[0].parse().unwrap();
            let err: f64 = f[1].parse().unwrap();
            assert!(
                (u - w.u).abs() <= 1e-12 * w.u.abs().max(1.0),
                "{} sample {k}: C u = {u:e}, Rust {:e}",
                c.name,
                w.u
            );
            assert!((err - w.err).abs() <= 1e-12, "{} sample {k}: err", c.name);
            let flags = [w.limited_high, w.limited_low, w.rate_limited, w.in_deadband];
            for (j, fl) in flags.iter().enumerate() {
                assert_eq!(
                    f[2 + j],
                    if *fl { "1" } else { "0" },
                    "{} sample {k}: flag {j}",
                    c.name
                );
            }
            high += usize::from(w.limited_high);
            low += usize::from(w.limited_low);
            rate += usize::from(w.rate_limited);
            dead += usize::from(w.in_deadband);
        }
        // The sequence exercises every limit of both controllers.
        assert!(
            high > 5 && low > 0 && rate > 0 && dead > 0,
            "{}: high {high} low {low} rate {rate} deadband {dead}",
            c.name
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn anti_windup_and_bumpless_transfer_of_the_reference() {
    let seq = sequence();
    let out = reference(params_zoh(), &seq);
    // Held at the top well before the reversal (the last step to the limit is below the
    // minimum movement: the output stays just under it, as canal control's gates do)...
    assert!(out[30..60]
        .iter()
        .all(|o| o.limited_high && o.u == out[30].u));
    assert!(out[30].u > 4.98);
    // ... and off it at the first reversed sample: nothing wound up.
    assert!(out[60].u < out[59].u - 0.4, "{:?}", out[60]);
    // Manual: the manual value, held in the range.
    assert_eq!(out[116].u, 5.0);
    assert!(out[116].limited_high);
    // The switch to automatic with the error of the last manual sample: no proportional
    // kick, only the integral of the tracked error (here below the minimum movement).
    let p = params_zoh();
    let e = seq[129].sp - seq[129].pv;
    assert_eq!(seq[130].pv, seq[129].pv);
    let step = p.ki * p.ts_s * e;
    assert!(step.abs() < p.min_move);
    assert_eq!(out[130].u, out[129].u);
    assert!(out[130].in_deadband);
}

/// The plant and limits of the comparison with `digital_step`.
fn digital_case() -> (DiscretePlant, Limits) {
    let g = DiscretePlant::new(vec![0.3, 0.1], vec![1.0, -0.9], 2, 5.0).unwrap();
    let limits = Limits {
        u_min: Some(-0.05),
        u_max: Some(0.45),
        rate_max_per_s: Some(0.02),
    };
    (g, limits)
}

#[test]
fn the_reference_step_is_the_sampled_pi_canalid_simulates() {
    let (g, limits) = digital_case();
    let pi = Pi {
        kp: 1.1,
        ki: 0.25,
        wc: 0.1,
    };
    for (method, tustin) in [(Discretization::Zoh, false), (Discretization::Tustin, true)] {
        let c = pi_coefficients(&pi, g.ts_s, method);
        let r = digital_step(&g, c, 400, &limits).unwrap();
        let params = PiParams {
            kp: pi.kp,
            ki: pi.ki,
            ts_s: g.ts_s,
            tustin,
            u_min: limits.u_min,
            u_max: limits.u_max,
            rate_max_per_s: limits.rate_max_per_s,
            min_move: 0.0,
        };
        // Once on the block's own state, once with the simulated output read back.
        for track in [false, true] {
            let mut b = PiBlock::new(params, 0.0);
            let (mut high, mut low, mut rate) = (0, 0, 0);
            for k in 0..r.y.len() {
                let o = b.step(&PiInputs {
                    sp: 1.0,
                    pv: r.y[k],
                    track_applied: track,
                    u_applied: if k == 0 { 0.0 } else { r.u[k - 1] },
                    ..PiInputs::default()
                });
                assert!(
                    (o.u - r.u[k]).abs() <= 1e-12,
                    "{method:?} track {track} sample {k}: block {:e}, digital_step {:e}",
                    o.u,
                    r.u[k]
                );
                high += usize::from(o.limited_high);
                low += usize::from(o.limited_low);
                rate += usize::from(o.rate_limited);
            }
            assert!(
                high > 0 && low > 0 && rate > 0,
                "{method:?}: the case must hit every limit (high {high}, low {low}, rate {rate})"
            );
        }
    }
}

fn snapshot_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/snapshots/canalid_pi.st")
}

#[test]
fn the_structured_text_matches_its_snapshot() {
    let st = generate_st(&fixture());
    let path = snapshot_path();
    if std::env::var_os("CANALID_UPDATE_SNAPSHOTS").is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, &st).unwrap();
    }
    let want = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; write it with CANALID_UPDATE_SNAPSHOTS=1 and review it",
            path.display()
        )
    });
    assert!(
        st == want,
        "the Structured Text differs from {} (CANALID_UPDATE_SNAPSHOTS=1 rewrites it)",
        path.display()
    );
}

#[test]
fn every_field_of_the_description_is_in_the_c_and_the_st() {
    let x = fixture();
    let (h, c) = generate_c(&x);
    let st = generate_st(&x);
    let ctype = |t: FieldType| match t {
        FieldType::Real => "double",
        FieldType::Bool => "int",
    };
    let sttype = |t: FieldType| match t {
        FieldType::Real => "LREAL",
        FieldType::Bool => "BOOL",
    };
    for f in FIELDS {
        let decl = format!("    {} {}; /* {} */", ctype(f.ty), f.name, f.doc);
        assert!(h.contains(&decl), "C header lacks `{decl}`");
        let up = f.name.to_ascii_uppercase();
        let decl = format!("    {up} : {}; (* {} *)", sttype(f.ty), f.doc);
        assert!(st.contains(&decl), "ST lacks `{decl}`");
        // Used by the code, not only declared.
        let used_c = c.matches(f.name).count() > 0;
        let used_st = st.matches(&format!("{up} :=")).count()
            + st.matches(&format!("{up};")).count()
            + st.matches(&format!(" {up} ")).count()
            + st.matches(&format!("({up}")).count()
            > 0;
        assert!(
            used_c && used_st,
            "field {} unused (C {used_c}, ST {used_st})",
            f.name
        );
        if f.kind == FieldKind::Param {
            for k in 1..=2 {
                assert!(
                    st.contains(&format!("CANALID_POOL{k}_{up} :")),
                    "pool {k} {up}"
                );
            }
        }
    }
    // The sections of the function block.
    for s in [
        "FUNCTION_BLOCK CANALID_PI",
        "VAR_INPUT",
        "VAR_OUTPUT",
        "\nVAR\n",
        "END_FUNCTION_BLOCK",
    ] {
        assert!(st.contains(s), "ST lacks {s}");
    }
    // The JSON: the parameters and the description, with its schema version.
    let j = generate_json(&x);
    assert!(j.contains("\"schema_version\": 1"));
    for f in FIELDS {
        assert!(j.contains(&format!("\"name\": \"{}\"", f.name)));
    }
}
