//! The engine never does I/O: `dem` must not import serialisation, bag, ROS
//! or file-system code (architecture.md, habit 1).

#[test]
fn dem_imports_no_io() {
    let forbidden = [
        "serde", "mcap", "ros2", "std::fs", "std::io", "std::net", "toml", "plotters", "println!",
    ];
    let mut stack = vec![std::path::PathBuf::from("src/dem")];
    let mut files = 0;
    while let Some(p) = stack.pop() {
        for e in std::fs::read_dir(&p).unwrap() {
            let path = e.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|x| x == "rs") {
                files += 1;
                let text = std::fs::read_to_string(&path).unwrap();
                for (i, line) in text.lines().enumerate() {
                    let code = line.split("//").next().unwrap();
                    for f in forbidden {
                        assert!(
                            !code.contains(f),
                            "{}:{}: `{f}` in the engine: {line}",
                            path.display(),
                            i + 1
                        );
                    }
                }
            }
        }
    }
    assert!(files > 0);
}

/// The layers that lib.rs's docs list, lowest first.
fn layers() -> Vec<Vec<String>> {
    let lib = std::fs::read_to_string("src/lib.rs").unwrap();
    let mut out = Vec::new();
    for line in lib.lines() {
        let Some(rest) = line.strip_prefix("//! ") else {
            continue;
        };
        let Some((num, names)) = rest.split_once(". ") else {
            continue;
        };
        if num.parse::<usize>() != Ok(out.len() + 1) {
            continue;
        }
        out.push(
            names
                .split(',')
                .map(|n| n.trim().trim_matches('`').to_string())
                .collect(),
        );
    }
    out
}

/// The top-level modules each top-level module of `src/` names in a
/// `crate::` path outside comments: (module, the modules it uses).
fn imports() -> Vec<(String, std::collections::BTreeSet<String>)> {
    let mut out = Vec::new();
    for e in std::fs::read_dir("src").unwrap() {
        let path = e.unwrap().path();
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        if name == "lib" || name == "main" {
            continue;
        }
        let mut files = vec![];
        let mut stack = vec![path.clone()];
        while let Some(p) = stack.pop() {
            if p.is_dir() {
                for e in std::fs::read_dir(&p).unwrap() {
                    stack.push(e.unwrap().path());
                }
            } else if p.extension().is_some_and(|x| x == "rs") {
                files.push(p);
            }
        }
        let mut used = std::collections::BTreeSet::new();
        for f in files {
            for line in std::fs::read_to_string(&f).unwrap().lines() {
                let code = line.split("//").next().unwrap();
                for (k, _) in code.match_indices("crate::") {
                    let rest = &code[k + "crate::".len()..];
                    let names: Vec<&str> = match rest.strip_prefix('{') {
                        // use crate::{a::B, c};
                        Some(g) => g.split('}').next().unwrap().split(',').collect(),
                        None => vec![rest],
                    };
                    for n in names {
                        let m: String = n
                            .trim()
                            .chars()
                            .take_while(|c| c.is_alphanumeric() || *c == '_')
                            .collect();
                        if !m.is_empty() && m != name && m != "VERSION" {
                            used.insert(m);
                        }
                    }
                }
            }
        }
        out.push((name, used));
    }
    out.sort();
    out
}

/// Every import that is not from a lower layer, and every module the
/// layers do not list.
fn violations(
    layers: &[Vec<String>],
    imports: &[(String, std::collections::BTreeSet<String>)],
) -> Vec<String> {
    let layer_of = |m: &str| layers.iter().position(|l| l.iter().any(|n| n == m));
    let mut bad = vec![];
    for (m, used) in imports {
        let Some(lm) = layer_of(m) else {
            bad.push(format!("`{m}` is in no layer of lib.rs's list"));
            continue;
        };
        for u in used {
            match layer_of(u) {
                Some(lu) if lu < lm => {}
                Some(lu) => bad.push(format!(
                    "`{m}` (layer {}) imports `{u}` (layer {}): a module may only use lower layers",
                    lm + 1,
                    lu + 1
                )),
                None => bad.push(format!("`{m}` imports `{u}`, which is in no layer")),
            }
        }
    }
    bad
}

#[test]
fn modules_import_only_from_lower_layers() {
    let layers = layers();
    assert!(layers.len() >= 5, "lib.rs lists the layers: {layers:?}");
    let imports = imports();
    assert!(imports.len() >= 15, "{imports:?}");
    let bad = violations(&layers, &imports);
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn the_layer_check_finds_a_back_edge() {
    let layers = layers();
    let mut imports = imports();
    // the engine reaching up into the step loop
    let dem = imports.iter_mut().find(|(m, _)| m == "dem").unwrap();
    dem.1.insert("session".into());
    let bad = violations(&layers, &imports);
    assert_eq!(bad.len(), 1, "{bad:?}");
    assert!(
        bad[0].contains("`dem` (layer 3) imports `session` (layer 9)"),
        "{bad:?}"
    );
}
