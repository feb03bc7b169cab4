//! The crate's shape, checked: no module cycles (in the library and in the
//! binary), a short library root, each shader's CPU twin where its name
//! says, and no source file over 600 lines unless its top says why it is one
//! piece.
//!
//! The module graph is read from the source: a module depends on another
//! when a path in it (`use` trees, `crate::`, `super::`, `self::` and
//! child-module paths in code) names that module or an item in it.
//! Imports are followed to the module that defines the item, so a child
//! that takes `super::Thing`, where the parent only imports `Thing`,
//! depends on `Thing`'s home and not on its parent. A module and the
//! modules inside it are one unit (a folder's `mod.rs` holds what its files
//! share), so paths between them are not counted; cycles between siblings
//! and cousins are. Comments, strings and `#[cfg(test)]` modules are left
//! out: tests may use whatever they test.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

type ModPath = Vec<String>;

/// One source file's module: its path in its crate, the child modules it
/// declares, what it imports (name → full path) and the paths it names.
#[derive(Default)]
struct Module {
    file: PathBuf,
    children: BTreeSet<String>,
    imports: BTreeMap<String, ModPath>,
    globs: Vec<ModPath>,
    paths: Vec<ModPath>,
    /// Children declared `pub mod name;` (not `pub(crate)`).
    pub_children: BTreeSet<String>,
    /// Items declared `pub` here (fn, struct, enum, const, static, type,
    /// trait, union, mod), by name.
    pub_items: BTreeSet<String>,
    /// `pub use` trees: each path (a trailing `self` dropped) with the name
    /// it binds, None for a glob.
    pub_uses: Vec<(ModPath, Option<String>)>,
}

/// The files of one crate, by module path.
struct Crate {
    modules: BTreeMap<ModPath, Module>,
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// `src/a/b.rs` → [a, b]; `src/a/mod.rs` → [a]; the crate root → [].
fn module_path(src: &Path, file: &Path, root: &str) -> ModPath {
    let rel = file.strip_prefix(src).unwrap();
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().unwrap();
    let stem = last.trim_end_matches(".rs");
    if stem != "mod" && !(parts.is_empty() && stem == root) {
        parts.push(stem.to_string());
    }
    parts
}

/// The source without comments, string and char literals, and without
/// `#[cfg(test)]` items (by brace matching).
fn code_of(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if c == b'/' && b.get(i + 1) == Some(&b'*') {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
                    depth += 1;
                    i += 2;
                } else if b[i] == b'*' && b.get(i + 1) == Some(&b'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
            out.push(' ');
        } else if c == b'r'
            && matches!(b.get(i + 1), Some(b'"') | Some(b'#'))
            && !ident_before(b, i)
        {
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&b'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&b'"') {
                out.push(c as char);
                i += 1;
                continue;
            }
            j += 1;
            loop {
                if j >= b.len() {
                    break;
                }
                if b[j] == b'"' && (0..hashes).all(|h| b.get(j + 1 + h) == Some(&b'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            out.push_str("\"\"");
            i = j;
        } else if c == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else if c == b'\'' && (b.get(i + 1) == Some(&b'\\') || b.get(i + 2) == Some(&b'\'')) {
            i += 1;
            while i < b.len() && b[i] != b'\'' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("' '");
        } else {
            out.push(c as char);
            i += 1;
        }
    }
    drop_test_items(&out)
}

fn ident_before(b: &[u8], i: usize) -> bool {
    i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')
}

fn drop_test_items(code: &str) -> String {
    let mut out = String::with_capacity(code.len());
    let mut rest = code;
    while let Some(at) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..at]);
        let after = &rest[at..];
        let (Some(open), semi) = (after.find('{'), after.find(';')) else {
            rest = "";
            break;
        };
        if semi.is_some_and(|s| s < open) {
            rest = &after[semi.unwrap() + 1..];
            continue;
        }
        let mut depth = 0;
        let mut end = after.len();
        for (k, ch) in after[open..].char_indices() {
            match ch {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        end = open + k + 1;
                        break;
                    }
                }
                _ => {}
            }
        }
        rest = &after[end..];
    }
    out.push_str(rest);
    out
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    Sep,
    Punct(char),
}

