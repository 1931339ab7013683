//! The README's two commands compile every registry crate once: the features cargo resolves
//! for `cargo run --release` (the `auv-stack` package) and for `cargo test --workspace
//! --release` (every member with its dev-dependencies) agree on every crate both build. A
//! dev-dependency that turns on one more feature of a shared crate (divan's `clap/env`, say)
//! would make the test build compile that crate, and everything above it (zenoh, foxglove),
//! a second time.

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

/// `cargo tree` lines as (crate and version) → the feature sets it is built with.
fn features(args: &[&str]) -> BTreeMap<String, BTreeSet<String>> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["tree", "--locked", "--offline", "--prefix", "none"])
        .args(["--format", "{p}|{f}"])
        .args(args)
        .output()
        .expect("cargo tree runs");
    assert!(
        out.status.success(),
        "cargo tree {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut map: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let Some((package, feats)) = line.split_once('|') else {
            continue;
        };
        // "name v1.2.3", "name v1.2.3 (proc-macro)"; workspace members carry their path.
        let package = package.trim_end_matches(" (*)");
        if package.contains('/') {
            continue;
        }
        let feats = feats.trim_end_matches(" (*)").to_string();
        map.entry(package.to_string()).or_default().insert(feats);
    }
    map
}

#[test]
fn the_test_build_reuses_every_registry_crate_of_the_run_build() {
    let run = features(&["-p", "auv-stack", "-e", "normal,build"]);
    let test = features(&["--workspace", "-e", "normal,build,dev"]);
    assert!(run.len() > 300, "{} crates in the run build", run.len());
    for name in ["zenoh v", "foxglove v", "tokio v", "clap v"] {
        assert!(
            run.keys().any(|k| k.starts_with(name)),
            "no {name} in the run build"
        );
    }
    let differ: Vec<String> = run
        .iter()
        .filter(|(crate_, feats)| test.get(*crate_) != Some(feats))
        .map(|(crate_, feats)| format!("{crate_}: run {feats:?}, test {:?}", test.get(crate_)))
        .collect();
    assert!(
        differ.is_empty(),
        "the test build resolves other features than the run build (align them in Cargo.toml):\n{}",
        differ.join("\n")
    );
}
