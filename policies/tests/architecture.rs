//! The claims ARCHITECTURE.md makes about the code's structure, checked on the sources:
//! no dependency cycle among the modules of `policies` (at every level of its module
//! tree), the pipeline's stages independent of each other, no subcommand importing
//! another but the one documented exception, and every source file named in
//! ARCHITECTURE.md.
//!
//! The sources are read as text: a reference is a `crate::`, `super::` or `self::` path
//! outside comments, resolved to the deepest module it names.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Every file below `dir` whose name ends with `ext`, as paths relative to `dir`.
fn files(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display())) {
            let path = entry.unwrap().path();
            if path.is_dir() {
                if path.file_name().is_some_and(|n| n != "__pycache__") {
                    stack.push(path);
                }
            } else if path.to_string_lossy().ends_with(ext) {
                out.push(path.strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

/// The module path of a source file under `src/` (`lib.rs` is the root, `a/mod.rs` is
/// `a`).
fn module_of(file: &Path) -> Vec<String> {
    let mut parts: Vec<String> = file
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().unwrap();
    if last != "mod.rs" && last != "lib.rs" && last != "main.rs" {
        parts.push(last.trim_end_matches(".rs").to_owned());
    }
    parts
}

/// The source without `//` comments (doc links are not dependencies).
fn code_of(source: &str) -> String {
    source
        .lines()
        .map(|line| match line.find("//") {
            Some(i) => &line[..i],
            None => line,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The paths (segments) a `use` tree or expression path starting at `text` spells, with
/// `{a, b::c}` groups expanded.
fn paths_from(text: &str, prefix: Vec<String>, out: &mut Vec<Vec<String>>) {
    let mut segments = prefix;
    let mut rest = text;
    loop {
        let ident: String = rest
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        if !ident.is_empty() {
            segments.push(ident.clone());
            rest = &rest[ident.len()..];
            if let Some(after) = rest.strip_prefix("::") {
                rest = after;
                continue;
            }
            out.push(segments);
            return;
        }
        if let Some(inner) = rest.strip_prefix('{') {
            let mut depth = 1;
            let mut item_start = 0;
            for (i, c) in inner.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' | ',' if depth == 1 => {
                        paths_from(inner[item_start..i].trim(), segments.clone(), out);
                        item_start = i + 1;
                        if c == '}' {
                            return;
                        }
                    }
                    '}' => depth -= 1,
                    _ => {}
                }
            }
        }
        out.push(segments);
        return;
    }
}

/// The modules `file` (module path `here`) refers to, resolved against `modules`.
fn references(
    source: &str,
    here: &[String],
    modules: &BTreeSet<Vec<String>>,
) -> BTreeSet<Vec<String>> {
    let code = code_of(source);
    let mut paths = Vec::new();
    for (start, _) in code.match_indices("crate::") {
        let before = code[..start].chars().next_back();
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '$') {
            continue;
        }
        paths_from(&code[start + "crate::".len()..], Vec::new(), &mut paths);
    }
    // A file's own module is `here`; `super` is its parent (for a `mod.rs`, the folder's
    // parent), `self` the module itself.
    for (keyword, base) in [
        ("super::", here.split_last().map(|(_, p)| p.to_vec())),
        ("self::", Some(here.to_vec())),
    ] {
        let Some(base) = base else { continue };
        for (start, _) in code.match_indices(keyword) {
            let before = code[..start].chars().next_back();
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == ':') {
                continue;
            }
            let mut text = &code[start + keyword.len()..];
            let mut prefix = base.clone();
            while let Some(after) = text.strip_prefix("super::") {
                prefix.pop();
                text = after;
            }
            paths_from(text, prefix, &mut paths);
        }
    }
    paths
        .into_iter()
        .filter_map(|path| {
            (0..=path.len())
                .rev()
                .map(|n| path[..n].to_vec())
                .find(|p| modules.contains(p))
        })
        .collect()
}

/// Each module of the crate at `src` and the modules its code refers to.
fn dependencies(src: &Path) -> BTreeMap<Vec<String>, BTreeSet<Vec<String>>> {
    let sources = files(src, ".rs");
    let modules: BTreeSet<Vec<String>> = sources.iter().map(|f| module_of(f)).collect();
    let mut graph: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for file in &sources {
        let text = std::fs::read_to_string(src.join(file)).unwrap();
        let here = module_of(file);
        let refs = references(&text, &here, &modules);
        graph.entry(here).or_default().extend(refs);
    }
    graph
}

/// The cycles among the children of each folder module: a module depends on a sibling
/// when it or anything inside it refers to that sibling or anything inside it. The
/// folder's own `mod.rs` (which declares, re-exports and dispatches) is not a sibling.
fn sibling_cycles(graph: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>) -> Vec<String> {
    let mut levels: BTreeMap<Vec<String>, BTreeMap<String, BTreeSet<String>>> = BTreeMap::new();
    for (from, tos) in graph {
        for to in tos {
            let common = from.iter().zip(to).take_while(|(a, b)| a == b).count();
            let (Some(a), Some(b)) = (from.get(common), to.get(common)) else {
                continue; // one contains the other: a parent and its child
            };
            levels
                .entry(from[..common].to_vec())
                .or_default()
                .entry(a.clone())
                .or_default()
                .insert(b.clone());
        }
    }
    let mut cycles = Vec::new();
    for (folder, edges) in &levels {
        // Depth-first search for a back edge.
        fn visit(
            node: &str,
            edges: &BTreeMap<String, BTreeSet<String>>,
            stack: &mut Vec<String>,
            done: &mut BTreeSet<String>,
            cycles: &mut Vec<Vec<String>>,
        ) {
            if let Some(i) = stack.iter().position(|s| s == node) {
                let mut cycle = stack[i..].to_vec();
                cycle.push(node.to_owned());
                cycles.push(cycle);
                return;
            }
            if done.contains(node) {
                return;
            }
            stack.push(node.to_owned());
            for next in edges.get(node).into_iter().flatten() {
                visit(next, edges, stack, done, cycles);
            }
            stack.pop();
            done.insert(node.to_owned());
        }
        let mut found = Vec::new();
        let mut done = BTreeSet::new();
        for node in edges.keys() {
            visit(node, edges, &mut Vec::new(), &mut done, &mut found);
        }
        for cycle in found {
            let at = if folder.is_empty() {
                "crate".to_owned()
            } else {
                folder.join("::")
            };
            cycles.push(format!("{at}: {}", cycle.join(" -> ")));
        }
    }
    cycles
}

#[test]
fn the_modules_of_policies_depend_one_way_at_every_level() {
    let graph = dependencies(&repo().join("policies/src"));
    // The parser sees the known dependencies, so an empty answer means something.
    let m = |p: &str| -> Vec<String> { p.split("::").map(str::to_owned).collect() };
    let insert = graph.get(&m("search::probe::insert"));
    assert!(
        insert.is_some_and(|d| d.contains(&m("search::spiral")) && d.contains(&m("primitives"))),
        "search::probe::insert's dependencies: {insert:?}"
    );
    let cycles = sibling_cycles(&graph);
    assert!(cycles.is_empty(), "dependency cycles: {cycles:#?}");
}

#[test]
fn the_cycle_check_finds_a_cycle_between_siblings_and_inside_a_folder() {
    let m = |p: &str| -> Vec<String> { p.split("::").map(str::to_owned).collect() };
    let mut graph = BTreeMap::new();
    graph.insert(m("a"), BTreeSet::from([m("b::x")]));
    graph.insert(m("b::x"), BTreeSet::from([m("a")]));
    graph.insert(m("c::p"), BTreeSet::from([m("c::q")]));
    graph.insert(m("c::q::r"), BTreeSet::from([m("c::p")]));
    graph.insert(m("d"), BTreeSet::from([m("a")]));
    let cycles = sibling_cycles(&graph);
    assert_eq!(cycles, ["crate: a -> b -> a", "c: p -> q -> p"]);
}

#[test]
fn paths_with_groups_resolve_to_the_deepest_module_they_name() {
    let modules: BTreeSet<Vec<String>> = [vec![], vec!["s".into()], vec!["s".into(), "t".into()]]
        .into_iter()
        .collect();
    let here = vec!["s".to_owned(), "u".to_owned()];
    let refs = references(
        "use crate::s::{Thing, t::{Other, more}};\nuse super::t::X; // crate::gone\n",
        &here,
        &modules,
    );
    let want: BTreeSet<Vec<String>> = [vec!["s".into()], vec!["s".into(), "t".into()]]
        .into_iter()
        .collect();
    assert_eq!(refs, want);
}

#[test]
fn the_pipeline_stages_do_not_import_each_other() {
    let graph = dependencies(&repo().join("policies/src"));
    let stages = ["estimate", "insert"];
    for a in stages {
        let from = vec!["pipeline".to_owned(), a.to_owned()];
        let deps = graph
            .get(&from)
            .unwrap_or_else(|| panic!("no pipeline::{a}"));
        for b in stages.iter().filter(|b| **b != a) {
            let to = vec!["pipeline".to_owned(), (*b).to_owned()];
            assert!(!deps.contains(&to), "pipeline::{a} imports pipeline::{b}");
        }
    }
}

#[test]
fn no_subcommand_imports_another_but_sweep_running_its_points() {
    let src = repo().join("harness/src");
    let graph = dependencies(&src);
    let commands: BTreeSet<String> = graph
        .keys()
        .filter(|m| m.len() >= 2 && m[0] == "commands")
        .map(|m| m[1].clone())
        .collect();
    assert!(
        commands.contains("run") && commands.contains("sweep"),
        "{commands:?}"
    );
    let mut found = Vec::new();
    for (from, tos) in &graph {
        let (Some("commands"), Some(a)) = (from.first().map(String::as_str), from.get(1)) else {
            continue;
        };
        for to in tos {
            if to.len() >= 2 && to[0] == "commands" && &to[1] != a {
                found.push(format!("{} -> {}", from.join("::"), to.join("::")));
            }
        }
    }
    assert_eq!(found, ["commands::sweep -> commands::run"]);
}

#[test]
fn architecture_md_names_every_source_file() {
    let root = repo();
    let doc = std::fs::read_to_string(root.join("ARCHITECTURE.md")).unwrap();
    let mut missing = Vec::new();
    for (dir, ext) in [
        ("harness/src", ".rs"),
        ("policies/src", ".rs"),
        ("reports/src", ".rs"),
        ("envs/insertion_envs", ".py"),
    ] {
        for file in files(&root.join(dir), ext) {
            let path = format!("{dir}/{}", file.to_string_lossy());
            let (folder, name) = path.rsplit_once('/').unwrap();
            // The full path, or the name on a line that names its folder (`a/b/`
            // (`x.rs`, `y.rs`)); a folder's mod.rs by the folder; tests by their module.
            let named = doc.contains(&path)
                || doc.lines().any(|line| {
                    line.contains(&format!("{folder}/"))
                        && (line.contains(&format!("`{name}`"))
                            || name == "mod.rs"
                            || name == "tests.rs"
                            || line.contains(&format!("{folder}/{name}")))
                });
            if !named {
                missing.push(path);
            }
        }
    }
    assert!(
        missing.is_empty(),
        "not named in ARCHITECTURE.md: {missing:#?}"
    );
}
