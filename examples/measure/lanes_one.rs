//! Debug: solve line N of a corpus through the lanes and the one-problem path.
use fop::batch::BatchSolver;
use fop::Settings;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let cases = fop_workspace::corpus::load(&a[1]);
    let n: usize = a[2].parse().unwrap();
    let tol: f64 = a.get(3).map_or(1e-3, |s| s.parse().unwrap());
    let p = cases[n - 1].problem.clone();
    for lanes in [false, true] {
        let b = BatchSolver::new(Settings::with_rel_tol(tol), Some(1)).unwrap().lanes(lanes);
        let s = b.solve(std::slice::from_ref(&p));
        let s = s[0].as_ref().unwrap();
        println!("lanes {lanes}: {:?} [{}, {}] steps {} dual {:?}", s.status, s.lower_bound, s.value, s.steps.total(), s.dual);
    }
}
