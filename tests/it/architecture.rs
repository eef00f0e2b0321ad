//! The house rules, checked on the source and the manifests (docs/architecture.md):
//! - the crates stand in layers: each depends only on the tcfcal crates listed for it below
//!   (the compiler then refuses any other import), and the core's whole dependency tree has no
//!   window, plot, file-dialog, command-line, PDF or database crate;
//! - inside a crate of several modules, the modules stand in layers too, each using only lower
//!   ones (a text scan: the compiler cannot see module order);
//! - inside every module, the submodules form no import cycle;
//! - the pure layers (the method's maths, the signals, the procedures, the app's model) read no
//!   clock and touch no file or socket.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

/// The workspace's crates, bottom to top: the folder (`.` is the top package), the package
/// name, and the tcfcal crates it may depend on.
const CRATES: &[(&str, &str, &[&str])] = &[
    ("crates/core", "tcfcal-core", &[]),
    ("crates/sim", "tcfcal-sim", &["tcfcal-core"]),
    ("crates/ur", "tcfcal-ur", &["tcfcal-core"]),
    (
        "crates/virtual-controller",
        "tcfcal-virtual-controller",
        &["tcfcal-core", "tcfcal-sim", "tcfcal-ur"],
    ),
    (
        "crates/job",
        "tcfcal-job",
        &["tcfcal-core", "tcfcal-sim", "tcfcal-ur"],
    ),
    (
        "crates/history",
        "tcfcal-history",
        &["tcfcal-core", "tcfcal-job"],
    ),
    (
        "crates/report",
        "tcfcal-report",
        &["tcfcal-core", "tcfcal-job", "tcfcal-history"],
    ),
    (
        "crates/app",
        "tcfcal-app",
        &[
            "tcfcal-core",
            "tcfcal-sim",
            "tcfcal-ur",
            "tcfcal-job",
            "tcfcal-history",
            "tcfcal-report",
        ],
    ),
    (
        ".",
        "tcfcal",
        &[
            "tcfcal-core",
            "tcfcal-sim",
            "tcfcal-ur",
            "tcfcal-virtual-controller",
            "tcfcal-job",
            "tcfcal-history",
            "tcfcal-report",
            "tcfcal-app",
        ],
    ),
];

/// Inside the crates of several top-level modules: bottom to top, one module per layer.
const MODULE_LAYERS: &[(&str, &[&str])] = &[
    ("crates/core", &["geometry", "robot", "signal", "procedure"]),
    ("crates/job", &["files", "series", "workflow", "session"]),
    (".", &["ui", "cli"]),
];

/// Crates none of which may be anywhere in the core's dependency tree.
const NOT_IN_THE_CORE: &[&str] = &[
    "eframe",
    "egui",
    "egui_plot",
    "egui-winit",
    "winit",
    "glow",
    "rfd",
    "clap",
    "pdf-writer",
    "rusqlite",
    "libsqlite3-sys",
    "postgres",
    "tokio-postgres",
    "toml",
    "serde_json",
];

/// The files that must read no clock and touch no file or socket, as folders or files below
/// the root; `#[cfg(test)]` code at a file's end is left out (tests may use temporary files).
const PURE: &[&str] = &[
    "crates/core/src/geometry",
    "crates/core/src/signal",
    "crates/core/src/procedure",
    // The app's model: every file of the app crate but those of `NOT_PURE`, so a new part of
    // the model is checked without being listed.
    "crates/app/src",
];

/// The files below a [`PURE`] folder that may read the clock and touch files: the app's
/// worker (it owns the link, the threads and the clocks) and its executor (the files).
const NOT_PURE: &[&str] = &["crates/app/src/worker.rs", "crates/app/src/executor.rs"];

fn manifest(dir: &str) -> toml::Table {
    let path = root().join(dir).join("Cargo.toml");
    std::fs::read_to_string(&path)
        .expect("a manifest")
        .parse()
        .expect("valid TOML")
}

/// Every `.rs` file below `dir`.
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The code of a file without comments (line comments, doc comments, block comments) and
/// without the `#[cfg(test)]` part at its end.
fn code_of(path: &Path) -> String {
    let text = std::fs::read_to_string(path).expect("a source file");
    strip(&text)
}

