//! The repository stands on its own: no file in it refers to material outside the clone
//! (a sibling `shared` folder that a user's clone does not have), and every corpus the tests
//! read ships in `tests/data/`.

use std::path::Path;

/// Directories that are build output or local tool state, not part of the repository.
const SKIP: [&str; 5] = ["target", ".git", ".venv", "__pycache__", "node_modules"];

fn visit(dir: &Path, hits: &mut Vec<String>, needle: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name();
        if SKIP.iter().any(|s| name == *s) {
            continue;
        }
        if path.is_dir() {
            visit(&path, hits, needle);
        } else if let Ok(text) = std::fs::read_to_string(&path) {
            for (n, line) in text.lines().enumerate() {
                if line.contains(needle) {
                    hits.push(format!("{}:{}: {}", path.display(), n + 1, line.trim()));
                }
            }
        }
    }
}

#[test]
fn no_file_refers_to_a_folder_outside_the_clone() {
    // Built at run time so that this file does not match itself.
    let needle = format!("{}/{}", "..", "shared");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut hits = Vec::new();
    visit(root, &mut hits, &needle);
    assert!(
        hits.is_empty(),
        "files refer to {needle}, which a clone does not have:\n{}",
        hits.join("\n")
    );
}

#[test]
fn the_corpora_ship_with_the_repository() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    for name in [
        "grasp-point.jsonl",
        "grasp-soft.jsonl",
        "objectives-bounds.jsonl",
        "many-contacts.jsonl",
        "closure.jsonl",
        "wrench-box.jsonl",
    ] {
        let text = std::fs::read_to_string(data.join(name))
            .unwrap_or_else(|e| panic!("tests/data/{name}: {e}"));
        assert!(text.lines().count() >= 10, "tests/data/{name} is too short");
    }
}

/// The README opens with its title and one line, then the two commands, one per line, in a
/// fenced block (the project's rule since issue 27; before, the block came first).
#[test]
fn the_readme_opens_with_its_title_one_line_and_the_two_commands() {
    let readme =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let lines: Vec<&str> = readme.lines().take(8).collect();
    assert!(lines[0].starts_with("# fop"), "the title first: {lines:?}");
    assert_eq!(lines[1], "", "{lines:?}");
    assert!(
        !lines[2].is_empty() && !lines[2].starts_with('#') && !lines[2].starts_with('`'),
        "one line of text under the title: {lines:?}"
    );
    assert_eq!(
        lines[3..],
        [
            "",
            "```sh",
            "cargo run --release -p fopd -- demo",
            "cargo test --workspace --release",
            "```"
        ]
    );
}

/// Every repository path the README names (in its commands and its text) exists in the
/// clone; a `*` in a name matches at least one file.
#[test]
fn every_path_the_readme_names_exists() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let prefixes = [
        "examples/",
        "tests/data",
        "docs/",
        "scripts/",
        "crates/",
        ".ci/",
    ];
    let mut checked = 0;
    for word in readme.split(|c: char| c.is_whitespace() || "`()[]|,;:".contains(c)) {
        let word = word.trim_end_matches('.');
        if !prefixes.iter().any(|p| word.starts_with(p)) {
            continue;
        }
        checked += 1;
        if let Some((dir, pattern)) = word.rsplit_once("/*") {
            let found = std::fs::read_dir(root.join(dir))
                .unwrap_or_else(|e| panic!("README names {word}: {e}"))
                .flatten()
                .any(|e| e.file_name().to_string_lossy().ends_with(pattern));
            assert!(found, "README names {word}, which matches no file");
        } else {
            assert!(
                root.join(word).exists(),
                "README names {word}, which is not in the clone"
            );
        }
    }
    assert!(checked >= 20, "only {checked} paths found in the README");
}
