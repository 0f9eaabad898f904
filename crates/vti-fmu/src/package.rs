//! Packing the FMUs: `modelDescription.xml` and the binary in a ZIP archive (deflate), as the
//! FMI standard lays them out. The archive is reproducible: fixed dates, fixed order.

use crate::model;
use flate2::write::DeflateEncoder;
use flate2::Compression;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Why the FMUs could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PackageError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path} is not this FMU's binary ({why}): build it with `cargo build --release -p vti-fmu` and pass target/release/libvti_fmu.so")]
    NotTheBinary { path: PathBuf, why: &'static str },
    #[error("{path}: {what} is over the 4 GiB of a ZIP archive without ZIP64")]
    TooLarge { path: PathBuf, what: String },
}

/// The FMI 3.0 platform tuple of this build (`x86_64-linux` on the supported machines).
pub const FMI3_PLATFORM: &str = if cfg!(target_arch = "aarch64") { "aarch64-linux" } else { "x86_64-linux" };
/// The FMI 2.0 platform folder (FMI 2.0 names only 32- and 64-bit x86).
pub const FMI2_PLATFORM: &str = "linux64";

/// The file names `vti fmu` writes.
pub const FMI3_FILE: &str = "vti-wheel.fmu";
pub const FMI2_FILE: &str = "vti-wheel-fmi2.fmu";

/// One file of an archive.
#[derive(Debug)]
pub struct Entry {
    pub name: String,
    pub data: Vec<u8>,
    pub executable: bool,
}

fn u16le(out: &mut Vec<u8>, x: u16) {
    out.extend_from_slice(&x.to_le_bytes());
}

fn u32le(out: &mut Vec<u8>, x: u32) {
    out.extend_from_slice(&x.to_le_bytes());
}

/// A ZIP archive of `entries` (deflate, 1980-01-01 dates, Unix permissions).
pub fn zip(entries: &[Entry], path: &Path) -> Result<Vec<u8>, PackageError> {
    let big = |what: String| PackageError::TooLarge { path: path.to_path_buf(), what };
    let io = |source| PackageError::Io { path: path.to_path_buf(), source };
    let (mut out, mut central) = (Vec::new(), Vec::new());
    const DOS_DATE: u16 = (1 << 5) | 1; // 1980-01-01
    for e in entries {
        let mut enc = DeflateEncoder::new(Vec::new(), Compression::default());
        enc.write_all(&e.data).map_err(io)?;
        let packed = enc.finish().map_err(io)?;
        let crc = crc32fast::hash(&e.data);
        let size = u32::try_from(e.data.len()).map_err(|_| big(e.name.clone()))?;
        let csize = u32::try_from(packed.len()).map_err(|_| big(e.name.clone()))?;
        let offset = u32::try_from(out.len()).map_err(|_| big("the archive".into()))?;
        let name_len = u16::try_from(e.name.len()).map_err(|_| big(format!("the name {}", e.name)))?;
        // The fields both headers share, from "version needed" to the name's length.
        let mut fields = Vec::new();
        for x in [20u16, 0, 8, 0, DOS_DATE] {
            u16le(&mut fields, x);
        }
        for x in [crc, csize, size] {
            u32le(&mut fields, x);
        }
        u16le(&mut fields, name_len);
        u16le(&mut fields, 0); // extra field length
        u32le(&mut out, 0x0403_4b50);
        out.extend_from_slice(&fields);
        out.extend_from_slice(e.name.as_bytes());
        out.extend_from_slice(&packed);
        u32le(&mut central, 0x0201_4b50);
        u16le(&mut central, (3 << 8) | 20); // made by: Unix, ZIP 2.0
        central.extend_from_slice(&fields);
        for x in [0u16, 0, 0] {
            u16le(&mut central, x); // comment length, disk, internal attributes
        }
        let mode: u32 = if e.executable { 0o100755 } else { 0o100644 };
        u32le(&mut central, mode << 16);
        u32le(&mut central, offset);
        central.extend_from_slice(e.name.as_bytes());
    }
    let cd_offset = u32::try_from(out.len()).map_err(|_| big("the archive".into()))?;
    let cd_size = u32::try_from(central.len()).map_err(|_| big("the directory".into()))?;
    let n = u16::try_from(entries.len()).map_err(|_| big("the number of files".into()))?;
    out.extend_from_slice(&central);
    u32le(&mut out, 0x0605_4b50);
    for x in [0u16, 0, n, n] {
        u16le(&mut out, x);
    }
    u32le(&mut out, cd_size);
    u32le(&mut out, cd_offset);
    u16le(&mut out, 0);
    Ok(out)
}

/// Checks that `bytes` is an ELF shared object exporting both FMI APIs.
fn check_binary(bytes: &[u8], path: &Path) -> Result<(), PackageError> {
    let not = |why| Err(PackageError::NotTheBinary { path: path.to_path_buf(), why });
    if !bytes.starts_with(b"\x7fELF") {
        return not("not an ELF file");
    }
    for symbol in [&b"fmi3DoStep\0"[..], b"fmi2DoStep\0", b"fmi3InstantiateCoSimulation\0"] {
        if !bytes.windows(symbol.len()).any(|w| w == symbol) {
            return not("it does not export the FMI functions");
        }
    }
    Ok(())
}

