//! The committed header `include/fop.h` is exactly what cbindgen generates from the crate
//! now. `FOP_C_BLESS=1 cargo test -p fop-c --test header` rewrites it;
//! `FOP_C_HEADER_OUT=FILE` writes the generated header to FILE as well (scripts/c-package-test.sh
//! diffs it against the committed one).

use std::path::PathBuf;

#[test]
fn committed_header_matches_cbindgen() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let bindings = cbindgen::Builder::new()
        .with_crate(&dir)
        .with_config(config)
        .generate()
        .expect("cbindgen generates the header");
    let mut generated = Vec::new();
    bindings.write(&mut generated);
    let generated = String::from_utf8(generated).expect("UTF-8 header");
    if let Some(out) = std::env::var_os("FOP_C_HEADER_OUT") {
        std::fs::write(&out, &generated).expect("write FOP_C_HEADER_OUT");
    }
    let path = dir.join("include/fop.h");
    if std::env::var_os("FOP_C_BLESS").is_some() {
        std::fs::write(&path, &generated).expect("write include/fop.h");
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    if committed != generated {
        let first = committed
            .lines()
            .zip(generated.lines())
            .position(|(a, b)| a != b)
            .unwrap_or(committed.lines().count().min(generated.lines().count()));
        panic!(
            "include/fop.h differs from cbindgen's output (first at line {}): regenerate with \
             FOP_C_BLESS=1 cargo test --release -p fop-c --test header",
            first + 1
        );
    }
}