fn strip(text: &str) -> String {
    let text = match text.find("#[cfg(test)]") {
        Some(i) => &text[..i],
        None => text,
    };
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while !rest.is_empty() {
        if let Some(after) = rest.strip_prefix("//") {
            rest = after.find('\n').map_or("", |i| &after[i..]);
        } else if let Some(after) = rest.strip_prefix("/*") {
            rest = after.find("*/").map_or("", |i| &after[i + 2..]);
        } else if rest.starts_with('"') {
            // A string literal is kept as an empty one: text inside it is not code.
            let bytes = rest.as_bytes();
            let mut i = 1;
            while i < bytes.len() && bytes[i] != b'"' {
                i += if bytes[i] == b'\\' { 2 } else { 1 };
            }
            out.push_str("\"\"");
            rest = rest.get(i + 1..).unwrap_or("");
        } else {
            let c = rest.chars().next().expect("a char");
            out.push(c);
            rest = &rest[c.len_utf8()..];
        }
    }
    out
}

/// The names a piece of code reaches through `prefix` (e.g. `crate::` or `super::`), in
/// paths and in `{..}` groups, nested groups and groups over several lines included.
fn names_after(code: &str, prefix: &str, known: &BTreeSet<String>) -> BTreeSet<String> {
    let mut used = BTreeSet::new();
    let mut rest = code;
    while let Some(i) = rest.find(prefix) {
        // `foo_crate::` must not read as `crate::`.
        let before = rest[..i].chars().next_back();
        rest = &rest[i + prefix.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        if let Some(group) = rest.strip_prefix('{') {
            // The group's top-level items: depth 0 names only.
            let mut depth = 0;
            let mut item = String::new();
            let mut at_start = true;
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => at_start = true,
                    c if at_start && depth == 0 && (c.is_alphanumeric() || c == '_') => {
                        item.push(c)
                    }
                    _ => {
                        if !item.is_empty() {
                            if known.contains(&item) {
                                used.insert(item.clone());
                            }
                            item.clear();
                            at_start = false;
                        }
                    }
                }
            }
            if known.contains(&item) {
                used.insert(item);
            }
            continue;
        }
        let name: String = rest
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        if known.contains(&name) {
            used.insert(name);
        }
    }
    used
}