fn tokens(code: &str) -> Vec<Tok> {
    let c: Vec<char> = code.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < c.len() {
        if c[i].is_alphabetic() || c[i] == '_' {
            let s = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            out.push(Tok::Ident(c[s..i].iter().collect()));
        } else if c[i] == ':' && c.get(i + 1) == Some(&':') {
            out.push(Tok::Sep);
            i += 2;
        } else if c[i].is_whitespace() {
            i += 1;
        } else if c[i].is_ascii_digit() {
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_' || c[i] == '.') {
                i += 1;
            }
        } else {
            out.push(Tok::Punct(c[i]));
            i += 1;
        }
    }
    out
}

/// Expands the use tree starting at `t[i]` (after `use`) into full paths
/// with the name each binds; returns where the tree ends.
fn use_tree(
    t: &[Tok],
    mut i: usize,
    prefix: &ModPath,
    out: &mut Vec<(ModPath, Option<String>)>,
) -> usize {
    let mut path = prefix.clone();
    loop {
        match t.get(i) {
            Some(Tok::Ident(s)) if s == "as" => {
                if let Some(Tok::Ident(alias)) = t.get(i + 1) {
                    out.push((path.clone(), Some(alias.clone())));
                }
                return i + 2;
            }
            Some(Tok::Ident(s)) => {
                path.push(s.clone());
                i += 1;
                if t.get(i) == Some(&Tok::Sep) {
                    i += 1;
                    continue;
                }
                let mut name = path.last().cloned();
                if let (Some(Tok::Ident(k)), Some(Tok::Ident(alias))) = (t.get(i), t.get(i + 1)) {
                    if k == "as" {
                        name = Some(alias.clone());
                        i += 2;
                    }
                }
                out.push((path.clone(), name));
                return i;
            }
            Some(Tok::Punct('*')) => {
                out.push((path.clone(), None));
                return i + 1;
            }
            Some(Tok::Punct('{')) => {
                i += 1;
                loop {
                    match t.get(i) {
                        Some(Tok::Punct('}')) => return i + 1,
                        Some(Tok::Punct(',')) => i += 1,
                        None => return i,
                        _ => i = use_tree(t, i, &path, out),
                    }
                }
            }
            _ => return i,
        }
    }
}

fn read_crate(src: &Path, files: &[PathBuf], root: &str) -> Crate {
    let mut modules = BTreeMap::new();
    for file in files {
        let path = module_path(src, file, root);
        let t = tokens(&code_of(&fs::read_to_string(file).unwrap()));
        let mut m = Module {
            file: file.clone(),
            ..Module::default()
        };
        let mut i = 0;
        while i < t.len() {
            match &t[i] {
                Tok::Ident(k) if k == "pub" => {
                    if let Some(name) = declared_name(&t, i + 1) {
                        m.pub_items.insert(name);
                    }
                    i += 1;
                }
                Tok::Ident(k) if k == "mod" => {
                    if let (Some(Tok::Ident(name)), Some(Tok::Punct(';'))) =
                        (t.get(i + 1), t.get(i + 2))
                    {
                        m.children.insert(name.clone());
                        if is_pub(&t, i) {
                            m.pub_children.insert(name.clone());
                        }
                    }
                    i += 2;
                }
                Tok::Ident(k) if k == "use" => {
                    let public = is_pub(&t, i);
                    let mut uses = Vec::new();
                    i = use_tree(&t, i + 1, &Vec::new(), &mut uses);
                    for (p, name) in uses {
                        if public {
                            let mut q = p.clone();
                            if q.last().is_some_and(|s| s == "self") {
                                q.pop();
                            }
                            let name = match name.as_deref() {
                                Some("self") => q.last().cloned(),
                                _ => name.clone(),
                            };
                            m.pub_uses.push((q, name));
                        }
                        match name {
                            Some(n) if n != "self" => {
                                m.imports.insert(n, p.clone());
                            }
                            Some(_) => {
                                let mut q = p.clone();
                                q.pop();
                                if let Some(last) = q.last().cloned() {
                                    m.imports.insert(last, q.clone());
                                }
                            }
                            None => m.globs.push(p.clone()),
                        }
                        m.paths.push(p);
                    }
                }
                Tok::Ident(first) => {
                    // A path in code: `a::b::c` not preceded by `::`.
                    let after_sep = i > 0 && t[i - 1] == Tok::Sep;
                    let mut p = vec![first.clone()];
                    let mut j = i + 1;
                    while t.get(j) == Some(&Tok::Sep) {
                        match t.get(j + 1) {
                            Some(Tok::Ident(s)) => {
                                p.push(s.clone());
                                j += 2;
                            }
                            _ => break,
                        }
                    }
                    if !after_sep && p.len() > 1 {
                        m.paths.push(p);
                    }
                    i = j;
                }
                _ => i += 1,
            }
        }
        modules.insert(path, m);
    }
    Crate { modules }
}

