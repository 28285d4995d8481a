// Generates the wire messages from the one source of truth, ../../proto, with a vendored protoc.
//
// The target folder may be shared across clones (the Makefile's default), so nothing here may tie the
// output to one clone:
// - paths are read at run time (`std::env::var`), never with `env!`: `env!` fixes them when the build
//   script is compiled, and cargo reuses a build script compiled in another (possibly deleted) clone;
// - the proto is watched by a path relative to the package root, so cargo checks this clone's file,
//   not the one of the clone that ran the script last;
// - QPREDUND_PROTO_SHA256 (set by the project's tests and benchmarks to the proto's digest) re-runs the
//   script whenever the schema differs from the last run's, whatever the files' modification times.
use std::path::PathBuf;

const PROTO: &str = "../../proto/qpredund/v1/controller.proto";

fn main() {
    let manifest_dir = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    let root = PathBuf::from(&manifest_dir).join("../../proto");
    let proto = PathBuf::from(&manifest_dir).join(PROTO);
    println!("cargo:rerun-if-changed={PROTO}");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=QPREDUND_PROTO_SHA256");
    let protoc = protoc_bin_vendored::protoc_bin_path().expect("vendored protoc");
    let mut config = prost_build::Config::new();
    config.protoc_executable(protoc);
    config
        .compile_protos(&[proto], &[root])
        .expect("compile controller.proto");
}
