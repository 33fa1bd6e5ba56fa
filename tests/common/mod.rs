//! Shared by the end-to-end tests: run the xpdcs binary from the repository root.
#![allow(dead_code)]

use std::process::{Command, Output};

pub fn xpdcs(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xpdcs"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the xpdcs binary runs")
}

pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}
