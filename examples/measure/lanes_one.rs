//! Debug: solve line N of a corpus through the lanes and the one-problem path.
use fop::Settings;
use fop::batch::BatchSolver;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let cases = fop_workspace::corpus::load(&a[1]);
    let n: usize = a[2].parse().unwrap();
    if n == 0 {
        // Dump every answer's bits through the lanes (for before/after comparisons).
        let ps: Vec<_> = cases.iter().map(|c| c.problem.clone()).collect();
        for tol in [1e-3, 1e-6] {
            let b = BatchSolver::new(Settings::with_rel_tol(tol), Some(1)).unwrap();
            for (i, s) in b.solve(&ps).iter().enumerate() {
                if let Ok(s) = s {
                    let f: Vec<u64> = s.forces().flatten().map(|x| x.to_bits()).collect();
                    println!(
                        "{tol} {i} {:?} {} {} {} {:?} {:?}",
                        s.status,
                        s.value.to_bits(),
                        s.lower_bound.to_bits(),
                        s.steps.total(),
                        s.dual.map(f64::to_bits),
                        f
                    );
                }
            }
        }
        return;
    }
    let tol: f64 = a.get(3).map_or(1e-3, |s| s.parse().unwrap());
    let p = cases[n - 1].problem.clone();
    for lanes in [false, true] {
        let b = BatchSolver::new(Settings::with_rel_tol(tol), Some(1))
            .unwrap()
            .lanes(lanes);
        let s = b.solve(std::slice::from_ref(&p));
        let s = s[0].as_ref().unwrap();
        println!(
            "lanes {lanes}: {:?} [{}, {}] steps {} dual {:?}",
            s.status,
            s.lower_bound,
            s.value,
            s.steps.total(),
            s.dual
        );
    }
}
#[allow(dead_code)]
fn unused() {}
