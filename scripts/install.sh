#!/usr/bin/env bash
# Installs dlsm into a prefix, as any C library is installed:
#   lib/libdlsm.so.A.M.P, lib/libdlsm.so.A -> it, lib/libdlsm.so -> libdlsm.so.A   (SONAME libdlsm.so.A,
#                                                    A = the C ABI version, M.P = the crate's minor.patch)
#   lib/libdlsm.a                                    (the static library)
#   include/dlsm.h
#   lib/pkgconfig/dlsm.pc                            (pkg-config --cflags --libs dlsm)
#   lib/cmake/dlsm/dlsmConfig.cmake, dlsmConfigVersion.cmake   (find_package(dlsm CONFIG) -> dlsm::dlsm)
#   share/dlsm/fortran/dlsm.f90                      (the Fortran module source, compiled by the host)
# The installed libraries carry no debug information (strip); the pkg-config file and the CMake
# package compute every path from their own location, so a prefix may be moved or packaged.
#
# usage: scripts/install.sh [--prefix DIR] [--from DIR]   (from any folder; relative paths are
#        taken from the folder it is called in)
#   --prefix DIR  where to install (default /usr/local); DESTDIR is honoured for staging
#   --from DIR    install the libdlsm.so and libdlsm.a already built in DIR instead of running
#                 `cargo build --release --lib` first (the tests install from their own build)
#
# Why a script and not cargo-c (`cargo cinstall`), the tool Rust C libraries use: Debian 12's
# cargo-c (0.9.14, built with cargo 0.66) cannot read this crate's Cargo.lock (version 4), and
# `cargo install cargo-c` compiles cargo itself (not done after 25 minutes on a shared 2-core
# machine), where this script takes a second (docs/install.md has the measurements).
set -euo pipefail

prefix=/usr/local
from=""
while [ $# -gt 0 ]; do
  case "$1" in
    --prefix) prefix="$2"; shift 2 ;;
    --prefix=*) prefix="${1#--prefix=}"; shift ;;
    --from) from="$2"; shift 2 ;;
    --from=*) from="${1#--from=}"; shift ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "install.sh: unknown argument '$1' (try --help)" >&2; exit 2 ;;
  esac
done
# Relative paths are the caller's; then work from the repository root (this script's parent).
case "$prefix" in /*) ;; *) prefix="$PWD/$prefix" ;; esac
case "$from" in ""|/*) ;; *) from="$PWD/$from" ;; esac
cd "$(dirname "$0")/.."

if [ -z "$from" ]; then
  cargo build --release --lib
  from=target/release
fi
for f in libdlsm.so libdlsm.a; do
  [ -f "$from/$f" ] || { echo "install.sh: $from/$f not found" >&2; exit 1; }
done

abi=$(sed -n 's/^pub const DLSM_ABI_VERSION: u32 = \([0-9]*\);.*/\1/p' src/capi/common.rs)
version=$(sed -n 's/^version = "\([0-9.]*\)"$/\1/p' Cargo.toml | head -1)
[ -n "$abi" ] && [ -n "$version" ] || { echo "install.sh: ABI or crate version not found" >&2; exit 1; }
minor_patch="${version#*.}"
real="libdlsm.so.$abi.$minor_patch"
soname="libdlsm.so.$abi"
if ! readelf -d "$from/libdlsm.so" | grep -q "SONAME.*\[$soname\]"; then
  echo "install.sh: $from/libdlsm.so lacks the SONAME $soname (built before build.rs set it?)" >&2
  exit 1
fi

root="${DESTDIR:-}$prefix"
lib="$root/lib"
mkdir -p "$lib/pkgconfig" "$lib/cmake/dlsm" "$root/include" "$root/share/dlsm/fortran"

# The libraries without debug information: the shared one keeps only its dynamic symbols, the
# static one its symbol tables (a static library needs them to link).
rm -f "$lib/libdlsm.so" "$lib/$soname" "$lib/$real"
strip --strip-unneeded -o "$lib/$real" "$from/libdlsm.so"
chmod 755 "$lib/$real"
ln -s "$real" "$lib/$soname"
ln -s "$soname" "$lib/libdlsm.so"
strip --strip-debug -o "$lib/libdlsm.a" "$from/libdlsm.a"
chmod 644 "$lib/libdlsm.a"
install -m 644 include/dlsm.h "$root/include/dlsm.h"
install -m 644 fortran/dlsm.f90 "$root/share/dlsm/fortran/dlsm.f90"

