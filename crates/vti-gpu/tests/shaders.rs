//! Shader checks that need no GPU: every stage parses and validates with naga (all failures
//! reported at once), and every Rust mirror struct has the size and field offsets of its WGSL
//! struct.

use vti_gpu::{layout, stage_source, STAGES};

fn module(name: &str, src: &str) -> Result<(naga::Module, naga::valid::ModuleInfo), String> {
    // The stage is compiled with common.wgsl in front: errors are rendered against that same
    // text, so their line numbers are the compiled ones (common.wgsl's lines first).
    let full = stage_source(src);
    let module = naga::front::wgsl::parse_str(&full).map_err(|e| format!("{name}: parse: {}", e.emit_to_string(&full)))?;
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::empty())
        .validate(&module)
        .map_err(|e| format!("{name}: validate: {e:?}"))?;
    Ok((module, info))
}

#[test]
fn every_stage_parses_and_validates() {
    let failures: Vec<String> = STAGES.iter().filter_map(|(name, src)| module(name, src).err()).collect();
    assert!(failures.is_empty(), "{} shader(s) failed:\n{}", failures.len(), failures.join("\n"));
    // Each stage is a compute shader with one `main` entry point.
    for (name, src) in STAGES {
        let (m, _) = module(name, src).unwrap();
        assert_eq!(m.entry_points.len(), 1, "{name}");
        assert_eq!(m.entry_points[0].name, "main", "{name}");
        assert_eq!(m.entry_points[0].stage, naga::ShaderStage::Compute, "{name}");
    }
}

#[test]
fn every_shader_file_is_a_stage_the_backend_runs() {
    // No kernel on disk that the backend never compiles, and none compiled that is not there.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shaders");
    let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".wgsl") && n != "common.wgsl")
        .collect();
    on_disk.sort();
    let mut stages: Vec<String> = STAGES.iter().map(|(n, _)| n.to_string()).collect();
    stages.sort();
    assert_eq!(on_disk, stages, "shaders/ and vti_gpu::STAGES disagree");
}

#[test]
fn rust_mirrors_match_wgsl_struct_layouts() {
    let (m, _) = module(STAGES[0].0, STAGES[0].1).unwrap();
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(m.to_ctx()).unwrap();
    for (name, size, fields) in layout::mirrors() {
        let (handle, ty) = m
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("WGSL struct {name} not found"));
        let naga::TypeInner::Struct { members, span } = &ty.inner else { panic!("{name} is not a struct") };
        assert_eq!(*span as usize, size, "{name}: WGSL size {span}, Rust {size}");
        assert_eq!(layouter[handle].size as usize, size, "{name}");
        assert_eq!(members.len(), fields.len(), "{name}: member count");
        for (member, (field, offset)) in members.iter().zip(&fields) {
            assert_eq!(member.name.as_deref(), Some(*field), "{name}: field order");
            assert_eq!(member.offset as usize, *offset, "{name}.{field}: WGSL offset {}, Rust {offset}", member.offset);
        }
    }
}
