//! Every "PHYSICS.md §N" citation in the repository resolves to a section of docs/PHYSICS.md,
//! so a reader can check where a reference value comes from.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Files that may cite the physics page: sources, docs, configs, scripts.
fn cited_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let p = entry.path();
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if p.is_dir() {
            if !matches!(name.as_str(), "target" | ".git" | "out" | "data") {
                cited_files(&p, out);
            }
        } else if ["rs", "md", "toml", "sh", "py", "wgsl"].iter().any(|e| name.ends_with(&format!(".{e}"))) {
            out.push(p);
        }
    }
}

/// The section numbers cited after "PHYSICS.md §".
fn citations(text: &str) -> Vec<String> {
    let mut v = Vec::new();
    for (at, _) in text.match_indices("PHYSICS.md §") {
        let rest = &text[at + "PHYSICS.md §".len()..];
        let n: String = rest.chars().take_while(|c| c.is_ascii_digit() || *c == '.').collect();
        let n = n.trim_end_matches('.').to_string();
        if !n.is_empty() {
            v.push(n);
        }
    }
    v
}

#[test]
fn every_physics_citation_names_a_section_of_docs_physics_md() {
    let doc = std::fs::read_to_string(root().join("docs/PHYSICS.md")).unwrap();
    let sections: Vec<String> = doc
        .lines()
        .filter(|l| l.starts_with("## ") || l.starts_with("### "))
        .filter_map(|l| l.split_whitespace().nth(1).map(|n| n.trim_end_matches('.').to_string()))
        .collect();
    assert!(sections.contains(&"2.4".to_string()) && sections.contains(&"5".to_string()), "{sections:?}");
    let mut files = Vec::new();
    for d in ["crates", "docs", "config", "scripts", "shaders", "tests", "examples"] {
        if root().join(d).is_dir() {
            cited_files(&root().join(d), &mut files);
        }
    }
    files.extend(["README.md", "BENCHMARKS.md"].map(|f| root().join(f)));
    let (mut checked, mut broken) = (0, Vec::new());
    for f in &files {
        let Ok(text) = std::fs::read_to_string(f) else { continue };
        for n in citations(&text) {
            checked += 1;
            if !sections.contains(&n) {
                broken.push(format!("{}: §{n}", f.strip_prefix(root()).unwrap_or(f).display()));
            }
        }
    }
    assert!(checked >= 20, "only {checked} citations found: is the scan looking in the right places?");
    assert!(broken.is_empty(), "citations of sections docs/PHYSICS.md does not have: {broken:?}");
}

#[test]
fn the_citation_scanner_reads_section_numbers() {
    assert_eq!(citations("see PHYSICS.md §2.4, and PHYSICS.md §3. Also PHYSICS.md §x"), ["2.4", "3"]);
}