/// Whether the keyword at `t[i]` is declared plain `pub` (not `pub(crate)`).
fn is_pub(t: &[Tok], i: usize) -> bool {
    i > 0 && t[i - 1] == Tok::Ident("pub".into())
}

/// The name an item declaration starting at `t[i]` (after `pub`) declares.
fn declared_name(t: &[Tok], mut i: usize) -> Option<String> {
    while let Some(Tok::Ident(k)) = t.get(i) {
        match k.as_str() {
            "const" | "unsafe" | "async" | "extern" if matches!(t.get(i + 1), Some(Tok::Ident(n)) if n == "fn" || n == "unsafe") => {
                i += 1
            }
            "fn" | "struct" | "enum" | "const" | "static" | "type" | "trait" | "union" | "mod" => {
                return match t.get(i + 1) {
                    Some(Tok::Ident(n)) if n != "mut" => Some(n.clone()),
                    Some(Tok::Ident(_)) => match t.get(i + 2) {
                        Some(Tok::Ident(n)) => Some(n.clone()),
                        _ => None,
                    },
                    _ => None,
                };
            }
            _ => return None,
        }
    }
    None
}

impl Crate {
    /// The module a path written in `at` leads to (following imports to the
    /// module that defines the item), or None for another crate's path.
    fn resolve(&self, at: &ModPath, path: &ModPath, depth: usize) -> Option<ModPath> {
        if depth > 8 || path.is_empty() {
            return None;
        }
        let mut cur: ModPath;
        let mut rest = &path[..];
        match rest[0].as_str() {
            "crate" => {
                cur = Vec::new();
                rest = &rest[1..];
            }
            "self" => {
                cur = at.clone();
                rest = &rest[1..];
            }
            "super" => {
                cur = at.clone();
                while rest.first().is_some_and(|s| s == "super") {
                    cur.pop();
                    rest = &rest[1..];
                }
            }
            first => {
                let m = self.modules.get(at)?;
                if m.children.contains(first) {
                    cur = at.clone();
                } else if let Some(full) = m.imports.get(first) {
                    if full.first() == Some(&first.to_string()) && full.len() == 1 {
                        return None;
                    }
                    let mut p = full.clone();
                    p.extend(rest[1..].iter().cloned());
                    return self.resolve(at, &p, depth + 1);
                } else {
                    return None;
                }
            }
        }
        for (k, seg) in rest.iter().enumerate() {
            let m = self.modules.get(&cur)?;
            if m.children.contains(seg) {
                cur.push(seg.clone());
            } else if let Some(full) = m.imports.get(seg) {
                let mut p = full.clone();
                p.extend(rest[k + 1..].iter().cloned());
                return self.resolve(&cur, &p, depth + 1).or(Some(cur));
            } else {
                break;
            }
        }
        Some(cur)
    }

    fn edges(&self) -> BTreeMap<ModPath, BTreeSet<ModPath>> {
        let mut edges: BTreeMap<ModPath, BTreeSet<ModPath>> = BTreeMap::new();
        for (at, m) in &self.modules {
            let set = edges.entry(at.clone()).or_default();
            for p in m.paths.iter().chain(&m.globs) {
                if let Some(to) = self.resolve(at, p, 0) {
                    let kin = to.starts_with(at) || at.starts_with(&to);
                    if !kin && self.modules.contains_key(&to) {
                        set.insert(to);
                    }
                }
            }
        }
        edges
    }