# What the Rust standard library inside libdlsm.a needs from the system (the list the tests
# link the C examples with; with glibc >= 2.34 -lm alone suffices).
static_libs="-lgcc_s -lutil -lrt -lpthread -lm -ldl -lc"

cat >"$lib/pkgconfig/dlsm.pc" <<EOF
prefix=\${pcfiledir}/../..
libdir=\${prefix}/lib
includedir=\${prefix}/include
fortrandir=\${prefix}/share/dlsm/fortran

Name: dlsm
Description: Distinct Lattice Spring Method for dynamic brittle fracture (C ABI $abi)
Version: $version
Libs: -L\${libdir} -ldlsm
Libs.private: $static_libs
Cflags: -I\${includedir}
EOF

cat >"$lib/cmake/dlsm/dlsmConfig.cmake" <<EOF
# dlsm's CMake package (written by install.sh). find_package(dlsm CONFIG REQUIRED) gives
#   dlsm::dlsm         the shared library, SONAME $soname, with the include directory
#   dlsm::dlsm_static  the static library libdlsm.a and the system libraries it needs
#   dlsm_FORTRAN_MODULE_SOURCE  the Fortran module source (add it to a Fortran target)
# Every path is computed from this file's location, <prefix>/lib/cmake/dlsm: no build-tree paths.
get_filename_component(_dlsm_prefix "\${CMAKE_CURRENT_LIST_DIR}/../../.." ABSOLUTE)
if(NOT TARGET dlsm::dlsm)
  add_library(dlsm::dlsm SHARED IMPORTED)
  set_target_properties(dlsm::dlsm PROPERTIES
    IMPORTED_LOCATION "\${_dlsm_prefix}/lib/$real"
    IMPORTED_SONAME "$soname"
    INTERFACE_INCLUDE_DIRECTORIES "\${_dlsm_prefix}/include")
endif()
if(NOT TARGET dlsm::dlsm_static)
  add_library(dlsm::dlsm_static STATIC IMPORTED)
  set_target_properties(dlsm::dlsm_static PROPERTIES
    IMPORTED_LOCATION "\${_dlsm_prefix}/lib/libdlsm.a"
    IMPORTED_LINK_INTERFACE_LANGUAGES "C"
    INTERFACE_INCLUDE_DIRECTORIES "\${_dlsm_prefix}/include"
    INTERFACE_LINK_LIBRARIES "gcc_s;util;rt;pthread;m;dl")
endif()
set(dlsm_FORTRAN_MODULE_SOURCE "\${_dlsm_prefix}/share/dlsm/fortran/dlsm.f90")
set(dlsm_ABI_VERSION $abi)
unset(_dlsm_prefix)
EOF

cat >"$lib/cmake/dlsm/dlsmConfigVersion.cmake" <<EOF
# dlsm $version (written by install.sh): a request is met by the same major version and, while
# the major version is 0, the same minor version, at or above the version asked for.
set(PACKAGE_VERSION "$version")
set(PACKAGE_VERSION_COMPATIBLE FALSE)
if(NOT PACKAGE_FIND_VERSION VERSION_GREATER PACKAGE_VERSION
   AND "\${PACKAGE_FIND_VERSION_MAJOR}" STREQUAL "${version%%.*}"
   AND (NOT "${version%%.*}" STREQUAL "0" OR "\${PACKAGE_FIND_VERSION_MINOR}" STREQUAL "${minor_patch%%.*}"))
  set(PACKAGE_VERSION_COMPATIBLE TRUE)
endif()
if(PACKAGE_FIND_VERSION STREQUAL PACKAGE_VERSION)
  set(PACKAGE_VERSION_EXACT TRUE)
endif()
# A 64-bit library: refuse a 32-bit consumer.
if(NOT "\${CMAKE_SIZEOF_VOID_P}" STREQUAL "" AND NOT "\${CMAKE_SIZEOF_VOID_P}" STREQUAL "8")
  set(PACKAGE_VERSION "\${PACKAGE_VERSION} (64-bit)")
  set(PACKAGE_VERSION_UNSUITABLE TRUE)
endif()
EOF

echo "installed dlsm $version (ABI $abi) into $root:"
(cd "$root" && ls -l lib/libdlsm* && echo "include/dlsm.h lib/pkgconfig/dlsm.pc lib/cmake/dlsm/ share/dlsm/fortran/dlsm.f90")
