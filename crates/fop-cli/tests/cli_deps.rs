//! Issue 19 failure 9: `fop` linked the daemon (and through it iceoryx2, the WebSocket
//! server, …) only for `replay`. The resolved dependency graph of the workspace (Cargo.lock)
//! must not reach the daemon, iceoryx2 or a WebSocket server from fop-cli, its own
//! dev-dependencies included: what `cargo tree -p fop-cli` shows. (The lock file lists a
//! workspace crate's dev-dependencies with its dependencies; they are not part of the graph
//! of a crate that depends on it, so for workspace crates only their manifest's
//! `[dependencies]` are followed.)

use std::collections::{BTreeSet, HashMap};

#[test]
fn fop_cli_reaches_neither_iceoryx2_nor_a_websocket_server() {
    let lock = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../Cargo.lock"),
    )
    .unwrap();
    let doc: toml::Table = toml::from_str(&lock).unwrap();
    let mut deps: HashMap<String, Vec<String>> = HashMap::new();
    for p in doc["package"].as_array().unwrap() {
        let name = p["name"].as_str().unwrap().to_string();
        let d: Vec<String> = p
            .get("dependencies")
            .and_then(|d| d.as_array())
            .map(|a| {
                a.iter()
                    // "name" or "name version" or "name version (source)".
                    .map(|x| x.as_str().unwrap().split(' ').next().unwrap().to_string())
                    .collect()
            })
            .unwrap_or_default();
        deps.entry(name).or_default().extend(d);
    }
    // The normal dependencies of a workspace crate, from its manifest.
    let crates = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let normal = |name: &str| -> Option<BTreeSet<String>> {
        let text = std::fs::read_to_string(crates.join(name).join("Cargo.toml")).ok()?;
        let m: toml::Table = toml::from_str(&text).unwrap();
        Some(
            m.get("dependencies")
                .and_then(|d| d.as_table())
                .map(|t| t.keys().cloned().collect())
                .unwrap_or_default(),
        )
    };
    let mut seen = BTreeSet::new();
    let mut todo = vec!["fop-cli".to_string()];
    while let Some(n) = todo.pop() {
        if !seen.insert(n.clone()) {
            continue;
        }
        let all = deps.get(&n).cloned().unwrap_or_default();
        let followed: Vec<String> = match normal(&n) {
            Some(keep) if n != "fop-cli" => all.into_iter().filter(|d| keep.contains(d)).collect(),
            _ => all,
        };
        todo.extend(followed);
    }
    assert!(seen.contains("fop-log"), "the CLI reads logs with fop-log");
    let forbidden: Vec<&String> = seen
        .iter()
        .filter(|n| {
            n.starts_with("iceoryx2")
                || matches!(
                    n.as_str(),
                    "fopd" | "tungstenite" | "tokio-tungstenite" | "tokio"
                )
        })
        .collect();
    assert!(forbidden.is_empty(), "fop-cli reaches {forbidden:?}");
}
