//! The module graph of each crate (`src/`, `crates/facl-core/src/`) has no cycles, between
//! top-level modules (`crate::X`) nor between the files of one module (`super::x`,
//! `crate::top::x`): each module builds only on modules below it, so a reader can take them
//! bottom up. The engine crate depends on nothing of the layers above it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

type Graph = BTreeMap<String, BTreeSet<String>>;

/// `module.rs` or `module/mod.rs` → `module`; the text before `#[cfg(test)]`, whose tests may
/// reach anywhere.
fn sources(root: &Path, dir: &Path, out: &mut Vec<(Vec<String>, String)>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            sources(root, &path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let relative = path.strip_prefix(root).unwrap().with_extension("");
            let mut parts: Vec<String> = relative
                .iter()
                .map(|p| p.to_string_lossy().into_owned())
                .collect();
            if parts.last().is_some_and(|p| p == "mod") {
                parts.pop();
            }
            let text = std::fs::read_to_string(&path).unwrap();
            let code = text.split("#[cfg(test)]").next().unwrap().to_string();
            out.push((parts, code));
        }
    }
}

/// The identifiers following each `prefix` in `code`.
fn after<'a>(code: &'a str, prefix: &'a str) -> impl Iterator<Item = &'a str> {
    code.match_indices(prefix).map(move |(at, _)| {
        let rest = &code[at + prefix.len()..];
        let end = rest
            .find(|c: char| !(c.is_alphanumeric() || c == '_'))
            .unwrap_or(rest.len());
        &rest[..end]
    })
}

/// A cycle of `graph`, if it has one (depth-first search).
fn cycle(graph: &Graph) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &Graph,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(at) = path.iter().position(|n| n == node) {
            return Some(
                path[at..]
                    .iter()
                    .cloned()
                    .chain([node.to_string()])
                    .collect(),
            );
        }
        if !done.insert(node.to_string()) {
            return None;
        }
        path.push(node.to_string());
        for next in graph.get(node).into_iter().flatten() {
            if let Some(found) = visit(next, graph, path, done) {
                return Some(found);
            }
        }
        path.pop();
        None
    }
    let mut done = BTreeSet::new();
    graph
        .keys()
        .find_map(|node| visit(node, graph, &mut Vec::new(), &mut done))
}

#[test]
fn modules_import_without_cycles() {
    for root in ["src", "crates/facl-core/src"] {
        modules_of_crate_import_without_cycles(Path::new(root));
    }
}

fn modules_of_crate_import_without_cycles(root: &Path) {
    let mut files = Vec::new();
    sources(root, root, &mut files);
    let mut top = Graph::new();
    let mut inner: BTreeMap<String, Graph> = BTreeMap::new();
    for (parts, code) in &files {
        let Some(module) = parts
            .first()
            .filter(|m| !["lib", "main"].contains(&m.as_str()))
        else {
            continue;
        };
        for used in after(code, "crate::").filter(|u| u != module) {
            top.entry(module.clone())
                .or_default()
                .insert(used.to_string());
        }
        if let Some(file) = parts.get(1) {
            let siblings = inner.entry(module.clone()).or_default();
            let own = format!("crate::{module}::");
            for used in after(code, "super::").chain(after(code, &own)) {
                let sibling = root.join(module).join(used);
                let is_file = sibling.with_extension("rs").is_file() || sibling.is_dir();
                if used != file && is_file {
                    siblings
                        .entry(file.clone())
                        .or_default()
                        .insert(used.to_string());
                }
            }
        }
    }
    assert!(
        top.len() > 8,
        "read the modules of {}: {top:?}",
        root.display()
    );
    assert_eq!(cycle(&top), None, "top-level modules import in a cycle");
    for (module, graph) in &inner {
        assert_eq!(
            cycle(graph),
            None,
            "the files of `{module}` import in a cycle"
        );
    }
}

/// The engine crate builds without the command line's, the reports' and the tables' crates, so
/// a program that embeds the engine (the Python package, another study tool) does not link them.
#[test]
fn the_engine_crate_links_no_cli_plot_or_table_crate() {
    let manifest = std::fs::read_to_string("crates/facl-core/Cargo.toml").unwrap();
    let manifest: toml::Table = manifest.parse().unwrap();
    let dependencies = manifest["dependencies"].as_table().unwrap();
    assert!(
        dependencies.contains_key("wgpu"),
        "read the engine's dependencies"
    );
    for crate_above in [
        "clap",
        "plotters",
        "csv",
        "indicatif",
        "safetensors",
        "facl",
    ] {
        assert!(
            !dependencies.contains_key(crate_above),
            "facl-core depends on {crate_above}"
        );
    }
}

/// The check finds a cycle where there is one.
#[test]
fn a_cycle_is_found() {
    let graph: Graph = [("a", "b"), ("b", "c"), ("c", "a")]
        .into_iter()
        .map(|(from, to)| (from.to_string(), BTreeSet::from([to.to_string()])))
        .collect();
    assert_eq!(
        cycle(&graph),
        Some(["a", "b", "c", "a"].map(String::from).to_vec())
    );
}
