//! ARCHITECTURE.md's crate graph is the real one: the block between its `crate-graph` markers
//! lists every workspace crate with its folder and its workspace dependencies, and must equal
//! what `cargo metadata` reads from the manifests; the design card's rules hold (crates only
//! in the top-level folders, the tuner never reaches wgpu, rerun only in egi-viz, the binary on
//! top).

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

const FOLDERS: [&str; 6] = ["kernels", "host", "tuner", "datasets", "viz", "tests"];

fn metadata() -> serde_json::Value {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("repo root");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        // this platform's resolve only: the others' crates (android, windows) are not downloaded
        .args([
            "metadata",
            "--format-version",
            "1",
            "--offline",
            "--locked",
            "--filter-platform",
            host_triple().as_str(),
        ])
        .current_dir(repo)
        .output()
        .expect("run cargo metadata");
    assert!(out.status.success(), "cargo metadata: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("cargo metadata JSON")
}

fn host_triple() -> String {
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let out = Command::new(rustc).arg("-vV").output().expect("rustc -vV");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .find_map(|l| l.strip_prefix("host: ").map(str::to_string))
        .expect("rustc -vV names the host")
}

/// (crate → (folder, workspace dependencies)) as written in ARCHITECTURE.md.
fn documented() -> BTreeMap<String, (String, BTreeSet<String>)> {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("repo root");
    let text = std::fs::read_to_string(repo.join("ARCHITECTURE.md")).expect("ARCHITECTURE.md");
    let start = text.find("<!-- crate-graph -->").expect("ARCHITECTURE.md has a <!-- crate-graph --> block");
    let end = text.find("<!-- /crate-graph -->").expect("the block ends with <!-- /crate-graph -->");
    let mut out = BTreeMap::new();
    for line in text[start..end].lines().filter_map(|l| l.trim().strip_prefix("- ")) {
        // `egi-host (host/) ← egi-kernels, egi-datasets`
        let line = line.trim().trim_matches('`');
        let (lhs, rhs) = line.split_once('←').expect("a ← line");
        let (name, folder) = lhs.trim().split_once(" (").expect("crate (folder)");
        let folder = folder.trim_end_matches(')').trim_end_matches('/');
        let deps = rhs.split(',').map(|d| d.trim().to_string()).filter(|d| !d.is_empty()).collect();
        out.insert(name.to_string(), (folder.to_string(), deps));
    }
    out
}

#[test]
fn the_documented_crate_graph_is_the_manifests_graph() {
    let m = metadata();
    let root = m["workspace_root"].as_str().unwrap().to_string();
    let members: BTreeSet<String> =
        m["workspace_members"].as_array().unwrap().iter().map(|v| v.as_str().unwrap().to_string()).collect();
    let pkgs: Vec<&serde_json::Value> =
        m["packages"].as_array().unwrap().iter().filter(|p| members.contains(p["id"].as_str().unwrap())).collect();
    let names: BTreeSet<String> = pkgs.iter().map(|p| p["name"].as_str().unwrap().to_string()).collect();
    let mut real = BTreeMap::new();
    for p in &pkgs {
        let name = p["name"].as_str().unwrap().to_string();
        let dir = Path::new(p["manifest_path"].as_str().unwrap())
            .parent()
            .unwrap()
            .strip_prefix(&root)
            .unwrap()
            .display()
            .to_string();
        let deps: BTreeSet<String> = p["dependencies"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| d["kind"].is_null() && names.contains(d["name"].as_str().unwrap()))
            .map(|d| d["name"].as_str().unwrap().to_string())
            .collect();
        assert!(
            FOLDERS.iter().any(|f| dir == *f || dir.starts_with(&format!("{f}/"))),
            "{name} lives in {dir}, outside the design card's top-level folders {FOLDERS:?}"
        );
        real.insert(name, (dir, deps));
    }
    let doc = documented();
    for (name, (dir, deps)) in &real {
        let Some((ddir, ddeps)) = doc.get(name) else {
            panic!("ARCHITECTURE.md's crate graph lacks {name} ({dir}/ ← {deps:?})")
        };
        assert_eq!(ddir, dir, "{name}: documented in {ddir}/, lives in {dir}/");
        assert_eq!(ddeps, deps, "{name}: documented dependencies differ from its Cargo.toml");
    }
    for name in doc.keys() {
        assert!(real.contains_key(name), "ARCHITECTURE.md lists {name}, which is no workspace crate");
    }
}

#[test]
fn the_tuner_never_reaches_wgpu_and_only_viz_reaches_rerun() {
    let m = metadata();
    let nodes = m["resolve"]["nodes"].as_array().unwrap();
    let deps: BTreeMap<String, Vec<String>> = nodes
        .iter()
        .map(|n| {
            (
                n["id"].as_str().unwrap().to_string(),
                n["deps"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .filter(|d| d["dep_kinds"].as_array().unwrap().iter().any(|k| k["kind"].is_null()))
                    .map(|d| d["pkg"].as_str().unwrap().to_string())
                    .collect(),
            )
        })
        .collect();
    let id_of = |name: &str| -> String {
        m["packages"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["name"] == name)
            .map(|p| p["id"].as_str().unwrap().to_string())
            .unwrap_or_else(|| panic!("no package {name}"))
    };
    let name_of = |id: &str| -> String {
        m["packages"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["id"] == id)
            .map(|p| p["name"].as_str().unwrap().to_string())
            .unwrap()
    };
    let closure = |from: &str| -> BTreeSet<String> {
        let mut seen = BTreeSet::new();
        let mut stack = vec![id_of(from)];
        while let Some(id) = stack.pop() {
            if seen.insert(id.clone()) {
                stack.extend(deps.get(&id).cloned().unwrap_or_default());
            }
        }
        seen.iter().map(|id| name_of(id)).collect()
    };
    assert!(!closure("egi-tuner").contains("wgpu"), "egi-tuner reaches wgpu");
    let members: Vec<String> =
        m["workspace_members"].as_array().unwrap().iter().map(|v| name_of(v.as_str().unwrap())).collect();
    for name in &members {
        let c = closure(name);
        let allowed = name == "egi-viz" || c.contains("egi-viz");
        assert!(!c.contains("rerun") || allowed, "{name} reaches rerun without going through egi-viz");
    }
    // the binary is on top: no workspace crate depends on it
    for name in &members {
        if name != "egi-cli" {
            assert!(!closure(name).contains("egi-cli"), "{name} depends on the binary");
        }
    }
}
