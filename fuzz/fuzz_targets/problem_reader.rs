//! The problem reader, differential: the typed reader (`read_problems`,
//! `read_problem_line`, `read_problem_line_into`: one JSON text straight into a problem)
//! and the full reader (`read_problems_by_value`, `read_problem_line_by_value`: through a
//! `serde_json::Value`, with messages naming the field) must give the same entries for every
//! input: the same problems bit for bit, the same errors. A problem read back from its own
//! JSON line must be the same problem.
#![no_main]

use fop_models::format::{
    Entry, ProblemFile, ProblemLine, read_problem_line, read_problem_line_by_value,
    read_problem_line_into, read_problems, read_problems_by_value,
};
use libfuzzer_sys::fuzz_target;

/// Every number by its bits, so that `-0.0` and `0.0` differ.
fn bits(f: &ProblemFile) -> String {
    let b = |x: &f64| x.to_bits();
    let v = |a: &[f64]| a.iter().map(b).collect::<Vec<_>>();
    let mut s = format!("{:?} {:?} {:?}|", f.name, f.objective, v(&f.wrench));
    for c in &f.contacts {
        s += &format!(
            "{:?} {:?} {:?} {} {:?} {:?} {:?}|",
            v(&c.position),
            v(&c.normal),
            c.tangent.as_ref().map(|t| v(t)),
            b(&c.mu),
            c.torsion.as_ref().map(b),
            c.max_normal.as_ref().map(b),
            c.min_normal.as_ref().map(b)
        );
    }
    if let Some(w) = &f.wrench_box {
        s += &format!("{:?} {:?}", v(&w.lower), v(&w.upper));
    }
    s
}

fn assert_same(typed: &Entry, full: &Entry, text: &str) {
    assert_eq!(typed.line, full.line, "{text:?}");
    assert_eq!(typed.reference, full.reference, "{text:?}");
    match (&typed.problem, &full.problem) {
        (Ok(a), Ok(b)) => assert_eq!(bits(a), bits(b), "{text:?}"),
        (a, b) => assert_eq!(a, b, "{text:?}"),
    }
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    // A whole input: one document, several, or JSON Lines.
    let typed = read_problems(text);
    let full = read_problems_by_value(text);
    assert_eq!(typed.len(), full.len(), "{text:?}");
    for (a, b) in typed.iter().zip(&full) {
        assert_same(a, b, text);
        if let Ok(file) = &a.problem {
            // A problem written as a JSON line reads back as itself.
            let again = read_problem_line(1, &file.to_json_line());
            let back = again.problem.expect("a problem's own JSON line reads back");
            assert_eq!(bits(&back), bits(file), "{text:?}");
        }
    }
    // One line, as a stream reader reads it, and into a buffer holding another problem.
    let full = read_problem_line_by_value(3, text);
    assert_same(&read_problem_line(3, text), &full, text);
    let mut buf = ProblemLine::new();
    let prev = r#"{"name":"prev","objective":"sum_force","contacts":[{"position":[1,2,3],"normal":[0,0,1],"mu":1,"torsion":0.1},{"position":[1,2,3],"normal":[0,0,1],"mu":1}],"wrench":[1,2,3,4,5,6],"wrench_box":{"lower":[0,0,0,0,0,0],"upper":[1,1,1,1,1,1]}}"#;
    read_problem_line_into(1, prev, &mut buf).expect("the previous problem reads");
    match (read_problem_line_into(3, text, &mut buf), &full.problem) {
        (Ok(()), Ok(file)) => {
            assert_eq!(bits(&buf.to_file()), bits(file), "{text:?}");
            assert_eq!(buf.problem, file.to_problem(), "{text:?}");
        }
        (Err(a), Err(b)) => assert_eq!(&a, b, "{text:?}"),
        (a, b) => panic!("{text:?}: into {a:?}, full reader {b:?}"),
    }
});