    /// The strongly connected groups of more than one module (Tarjan).
    fn cycles(&self) -> Vec<Vec<ModPath>> {
        let edges = self.edges();
        let nodes: Vec<&ModPath> = edges.keys().collect();
        let index_of: BTreeMap<&ModPath, usize> =
            nodes.iter().enumerate().map(|(i, n)| (*n, i)).collect();
        let n = nodes.len();
        let mut out = Vec::new();
        fn visit(
            v: usize,
            nodes: &[&ModPath],
            edges: &BTreeMap<ModPath, BTreeSet<ModPath>>,
            index_of: &BTreeMap<&ModPath, usize>,
            st: &mut (Vec<usize>, Vec<usize>, Vec<bool>, Vec<usize>, usize),
            out: &mut Vec<Vec<ModPath>>,
        ) {
            st.0[v] = st.4;
            st.1[v] = st.4;
            st.4 += 1;
            st.3.push(v);
            st.2[v] = true;
            for w in &edges[nodes[v]] {
                let w = index_of[w];
                if st.0[w] == usize::MAX {
                    visit(w, nodes, edges, index_of, st, out);
                    st.1[v] = st.1[v].min(st.1[w]);
                } else if st.2[w] {
                    st.1[v] = st.1[v].min(st.0[w]);
                }
            }
            if st.1[v] == st.0[v] {
                let mut group = Vec::new();
                loop {
                    let w = st.3.pop().unwrap();
                    st.2[w] = false;
                    group.push(nodes[w].clone());
                    if w == v {
                        break;
                    }
                }
                if group.len() > 1 {
                    group.sort();
                    out.push(group);
                }
            }
        }
        // (index, lowlink, on stack, stack, next index)
        let mut st = (
            vec![usize::MAX; n],
            vec![0; n],
            vec![false; n],
            Vec::new(),
            0,
        );
        for v in 0..n {
            if st.0[v] == usize::MAX {
                visit(v, &nodes, &edges, &index_of, &mut st, &mut out);
            }
        }
        out
    }

    fn describe(&self, group: &[ModPath]) -> String {
        let edges = self.edges();
        let set: BTreeSet<&ModPath> = group.iter().collect();
        let name = |p: &ModPath| format!("crate::{}", p.join("::"));
        let mut lines = Vec::new();
        for from in group {
            for to in &edges[from] {
                if set.contains(to) {
                    lines.push(format!(
                        "  {} -> {}   ({})",
                        name(from),
                        name(to),
                        self.modules[from].file.display()
                    ));
                }
            }
        }
        lines.join("\n")
    }
}

impl Crate {
    /// Whether every module from the root down to `path` is `pub mod`.
    fn is_public(&self, path: &ModPath) -> bool {
        (0..path.len()).all(|k| {
            self.modules
                .get(&path[..k])
                .is_some_and(|m| m.pub_children.contains(&path[k]))
        })
    }

    /// The module that defines the item `path` names (seen from `at`),
    /// following re-exports, with the item's name; None outside the crate.
    fn home(&self, at: &ModPath, path: &ModPath, depth: usize) -> Option<(ModPath, String)> {
        let (name, prefix) = path.split_last()?;
        if depth > 8 {
            return None;
        }
        let module = match prefix {
            [] => at.clone(),
            _ => self.resolve(at, &prefix.to_vec(), 0)?,
        };
        let m = self.modules.get(&module)?;
        if !m.children.contains(name) {
            if let Some(full) = m.imports.get(name).filter(|f| f.last() == Some(name)) {
                if full != path {
                    if let Some(h) = self.home(&module, full, depth + 1) {
                        return Some(h);
                    }
                }
            }
        }
        Some((module, name.clone()))
    }