/// The tcfcal crates a manifest depends on (normal dependencies: dev-dependencies are the
/// tests').
fn tcfcal_dependencies(dir: &str) -> BTreeSet<String> {
    let manifest = manifest(dir);
    manifest
        .get("dependencies")
        .and_then(|d| d.as_table())
        .map(|d| {
            d.keys()
                .filter(|k| k.starts_with("tcfcal"))
                .cloned()
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn every_crate_of_the_workspace_has_a_layer() {
    let mut found = BTreeSet::new();
    for entry in std::fs::read_dir(root().join("crates"))
        .expect("crates/")
        .flatten()
    {
        if entry.path().join("Cargo.toml").is_file() {
            found.insert(format!("crates/{}", entry.file_name().to_string_lossy()));
        }
    }
    let listed: BTreeSet<String> = CRATES
        .iter()
        .filter(|(dir, _, _)| *dir != ".")
        .map(|(dir, _, _)| dir.to_string())
        .collect();
    assert_eq!(
        found, listed,
        "every crate under crates/ is listed in CRATES and in docs/architecture.md"
    );
    for (dir, name, _) in CRATES {
        let manifest = manifest(dir);
        let package = manifest["package"]["name"].as_str().expect("a name");
        assert_eq!(package, *name, "{dir}/Cargo.toml names its package");
    }
}

#[test]
fn crates_depend_only_on_the_crates_below_them() {
    let mut wrong = Vec::new();
    for (position, (dir, name, allowed)) in CRATES.iter().enumerate() {
        let below: BTreeSet<&str> = CRATES[..position].iter().map(|c| c.1).collect();
        for allowed in *allowed {
            assert!(
                below.contains(allowed),
                "CRATES lists {allowed} for {name}, which is not below it"
            );
        }
        for dependency in tcfcal_dependencies(dir) {
            if !allowed.contains(&dependency.as_str()) {
                wrong.push(format!("{name} depends on {dependency}"));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "dependencies against the layers: {wrong:?}"
    );
}

/// The packages `name` depends on, all the way down, as Cargo.lock resolves them.
fn dependency_tree(name: &str) -> BTreeSet<String> {
    let lock: toml::Table = std::fs::read_to_string(root().join("Cargo.lock"))
        .expect("Cargo.lock")
        .parse()
        .expect("valid TOML");
    let mut direct: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for package in lock["package"].as_array().expect("packages") {
        let package_name = package["name"].as_str().expect("a name").to_string();
        let dependencies: Vec<String> = package
            .get("dependencies")
            .and_then(|d| d.as_array())
            .map(|d| {
                d.iter()
                    // "name" or "name version" when the lock holds two versions.
                    .filter_map(|d| d.as_str())
                    .map(|d| d.split(' ').next().unwrap_or(d).to_string())
                    .collect()
            })
            .unwrap_or_default();
        direct.entry(package_name).or_default().extend(dependencies);
    }
    let mut tree = BTreeSet::new();
    let mut todo = vec![name.to_string()];
    while let Some(next) = todo.pop() {
        for dependency in direct.get(&next).into_iter().flatten() {
            if tree.insert(dependency.clone()) {
                todo.push(dependency.clone());
            }
        }
    }
    tree
}

#[test]
fn the_core_builds_without_windows_plots_dialogs_pdf_or_databases() {
    let tree = dependency_tree("tcfcal-core");
    assert!(
        tree.contains("nalgebra"),
        "the lock file is read: the core's tree holds nalgebra ({tree:?})"
    );
    let found: Vec<&&str> = NOT_IN_THE_CORE
        .iter()
        .filter(|c| tree.contains(**c))
        .collect();
    assert!(
        found.is_empty(),
        "tcfcal-core's dependency tree holds {found:?}"
    );
}

/// The top-level modules of a crate's `src/` and the files of each.
fn modules_of(dir: &str) -> BTreeMap<String, Vec<PathBuf>> {
    let mut modules = BTreeMap::new();
    let src = root().join(dir).join("src");
    for entry in std::fs::read_dir(&src).expect("src/").flatten() {
        let path = entry.path();
        let Some(name) = path.file_stem().and_then(|s| s.to_str()).map(String::from) else {
            continue;
        };
        if name == "lib" || name == "main" {
            continue;
        }
        let mut files = Vec::new();
        if path.is_dir() {
            rust_files(&path, &mut files);
        } else if path.extension().is_some_and(|e| e == "rs") {
            files.push(path);
        } else {
            continue;
        }
        modules.entry(name).or_insert_with(Vec::new).extend(files);
    }
    modules
}

#[test]
fn modules_inside_a_crate_use_only_lower_ones() {
    let mut wrong = Vec::new();
    for (dir, layers) in MODULE_LAYERS {
        let modules = modules_of(dir);
        let known: BTreeSet<String> = modules.keys().cloned().collect();
        let listed: BTreeSet<String> = layers.iter().map(|m| m.to_string()).collect();
        assert_eq!(
            known, listed,
            "every top-level module of {dir} has a layer in MODULE_LAYERS"
        );
        for (module, files) in &modules {
            let own = layers.iter().position(|m| m == module).expect("listed");
            for file in files {
                for used in names_after(&code_of(file), "crate::", &known) {
                    let theirs = layers.iter().position(|m| *m == used).expect("listed");
                    if theirs > own {
                        wrong.push(format!("{dir}: {module} uses {used} ({})", file.display()));
                    }
                }
            }
        }
    }
    assert!(wrong.is_empty(), "imports against the layers: {wrong:?}");
}

/// A module folder: its own file (`mod.rs` or `lib.rs`) and its direct submodules (a file
/// `x.rs` or a folder `x/`).
struct ModuleDir {
    /// How code elsewhere in the crate names this module (`crate::procedure`), empty for a
    /// crate root.
    path: String,
    own_file: PathBuf,
    children: BTreeMap<String, Vec<PathBuf>>,
}

/// Every module folder of a crate's `src/` that has submodules, the crate root included.
fn module_dirs(src: &Path, path: &str, out: &mut Vec<ModuleDir>) {
    let own_file = ["mod.rs", "lib.rs", "main.rs"]
        .iter()
        .map(|f| src.join(f))
        .find(|f| f.is_file());
    let mut children = BTreeMap::new();
    let Ok(entries) = std::fs::read_dir(src) else {
        return;
    };
    for entry in entries.flatten() {
        let p = entry.path();
        let Some(name) = p.file_stem().and_then(|s| s.to_str()).map(String::from) else {
            continue;
        };
        if ["mod", "lib", "main"].contains(&name.as_str()) {
            continue;
        }
        let mut files = Vec::new();
        if p.is_dir() {
            rust_files(&p, &mut files);
            let child_path = if path.is_empty() {
                format!("crate::{name}")
            } else {
                format!("{path}::{name}")
            };
            module_dirs(&p, &child_path, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            files.push(p);
        }
        if !files.is_empty() {
            children.entry(name).or_insert_with(Vec::new).extend(files);
        }
    }
    if let Some(own_file) = own_file
        && children.len() > 1
    {
        out.push(ModuleDir {
            path: path.to_string(),
            own_file,
            children,
        });
    }
}

/// Which child each name that the module file re-exports comes from (`pub use x::{A, B}`).
fn reexports(own_code: &str, children: &BTreeSet<String>) -> BTreeMap<String, String> {
    let mut map = BTreeMap::new();
    for statement in own_code.split(';') {
        let statement = statement.trim();
        let Some(rest) = statement
            .strip_prefix("pub use ")
            .or_else(|| statement.strip_prefix("pub(crate) use "))
            .or_else(|| statement.strip_prefix("use "))
        else {
            continue;
        };
        let rest = rest.strip_prefix("self::").unwrap_or(rest);
        let Some((child, items)) = rest.split_once("::") else {
            continue;
        };
        if !children.contains(child) {
            continue;
        }
        let items = items.trim().trim_start_matches('{').trim_end_matches('}');
        for item in items.split(',') {
            let name = item.split(" as ").last().unwrap_or(item).trim();
            let name = name.rsplit("::").next().unwrap_or(name);
            if !name.is_empty() && name != "*" && name != "self" {
                map.insert(name.to_string(), child.to_string());
            }
        }
    }
    map
}

/// A cycle in a graph, if there is one.
fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == node) {
            let mut cycle = path[i..].to_vec();
            cycle.push(node.to_string());
            return Some(cycle);
        }
        if done.contains(node) {
            return None;
        }
        path.push(node.to_string());
        for next in graph.get(node).into_iter().flatten() {
            if let Some(cycle) = visit(next, graph, path, done) {
                return Some(cycle);
            }
        }
        path.pop();
        done.insert(node.to_string());
        None
    }
    let mut done = BTreeSet::new();
    graph
        .keys()
        .find_map(|node| visit(node, graph, &mut Vec::new(), &mut done))
}

/// The submodules of one module folder and which of them each one uses: through `super::`
/// (directly or through a name the module file re-exports) and through the module's own
/// path from the crate root.
fn submodule_graph(module: &ModuleDir) -> BTreeMap<String, BTreeSet<String>> {
    let children: BTreeSet<String> = module.children.keys().cloned().collect();
    let own_code = code_of(&module.own_file);
    let reexported = reexports(&own_code, &children);
    let mut names: BTreeSet<String> = children.clone();
    names.extend(reexported.keys().cloned());
    let mut graph = BTreeMap::new();
    for (child, files) in &module.children {
        let mut used = BTreeSet::new();
        for file in files {
            let code = code_of(file);
            // `super::` from a file directly in the folder names the module; from deeper
            // files it names a submodule, which `crate::` paths cover.
            let direct = file.parent() == module.own_file.parent();
            let mut reached = BTreeSet::new();
            if direct {
                reached.extend(names_after(&code, "super::", &names));
            }
            let prefix = if module.path.is_empty() {
                "crate::".to_string()
            } else {
                format!("{}::", module.path)
            };
            reached.extend(names_after(&code, &prefix, &names));
            for name in reached {
                let target = reexported.get(&name).cloned().unwrap_or(name);
                if target != *child && children.contains(&target) {
                    used.insert(target);
                }
            }
        }
        graph.insert(child.clone(), used);
    }
    graph
}

/// Cycles found when this check was written, each being broken by the work named beside it;
/// a cycle is matched by its module file and its members, and an entry that no longer
/// matches a cycle fails the test so the list only shrinks.
const CYCLES_BEING_BROKEN: &[(&str, &[&str])] = &[];

#[test]
fn no_import_cycle_inside_any_module() {
    let mut cycles = Vec::new();
    let mut listed_and_found: Vec<usize> = Vec::new();
    let mut checked = 0;
    for dir in CRATES.iter().map(|c| c.0) {
        let mut dirs = Vec::new();
        module_dirs(&root().join(dir).join("src"), "", &mut dirs);
        for module in &dirs {
            checked += 1;
            let Some(cycle) = find_cycle(&submodule_graph(module)) else {
                continue;
            };
            let file = module
                .own_file
                .strip_prefix(root())
                .unwrap_or(&module.own_file);
            let file = file.to_string_lossy().to_string();
            let members: BTreeSet<&str> = cycle.iter().map(String::as_str).collect();
            let known = CYCLES_BEING_BROKEN.iter().position(|(f, m)| {
                *f == file && m.iter().copied().collect::<BTreeSet<&str>>() == members
            });
            match known {
                Some(i) => listed_and_found.push(i),
                None => cycles.push(format!("{file}: {}", cycle.join(" -> "))),
            }
        }
    }
    assert!(
        checked > 10,
        "the scan finds the module folders ({checked})"
    );
    assert!(
        cycles.is_empty(),
        "import cycles inside modules: {cycles:?}"
    );
    let gone: Vec<&str> = CYCLES_BEING_BROKEN
        .iter()
        .enumerate()
        .filter(|(i, _)| !listed_and_found.contains(i))
        .map(|(_, (f, _))| *f)
        .collect();
    assert!(
        gone.is_empty(),
        "these cycles are broken: take them off CYCLES_BEING_BROKEN: {gone:?}"
    );
}

#[test]
fn the_pure_layers_read_no_clock_and_touch_no_file_or_socket() {
    let mut found = Vec::new();
    for path in PURE {
        let path = root().join(path);
        let mut files = Vec::new();
        if path.is_dir() {
            rust_files(&path, &mut files);
        } else if path.is_file() {
            files.push(path.clone());
        }
        assert!(!files.is_empty(), "{path:?} holds code");
        let not_pure: Vec<PathBuf> = NOT_PURE.iter().map(|p| root().join(p)).collect();
        for file in files.into_iter().filter(|f| !not_pure.contains(f)) {
            let code = code_of(&file);
            for forbidden in [
                "std::time",
                "std::fs",
                "std::net",
                "SystemTime",
                "Instant",
                "std::thread",
                // The history's clock (`tcfcal_history::now_unix_s`): the shell hands the
                // model the time with each intent and event.
                "now_unix_s(",
            ] {
                if code.contains(forbidden) {
                    found.push(format!("{}: {forbidden}", file.display()));
                }
            }
        }
    }
    assert!(
        found.is_empty(),
        "clocks, files or sockets in a pure layer: {found:?}"
    );
}

#[test]
fn the_scanner_sees_paths_groups_and_cycles() {
    // The checks above are only as good as this reading of the source.
    let known: BTreeSet<String> = ["app", "sim", "ur", "files", "deep"]
        .into_iter()
        .map(String::from)
        .collect();
    let code = strip(
        "use crate::{\n    sim::SimLink,\n    ur::{a, b},\n};\nlet x = crate::files::read(p); // crate::app\n\
         let s = \"crate::app\"; /* crate::app */ my_crate::deep::x();\n",
    );
    assert_eq!(
        names_after(&code, "crate::", &known),
        ["files", "sim", "ur"]
            .into_iter()
            .map(String::from)
            .collect()
    );
    let children: BTreeSet<String> = ["runner", "guard"].into_iter().map(String::from).collect();
    let map = reexports(
        "pub use runner::{Runner, Action as Act}; use guard::Guard",
        &children,
    );
    assert_eq!(map.get("Act").map(String::as_str), Some("runner"));
    assert_eq!(map.get("Guard").map(String::as_str), Some("guard"));
    let graph: BTreeMap<String, BTreeSet<String>> =
        [("a", vec!["b"]), ("b", vec!["c"]), ("c", vec!["a"])]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v.into_iter().map(String::from).collect()))
            .collect();
    assert!(find_cycle(&graph).is_some());
    assert!(strip("#[cfg(test)]\nmod tests { use std::fs; }").is_empty());
}
