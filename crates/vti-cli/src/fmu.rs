//! `vti fmu`: writes the wheel FMUs (FMI 3.0 and 2.0) around the vti-fmu binary.

use crate::cli::FmuArgs;
use anyhow::{bail, Context, Result};
use std::path::PathBuf;

/// The file name cargo gives the vti-fmu binary.
const LIBRARY: &str = "libvti_fmu.so";

/// The binary to pack: `--library`, else the one beside this executable.
fn library(args: &FmuArgs) -> Result<PathBuf> {
    if let Some(p) = &args.library {
        return Ok(p.clone());
    }
    let exe = std::env::current_exe().context("where is this vti executable")?;
    let dir = exe.parent().context("the vti executable has no folder")?;
    let path = dir.join(LIBRARY);
    if !path.is_file() {
        bail!("no {LIBRARY} beside {}: build it with `cargo build --release -p vti-fmu` (or pass --library PATH)", exe.display());
    }
    Ok(path)
}

pub fn run(args: &FmuArgs) -> Result<()> {
    let lib = library(args)?;
    let [fmi3, fmi2] = vti_fmu::write_fmus(&args.out, &lib)?;
    println!("wrote {} (FMI 3.0) and {} (FMI 2.0), co-simulation, from {}", fmi3.display(), fmi2.display(), lib.display());
    println!("each instance is one wheel of a running daemon: start it first (vti serve), then import the FMU");
    Ok(())
}