    /// Every public path of every item: its definition when its module is
    /// public, and each `pub use` in a public module (a glob names each
    /// `pub` item of its module and each of that module's `pub use`s).
    fn public_paths(&self) -> BTreeMap<(ModPath, String), Vec<String>> {
        let shown = |p: &ModPath, n: &str| {
            let mut v = vec!["crate".to_string()];
            v.extend(p.iter().cloned());
            v.push(n.to_string());
            v.join("::")
        };
        let mut out: BTreeMap<(ModPath, String), Vec<String>> = BTreeMap::new();
        for (at, m) in &self.modules {
            if !self.is_public(at) {
                continue;
            }
            for name in &m.pub_items {
                out.entry((at.clone(), name.clone()))
                    .or_default()
                    .push(shown(at, name));
            }
            for (path, bound) in &m.pub_uses {
                match bound {
                    Some(bound) => {
                        if let Some(home) = self.home(at, path, 0) {
                            out.entry(home).or_default().push(shown(at, bound));
                        }
                    }
                    None => {
                        let Some(from) = self.resolve(at, path, 0) else {
                            continue;
                        };
                        let Some(src) = self.modules.get(&from) else {
                            continue;
                        };
                        for name in &src.pub_items {
                            out.entry((from.clone(), name.clone()))
                                .or_default()
                                .push(shown(at, name));
                        }
                        for (p, b) in &src.pub_uses {
                            if let (Some(b), Some(home)) = (b, self.home(&from, p, 0)) {
                                out.entry(home).or_default().push(shown(at, b));
                            }
                        }
                    }
                }
            }
        }
        out
    }

