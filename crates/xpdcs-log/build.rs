//! Compiles `proto/xpdcs.proto` into Rust types (prost) and into the descriptor set the log
//! embeds as each channel's protobuf schema, with the file's comments as source info.

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("cargo:rerun-if-changed=proto");
    let mut compiler = protox::Compiler::new(["proto"])?;
    compiler
        .include_source_info(true)
        .include_imports(true)
        .open_file("xpdcs.proto")?;
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    std::fs::write(
        out.join("xpdcs.descriptors.bin"),
        compiler.encode_file_descriptor_set(),
    )?;
    let descriptors = compiler.file_descriptor_set();
    prost_build::Config::new()
        // The same types write the JSON encoding, and read summaries in: strict in both ways,
        // so that a field the .proto lacks is an error, not a silent loss.
        .type_attribute(
            ".xpdcs",
            "#[derive(serde::Serialize, serde::Deserialize)] #[serde(default, deny_unknown_fields)]",
        )
        .out_dir(&out)
        .compile_fds(descriptors)?;
    Ok(())
}