/// Writes `vti-wheel.fmu` (FMI 3.0) and `vti-wheel-fmi2.fmu` (FMI 2.0) into `out` with the
/// binary `library` (libvti_fmu.so); returns their paths.
pub fn write_fmus(out: &Path, library: &Path) -> Result<[PathBuf; 2], PackageError> {
    let binary = std::fs::read(library).map_err(|source| PackageError::Io { path: library.to_path_buf(), source })?;
    check_binary(&binary, library)?;
    std::fs::create_dir_all(out).map_err(|source| PackageError::Io { path: out.to_path_buf(), source })?;
    let so = format!("{}.so", model::MODEL_IDENTIFIER);
    let fmus = [
        (FMI3_FILE, model::model_description_fmi3(), FMI3_PLATFORM),
        (FMI2_FILE, model::model_description_fmi2(), FMI2_PLATFORM),
    ];
    let mut paths = Vec::new();
    for (file, description, platform) in fmus {
        let path = out.join(file);
        let entries = [
            Entry { name: "modelDescription.xml".into(), data: description.into_bytes(), executable: false },
            Entry { name: format!("binaries/{platform}/{so}"), data: binary.clone(), executable: true },
        ];
        let bytes = zip(&entries, &path)?;
        std::fs::write(&path, bytes).map_err(|source| PackageError::Io { path: path.clone(), source })?;
        paths.push(path);
    }
    Ok([paths[0].clone(), paths[1].clone()])
}

#[cfg(test)]
mod tests {
    use super::*;
    use flate2::read::DeflateDecoder;
    use std::io::Read;

    fn u16_at(b: &[u8], i: usize) -> usize {
        u16::from_le_bytes([b[i], b[i + 1]]) as usize
    }

    fn u32_at(b: &[u8], i: usize) -> usize {
        u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]) as usize
    }

    /// Reads the archive back through its central directory (as unzip does).
    fn unzip(b: &[u8]) -> Vec<(String, Vec<u8>, u32)> {
        let eocd = b.len() - 22;
        assert_eq!(u32_at(b, eocd), 0x0605_4b50);
        let (n, mut p) = (u16_at(b, eocd + 10), u32_at(b, eocd + 16));
        let mut files = Vec::new();
        for _ in 0..n {
            assert_eq!(u32_at(b, p), 0x0201_4b50);
            let (crc, csize, size) = (u32_at(b, p + 16), u32_at(b, p + 20), u32_at(b, p + 24));
            let name_len = u16_at(b, p + 28);
            let mode = (u32_at(b, p + 38) >> 16) as u32;
            let local = u32_at(b, p + 42);
            let name = String::from_utf8(b[p + 46..p + 46 + name_len].to_vec()).unwrap();
            assert_eq!(u32_at(b, local), 0x0403_4b50);
            let start = local + 30 + u16_at(b, local + 26) + u16_at(b, local + 28);
            let mut data = Vec::new();
            DeflateDecoder::new(&b[start..start + csize]).read_to_end(&mut data).unwrap();
            assert_eq!(data.len(), size);
            assert_eq!(crc32fast::hash(&data) as usize, crc);
            files.push((name, data, mode));
            p += 46 + name_len;
        }
        files
    }

    #[test]
    fn a_zip_reads_back_through_its_central_directory() {
        let entries = [
            Entry { name: "modelDescription.xml".into(), data: model::model_description_fmi3().into_bytes(), executable: false },
            Entry {
                name: "binaries/x/b.so".into(),
                data: (0..100_000u32).map(|i| (i * 7 % 251) as u8).collect(),
                executable: true,
            },
            Entry { name: "empty".into(), data: Vec::new(), executable: false },
        ];
        let bytes = zip(&entries, Path::new("t.fmu")).unwrap();
        let back = unzip(&bytes);
        assert_eq!(back.len(), 3);
        for (e, (name, data, mode)) in entries.iter().zip(&back) {
            assert_eq!(&e.name, name);
            assert_eq!(&e.data, data);
            assert_eq!(*mode, if e.executable { 0o100755 } else { 0o100644 });
        }
        assert_eq!(zip(&entries, Path::new("t.fmu")).unwrap(), bytes, "reproducible");
    }

    #[test]
    fn a_file_that_is_not_the_binary_is_refused_with_the_reason() {
        let dir = std::env::temp_dir().join(format!("vti-fmu-pkg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fake = dir.join("libfake.so");
        std::fs::write(&fake, b"\x7fELF not an fmu").unwrap();
        let e = write_fmus(&dir, &fake).unwrap_err().to_string();
        assert!(e.contains("libfake.so") && e.contains("FMI functions"), "{e}");
        std::fs::write(&fake, b"#!/bin/sh").unwrap();
        assert!(write_fmus(&dir, &fake).unwrap_err().to_string().contains("not an ELF"));
        let e = write_fmus(&dir, &dir.join("missing.so")).unwrap_err().to_string();
        assert!(e.contains("missing.so"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