    /// The items with more than one public path, one line each.
    fn twice_exported(&self) -> Vec<String> {
        self.public_paths()
            .into_values()
            .filter(|paths| paths.len() > 1)
            .map(|paths| paths.join(" and "))
            .collect()
    }
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn crates() -> Vec<(&'static str, Crate)> {
    let src = src();
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let bin_file = |f: &PathBuf| f.starts_with(src.join("cli")) || f == &src.join("main.rs");
    let lib: Vec<PathBuf> = files.iter().filter(|f| !bin_file(f)).cloned().collect();
    let bin: Vec<PathBuf> = files.iter().filter(|f| bin_file(f)).cloned().collect();
    vec![
        ("library", read_crate(&src, &lib, "lib")),
        ("binary", read_crate(&src, &bin, "main")),
    ]
}

#[test]
fn no_module_cycles() {
    let mut report = Vec::new();
    for (what, krate) in crates() {
        assert!(
            krate.modules.len() > 3,
            "the {what} crate was not read: {} modules",
            krate.modules.len()
        );
        for group in krate.cycles() {
            report.push(format!(
                "a cycle in the {what}:\n{}",
                krate.describe(&group)
            ));
        }
    }
    assert!(report.is_empty(), "{}", report.join("\n"));
}

/// The checker itself sees a cycle where there is one and none where there
/// is none, through `use` trees, `super::` and imports.
#[test]
fn the_cycle_checker_finds_cycles() {
    let dir = std::env::temp_dir().join(format!("occmap-arch-{}", std::process::id()));
    let src = dir.join("src");
    fs::create_dir_all(src.join("a")).unwrap();
    let write = |p: &str, s: &str| fs::write(src.join(p), s).unwrap();
    write("lib.rs", "mod a;\nmod b;\nmod c;\n");
    write("a/mod.rs", "mod x;\npub use x::Thing;\n");
    write(
        "a/x.rs",
        "use crate::{b::{self, B}};\npub struct Thing(B);\n",
    );
    write(
        "b.rs",
        "// crate::c::C is only a comment\npub struct B;\nconst S: &str = \"crate::a::Thing\";\n",
    );
    write("c.rs", "pub fn f(_: crate::a::Thing) {}\n");
    let files = || {
        let mut f = Vec::new();
        rust_files(&src, &mut f);
        f
    };
    assert!(read_crate(&src, &files(), "lib").cycles().is_empty());
    // b -> c (through an import) -> a::x (through a's re-export) -> b.
    write("b.rs", "use crate::c;\npub struct B;\nfn g() { c::f(); }\n");
    let cycles = read_crate(&src, &files(), "lib").cycles();
    let names: Vec<String> = cycles[0].iter().map(|p| p.join("::")).collect();
    assert_eq!(names, ["a::x", "b", "c"], "{cycles:?}");
    fs::remove_dir_all(&dir).unwrap();
}

/// No item of the library has two public paths (say `occmap::Map` and
/// `occmap::map::Map`): a module that something is re-exported from is not
/// itself public, and no two `pub use` name the same item. The `testing`
/// module counts as public.
#[test]
fn each_item_has_one_public_path() {
    let (_, lib) = crates().remove(0);
    assert!(
        lib.is_public(&vec!["io".to_string()]),
        "the library was not read"
    );
    let twice = lib.twice_exported();
    assert!(
        twice.is_empty(),
        "items with two public paths (make one module private, or drop a re-export):\n  {}",
        twice.join("\n  ")
    );
}

/// The one-path checker sees a second path where there is one: a
/// re-export from a public module, through `self`, a glob, or a chain of
/// re-exports; and none where the home is private.
#[test]
fn the_public_path_checker_finds_second_paths() {
    let dir = std::env::temp_dir().join(format!("occmap-arch-paths-{}", std::process::id()));
    let src = dir.join("src");
    fs::create_dir_all(src.join("a")).unwrap();
    let write = |p: &str, s: &str| fs::write(src.join(p), s).unwrap();
    let twice = || {
        let mut f = Vec::new();
        rust_files(&src, &mut f);
        read_crate(&src, &f, "lib").twice_exported()
    };
    write(
        "lib.rs",
        "pub mod a;\nmod b;\npub(crate) mod c;\npub use b::{Thing, self as bee};\npub use c::*;\n",
    );
    write("a/mod.rs", "mod x;\npub use x::X;\npub fn f() {}\n");
    write("a/x.rs", "pub struct X;\n");
    write(
        "b.rs",
        "pub struct Thing;\nimpl Thing { pub fn new() -> Self { Thing } }\n",
    );
    write("c.rs", "pub const C: u8 = 1;\npub(crate) fn g() {}\n");
    assert_eq!(twice(), Vec::<String>::new());
    // A second path to the public `a::X` through a chain of re-exports.
    write(
        "lib.rs",
        "pub mod a;\nmod b;\npub(crate) mod c;\npub use b::{Thing, self as bee};\npub use c::*;\npub use a::X;\n",
    );
    assert_eq!(twice(), ["crate::X and crate::a::X"]);
    // A public module re-exported from by a glob, and `b` made public.
    write(
        "lib.rs",
        "pub mod a;\npub mod b;\npub(crate) mod c;\npub use b::{Thing, self as bee};\npub mod d { pub use crate::a::*; }\n",
    );
    let found = twice();
    assert!(
        found.contains(&"crate::b and crate::bee".to_string()),
        "{found:?}"
    );
    assert!(
        found.contains(&"crate::Thing and crate::b::Thing".to_string()),
        "{found:?}"
    );
    assert!(
        found.contains(&"crate::f and crate::a::f".to_string()),
        "{found:?}"
    );
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_short_library_root() {
    let lib = fs::read_to_string(src().join("lib.rs")).unwrap();
    let public: Vec<&str> = lib
        .lines()
        .filter(|l| l.trim_start().starts_with("pub mod "))
        .collect();
    assert!(
        public.len() <= 12,
        "src/lib.rs has {} `pub mod` (at most 12): {public:?}",
        public.len()
    );
}

#[test]
fn each_shader_has_its_twin() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut shaders = 0;
    for entry in fs::read_dir(root.join("shaders")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "wgsl") {
            shaders += 1;
            let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
            let twin = src().join("engine/stages").join(format!("{stem}.rs"));
            assert!(
                twin.is_file(),
                "{} has no CPU twin at {}",
                path.display(),
                twin.display()
            );
        }
    }
    assert!(shaders >= 4, "only {shaders} shaders found");
}

#[test]
fn no_file_over_600_lines_without_a_reason() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    rust_files(&root.join("python/src"), &mut files);
    let long: Vec<String> = files
        .iter()
        .filter_map(|f| {
            let text = fs::read_to_string(f).unwrap();
            let lines = text.lines().count();
            let top: String = text.lines().take(12).collect::<Vec<_>>().join("\n");
            (lines > 600 && !top.contains("one piece"))
                .then(|| format!("{} ({lines} lines)", f.display()))
        })
        .collect();
    assert!(
        long.is_empty(),
        "over 600 lines, with no word at the top on why it is one piece: {long:?}"
    );
}
