//! `canalid identify --recursive rls|rels|rpem`: parameter trajectories.

use crate::bad_input;
use crate::identify_cmd::{
    grid, ident_error, options, read_and_prepare, render_model, single_orders, IdentifyArgs,
};
use crate::output::{check_writable, emit_json, write_atomic};
use anyhow::Result;
use canalid_ident::identify::report;
use canalid_ident::recursive::{
    recursive, trajectory_csv, Adaptation, RecursiveMethod, RecursiveOptions,
};
use canalid_ident::Record;
use std::path::Path;

/// Runs the recursive identification `a` asks for.
pub fn run(a: &IdentifyArgs) -> Result<()> {
    let text = a.recursive.as_deref().unwrap_or("rls");
    let method: RecursiveMethod = text
        .parse()
        .map_err(|e: String| bad_input(format!("--recursive {text}: {e}")))?;
    let g = grid(a)?;
    let want = method.structure();
    if g.structures != [want] {
        return Err(bad_input(format!(
            "--recursive {}: estimates {} models; give --structure {}",
            method.name(),
            want.name(),
            want.name()
        )));
    }
    let adaptation = match (a.forgetting, a.random_walk) {
        (Some(l), None) => {
            if !(l > 0.0 && l <= 1.0) {
                return Err(bad_input(format!(
                    "--forgetting {l}: the forgetting factor is in (0, 1], e.g. 0.995 (a memory \
                     of about 200 samples)"
                )));
            }
            Adaptation::Forgetting(l)
        }
        (None, Some(q)) => {
            if !(q >= 0.0 && q.is_finite()) {
                return Err(bad_input(format!(
                    "--random-walk {q}: the variance is a finite number >= 0"
                )));
            }
            Adaptation::RandomWalk(q)
        }
        (None, None) => {
            return Err(bad_input(
                "--recursive needs --forgetting F (e.g. 0.995) or --random-walk Q",
            ))
        }
        (Some(_), Some(_)) => unreachable!("clap: --forgetting conflicts with --random-walk"),
    };
    if let Some(j) = a.json.as_deref().filter(|j| *j != "-") {
        check_writable(Path::new(j), "--json")?;
    }
    if let Some(o) = &a.out {
        check_writable(o, "--out")?;
    }
    let opts = options(a);
    let (p, read_warnings) = read_and_prepare(a)?;
    let ne = p.n_estimation;
    let orders = single_orders(&g.space);
    let ropts = RecursiveOptions::new(method, adaptation);
    let tr = recursive(orders, p.sample_time_s, &p.y[..ne], &p.u[..ne], &ropts)
        .map_err(|e| ident_error(e, a))?;
    // A recursion that blew up (a forgetting factor far below 1, a huge random-walk
    // variance) is reported as such, never written as NaN or inf.
    if tr.last.model.theta().iter().any(|v| !v.is_finite()) {
        let flag = match adaptation {
            Adaptation::Forgetting(l) => format!("--forgetting {}", crate::output::num(l)),
            Adaptation::RandomWalk(q) => format!("--random-walk {}", crate::output::num(q)),
        };
        return Err(bad_input(format!(
            "{flag}: the recursive estimate diverged (a parameter became NaN or infinite); a forgetting factor near 1 (0.98 to 1: a memory of 50 samples or more) or a random-walk variance of the order of the parameters' squared changes per sample keeps it bounded"
        )));
    }
    if let Some(o) = &a.out {
        let t0 = p.time_s.first().copied().unwrap_or(0.0);
        write_atomic(o, trajectory_csv(&tr, p.sample_time_s, t0).as_bytes())?;
        eprintln!("wrote {} ({} rows)", o.display(), tr.samples.len());
    }
    let rec = Record {
        y: &p.y,
        u: &p.u,
        n_estimation: ne,
        sample_time_s: p.sample_time_s,
    };
    let mut r = report(&rec, tr.last.clone(), &opts);
    r.estimation.method = match adaptation {
        Adaptation::Forgetting(l) => {
            format!(
                "recursive {} with forgetting factor {l} (final estimate)",
                method.name()
            )
        }
        Adaptation::RandomWalk(q) => format!(
            "recursive {} as a Kalman filter, random-walk variance {q} (final estimate)",
            method.name()
        ),
    };
    r.estimation.stop_description =
        "recursive: the last value of the trajectory, no iteration".into();
    r.estimation.initial_condition = format!(
        "least squares on the first {} rows, then one update per sample",
        tr.n_init
    );
    r.warnings.splice(0..0, read_warnings);
    if a.json.as_deref() != Some("-") {
        crate::output::stdout(&render_model(&r));
    }
    if let Some(j) = &a.json {
        emit_json(j, &r)?;
    }
    Ok(())
}
