#[test]
fn timing() {
    use canalid_design::tito::{paper_pid, pump_loop_system};
    for _ in 0..3 {
        let m = canalid_lti::continuous::builtin("paper001-table2").unwrap();
        let s = pump_loop_system(&m, &paper_pid());
        let t0 = std::time::Instant::now();
        s.check_stable().unwrap();
        let t1 = t0.elapsed();
        let t0 = std::time::Instant::now();
        let r = s.step(60.0, 0.06).unwrap();
        println!(
            "stable {:?} step {:?} {}",
            t1,
            t0.elapsed(),
            r.y[r.y.len() - 1]
        );
    }
}
