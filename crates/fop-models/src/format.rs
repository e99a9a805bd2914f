//! The JSON problem format of `shared/spec/problem-format.md` (provisional reader).

use serde_json::Value;

/// Builds a problem from a JSON problem object.
pub fn problem_from_value(v: &Value) -> Result<fop::Problem, String> {
    let arr = |x: &Value, n: usize, what: &str| -> Result<Vec<f64>, String> {
        let a = x.as_array().ok_or(format!("{what}: not an array"))?;
        if a.len() != n {
            return Err(format!("{what}: expected {n} numbers"));
        }
        a.iter()
            .map(|e| e.as_f64().ok_or(format!("{what}: not a number")))
            .collect()
    };
    let mut contacts = Vec::new();
    for (i, c) in v["contacts"]
        .as_array()
        .ok_or("contacts: not an array")?
        .iter()
        .enumerate()
    {
        let p = arr(&c["position"], 3, &format!("contacts[{i}].position"))?;
        let n = arr(&c["normal"], 3, &format!("contacts[{i}].normal"))?;
        let t = match c.get("tangent") {
            Some(t) => Some(arr(t, 3, &format!("contacts[{i}].tangent"))?),
            None => None,
        };
        contacts.push(fop::Contact {
            position: [p[0], p[1], p[2]],
            normal: [n[0], n[1], n[2]],
            tangent: t.map(|t| [t[0], t[1], t[2]]),
            mu: c["mu"]
                .as_f64()
                .ok_or(format!("contacts[{i}].mu: not a number"))?,
            torsion: c.get("torsion").and_then(Value::as_f64),
            max_normal: c.get("max_normal").and_then(Value::as_f64),
            min_normal: c.get("min_normal").and_then(Value::as_f64),
        });
    }
    let w = arr(&v["wrench"], 6, "wrench")?;
    let objective = match v.get("objective").and_then(Value::as_str) {
        None => fop::Objective::MaxForce,
        Some(s) => fop::Objective::from_name(s).ok_or(format!("objective: unknown {s}"))?,
    };
    Ok(fop::Problem {
        contacts,
        wrench: [w[0], w[1], w[2], w[3], w[4], w[5]],
        objective,
    })
}
