//! Gives the shared library the soname `libfop.so.0`, the name scripts/install-c.sh installs
//! it under, so programs linked against the installed library find it by that name.

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if os == "linux" {
        println!("cargo:rustc-cdylib-link-arg=-Wl,-soname,libfop.so.0");
    }
}
