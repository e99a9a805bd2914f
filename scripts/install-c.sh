#!/usr/bin/env bash
# Builds the C interface of fop (crates/fop-c) and installs the libraries, the headers, the
# CMake package and the pkg-config file into a prefix:
#
#   scripts/install-c.sh --prefix "$HOME/.local"
#
#   PREFIX/include/fop.h, fop.hpp
#   PREFIX/lib/libfop.so.VERSION, libfop.so.0, libfop.so, libfop.a
#   PREFIX/lib/cmake/fop/fopConfig.cmake, fopConfigVersion.cmake   (find_package(fop CONFIG))
#   PREFIX/lib/pkgconfig/fop.pc                                     (pkg-config fop)
#
# Needs the Rust toolchain (cargo), a POSIX shell with sed, and install, ln (coreutils) and strip
# (binutils); not Python, CMake or pkg-config. A program built with fop.pc finds libfop.so
# through the rpath in its Libs; CMake's imported target records the library's path.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."

prefix=""
while [ $# -gt 0 ]; do
  case "$1" in
    --prefix) prefix="$2"; shift 2 ;;
    --prefix=*) prefix="${1#--prefix=}"; shift ;;
    -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
    *) echo "install-c.sh: unknown argument $1 (use --prefix DIR)" >&2; exit 2 ;;
  esac
done
if [ -z "$prefix" ]; then
  echo "install-c.sh: --prefix DIR is required" >&2
  exit 2
fi
mkdir -p "$prefix"
prefix="$(cd "$prefix" && pwd)"

version="$(sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -1)"
major="${version%%.*}"
rest="${version#*.}"
minor="${rest%%.*}"
soversion="$major"

echo "install-c.sh: building fop-c $version (release, recycling allocator)"
cargo build --release --locked -p fop-c --features global-allocator
# The system libraries a static link needs, as rustc reports them.
native="$(cargo rustc --release --locked -p fop-c --features global-allocator --lib \
  --crate-type staticlib -- --print native-static-libs 2>&1 \
  | sed -n 's/.*native-static-libs: //p' | tail -1)"
if [ -z "$native" ]; then
  native="-lgcc_s -lutil -lrt -lpthread -lm -ldl -lc"
fi
# For CMake: the same list without -l, separated by semicolons.
native_cmake="$(printf '%s\n' $native | sed -n 's/^-l//p' | tr '\n' ';' | sed 's/;$//')"

# The target directory (CARGO_TARGET_DIR, build.target-dir or target/), from cargo itself.
target_dir="$(cargo metadata --format-version 1 --no-deps \
  | sed -n 's/.*"target_directory":"\([^"]*\)".*/\1/p')"
if [ -z "$target_dir" ] || [ ! -d "$target_dir" ]; then
  echo "install-c.sh: cannot find cargo's target directory" >&2
  exit 1
fi
target="$target_dir/release"
mkdir -p "$prefix/include" "$prefix/lib/cmake/fop" "$prefix/lib/pkgconfig"
install -m 644 crates/fop-c/include/fop.h crates/fop-c/include/fop.hpp "$prefix/include/"
install -m 755 "$target/libfop_c.so" "$prefix/lib/libfop.so.$version"
install -m 644 "$target/libfop_c.a" "$prefix/lib/libfop.a"
# Debug info stays in the build tree; the installed libraries are stripped of it.
strip --strip-debug "$prefix/lib/libfop.so.$version" "$prefix/lib/libfop.a"
ln -sf "libfop.so.$version" "$prefix/lib/libfop.so.$soversion"
ln -sf "libfop.so.$soversion" "$prefix/lib/libfop.so"

subst() {
  sed -e "s|@VERSION@|$version|g" -e "s|@VERSION_MAJOR@|$major|g" \
      -e "s|@VERSION_MINOR@|$minor|g" -e "s|@SOVERSION@|$soversion|g" \
      -e "s|@PREFIX@|$prefix|g" -e "s|@NATIVE_LIBS@|$native|g" \
      -e "s|@NATIVE_LIBS_CMAKE@|$native_cmake|g" "$1" > "$2"
}
subst crates/fop-c/cmake/fopConfig.cmake.in "$prefix/lib/cmake/fop/fopConfig.cmake"
subst crates/fop-c/cmake/fopConfigVersion.cmake.in "$prefix/lib/cmake/fop/fopConfigVersion.cmake"
subst crates/fop-c/cmake/fop.pc.in "$prefix/lib/pkgconfig/fop.pc"

echo "install-c.sh: installed fop $version into $prefix"
echo "  CMake:      find_package(fop CONFIG) with CMAKE_PREFIX_PATH=$prefix; target fop::fop"
echo "  pkg-config: PKG_CONFIG_PATH=$prefix/lib/pkgconfig pkg-config --cflags --libs fop"
