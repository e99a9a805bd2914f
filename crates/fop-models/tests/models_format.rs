//! Property tests of the problem format: generated scenes and arbitrary valid documents
//! round-trip through JSON unchanged; invalid values are rejected naming contact and field;
//! every corpus line reads and round-trips.

use fop_models::SceneGenerator;
use fop_models::format::{
    ContactFile, ProblemFile, WrenchBox, problem_file_from_value, read_problems,
};
use proptest::prelude::*;

/// Any finite f64, tiny and huge magnitudes included.
fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        prop::num::f64::NORMAL,
        prop::num::f64::SUBNORMAL,
        Just(0.0),
        -1.0f64..1.0,
    ]
}

fn positive() -> impl Strategy<Value = f64> {
    prop_oneof![
        prop::num::f64::POSITIVE | prop::num::f64::NORMAL,
        1e-6f64..10.0
    ]
    .prop_map(f64::abs)
    .prop_filter("positive", |x| *x > 0.0)
}

fn vec3() -> impl Strategy<Value = [f64; 3]> {
    prop::array::uniform3(finite())
}

fn contact() -> impl Strategy<Value = ContactFile> {
    (
        vec3(),
        prop::array::uniform3(-1.0f64..1.0)
            .prop_filter("non-zero normal", |n| n.iter().any(|x| x.abs() > 1e-3)),
        prop::option::of(prop::array::uniform3(-1.0f64..1.0)),
        positive(),
        prop::option::of(positive()),
        prop::option::of((0.0f64..10.0, 0.0f64..10.0)),
    )
        .prop_filter_map(
            "tangent not parallel to the normal",
            |(position, normal, tangent, mu, torsion, bounds)| {
                if let Some(t) = tangent {
                    let tn = t[0] * normal[0] + t[1] * normal[1] + t[2] * normal[2];
                    let nn = normal.iter().map(|x| x * x).sum::<f64>();
                    let tt = t.iter().map(|x| x * x).sum::<f64>();
                    if tt - tn * tn / nn < 1e-6 * tt.max(1e-300) || tt < 1e-12 {
                        return None;
                    }
                }
                let (max_normal, min_normal) = match bounds {
                    None => (None, None),
                    Some((a, b)) => (Some(a.max(b) + 0.1), Some(a.min(b))),
                };
                Some(ContactFile {
                    position,
                    normal,
                    tangent,
                    mu,
                    torsion,
                    max_normal,
                    min_normal,
                })
            },
        )
}

fn problem_file() -> impl Strategy<Value = ProblemFile> {
    (
        prop::option::of("[a-zA-Z0-9 _\\-\u{e9}\u{3bc}\"\\\\]{0,12}"),
        prop::collection::vec(contact(), 1..8),
        prop::array::uniform6(finite()),
        prop::option::of(prop::sample::select(fop::Objective::ALL.to_vec())),
        prop::option::of(prop::array::uniform6((-10.0f64..10.0, 0.0f64..5.0))),
    )
        .prop_map(|(name, contacts, wrench, objective, bx)| ProblemFile {
            name,
            contacts,
            wrench,
            objective,
            wrench_box: bx.map(|b| WrenchBox {
                lower: b.map(|(l, _)| l),
                upper: b.map(|(l, d)| l + d),
            }),
        })
}

fn read_one(text: &str) -> ProblemFile {
    let mut entries = read_problems(text);
    assert_eq!(entries.len(), 1);
    entries
        .remove(0)
        .problem
        .unwrap_or_else(|e| panic!("{e}: {text}"))
}

proptest! {
    #[test]
    fn generated_scenes_round_trip_unchanged(seed in any::<u64>()) {
        for scene in SceneGenerator::new(seed).take(3) {
            let file = scene.to_file();
            let text = file.to_json_line();
            let back = read_one(&text);
            prop_assert_eq!(&back, &file);
            prop_assert_eq!(back.to_problem(), scene.problem(fop::Objective::MaxForce));
            prop_assert_eq!(back.to_json_line(), text);
        }
    }

    #[test]
    fn valid_documents_round_trip_and_serde_agrees(file in problem_file()) {
        prop_assert!(file.validate().is_ok(), "{:?}", file.validate());
        let text = file.to_json_line();
        prop_assert_eq!(&read_one(&text), &file);
        // The plain serde derive reads the same document the same way.
        let via_serde: ProblemFile = serde_json::from_str(&text).unwrap();
        prop_assert_eq!(&via_serde, &file);
        // Pretty-printed (a single multi-line document) too.
        let pretty = serde_json::to_string_pretty(&file).unwrap();
        prop_assert_eq!(&read_one(&pretty), &file);
        // The conversion to the solver's problem keeps every value.
        let p = file.to_problem();
        prop_assert_eq!(p.contacts.len(), file.contacts.len());
        prop_assert_eq!(p.objective, file.objective.unwrap_or_default());
        prop_assert_eq!(ProblemFile::from_problem(file.name.clone(), &p).contacts, file.contacts.clone());
    }

    #[test]
    fn bad_values_are_rejected_naming_contact_and_field(
        file in problem_file(), which in any::<prop::sample::Index>(), bad in prop_oneof![Just(0.0), -1e3f64..0.0], field in 0usize..4
    ) {
        let i = which.index(file.contacts.len());
        let mut v = serde_json::to_value(&file).unwrap();
        let (name, value) = match field {
            0 => ("mu", serde_json::json!(bad)),
            1 => ("torsion", serde_json::json!(bad)),
            2 => ("max_normal", serde_json::json!(bad)),
            _ => ("normal", serde_json::json!([0.0, 0.0, 0.0])),
        };
        v["contacts"][i][name] = value;
        if name == "max_normal" {
            v["contacts"][i].as_object_mut().unwrap().remove("min_normal");
        }
        let e = problem_file_from_value(&v).unwrap_err();
        prop_assert_eq!(e.contact, Some(i));
        prop_assert_eq!(&e.field, &format!("contacts[{i}].{name}"));
        // Inside a JSON Lines text, the line is named as well.
        let text = format!("{}\n{}\n", file.to_json_line(), v);
        let entries = read_problems(&text);
        let msg = entries[1].problem.as_ref().unwrap_err().to_string();
        prop_assert!(msg.starts_with(&format!("line 2: contacts[{i}].{name}: ")), "{}", msg);
    }
}

#[test]
fn every_corpus_line_reads_and_round_trips() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data");
    let mut files = 0;
    for entry in std::fs::read_dir(&dir).expect("the shared corpora exist") {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("jsonl") {
            continue;
        }
        files += 1;
        let text = std::fs::read_to_string(&path).unwrap();
        let entries = read_problems(&text);
        assert_eq!(
            entries.len(),
            text.lines().filter(|l| !l.trim().is_empty()).count()
        );
        for e in entries {
            let tag = format!("{}:{}", path.display(), e.line);
            let file = e.problem.unwrap_or_else(|err| panic!("{tag}: {err}"));
            assert!(e.reference.is_some(), "{tag}");
            assert_eq!(read_one(&file.to_json_line()), file, "{tag}");
            let raw: serde_json::Value =
                serde_json::from_str(text.lines().nth(e.line - 1).unwrap()).unwrap();
            assert_eq!(
                serde_json::to_value(&file).unwrap(),
                raw["problem"],
                "{tag}: written differently"
            );
        }
    }
    assert!(files >= 6);
}
