// Generates the wire messages from the one source of truth, ../../proto, with a vendored protoc.
//
// Paths are read at run time (`std::env::var`), never with `env!`: `env!` fixes them when the build
// script is compiled, and with a target folder shared across clones cargo may reuse a build script
// compiled in another (possibly deleted) clone.
use std::path::PathBuf;

fn main() {
    let manifest_dir = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    let root = PathBuf::from(manifest_dir).join("../../proto");
    let proto = root.join("qpredund/v1/controller.proto");
    println!("cargo:rerun-if-changed={}", proto.display());
    println!("cargo:rerun-if-changed=build.rs");
    let protoc = protoc_bin_vendored::protoc_bin_path().expect("vendored protoc");
    let mut config = prost_build::Config::new();
    config.protoc_executable(protoc);
    config
        .compile_protos(&[proto], &[root])
        .expect("compile controller.proto");
}
