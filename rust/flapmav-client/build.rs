//! Generates the dm_env_rpc v1 messages and client from the protocol's descriptors, read
//! from the installed `dm_env_rpc` Python package (the server's own dependency, so client
//! and server speak the same release). No `.proto` is copied into this repository and no
//! `protoc` is needed: the descriptors are compiled with `tonic-prost-build`.
//!
//! The Python is `$FLAPMAV_PYTHON`, else the repository's `.venv/bin/python`, else `python3`.

use prost::Message;
use std::path::PathBuf;
use std::process::Command;

/// Prints the FileDescriptorSet of dm_env_rpc.proto and its imports, in dependency order.
const DESCRIPTORS: &str = r#"
import sys
from google.protobuf import descriptor_pb2
from dm_env_rpc.v1 import dm_env_rpc_pb2
out, seen = descriptor_pb2.FileDescriptorSet(), set()
def add(d):
    if d.name not in seen:
        seen.add(d.name)
        for dep in d.dependencies:
            add(dep)
        d.CopyToProto(out.file.add())
add(dm_env_rpc_pb2.DESCRIPTOR)
sys.stdout.buffer.write(out.SerializeToString())
"#;

fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("FLAPMAV_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../.venv/bin/python");
    if venv.exists() {
        venv
    } else {
        PathBuf::from("python3")
    }
}

fn main() {
    println!("cargo:rerun-if-env-changed=FLAPMAV_PYTHON");
    println!("cargo:rerun-if-changed=build.rs");
    let python = python();
    let out = Command::new(&python)
        .arg("-c")
        .arg(DESCRIPTORS)
        .output()
        .unwrap_or_else(|e| panic!("could not run {} to read dm_env_rpc's descriptors: {e}", python.display()));
    assert!(
        out.status.success(),
        "{} could not read dm_env_rpc's descriptors (install the server extra: pip install -e .[server]):\n{}",
        python.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let descriptors = prost_types::FileDescriptorSet::decode(&out.stdout[..]).expect("a FileDescriptorSet");
    tonic_prost_build::configure()
        .build_server(false)
        .compile_fds(descriptors)
        .expect("dm_env_rpc's messages and client");
}
