//! Embeds the viewer page (`web/`) into the binary: writes `web_assets.rs` into
//! `OUT_DIR`, a table of every file under `web/` (its path there and its bytes, by
//! `include_bytes!`), which `src/server/page.rs` includes. A table generated here,
//! rather than one kept by hand, cannot forget a file the page references; and
//! `rerun-if-changed=web` makes cargo rebuild when a file is added, changed or removed.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn main() {
    let root = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("set by cargo"));
    let web = root.join("web");
    println!("cargo:rerun-if-changed=web");
    let mut files = Vec::new();
    collect(&web, &mut files);
    files.sort();
    let mut table = String::from("&[\n");
    for file in &files {
        let relative = file
            .strip_prefix(&web)
            .expect("collected under web/")
            .components()
            .map(|part| part.as_os_str().to_string_lossy().into_owned())
            .collect::<Vec<_>>()
            .join("/");
        // The path is spelled from the crate's own `CARGO_MANIFEST_DIR` when the crate
        // compiles, not this script's: a target directory shared by two checkouts
        // keeps this script's output, which must not point into the other checkout.
        let in_web = format!("/web/{relative}");
        writeln!(
            table,
            "    ({relative:?}, include_bytes!(concat!(env!(\"CARGO_MANIFEST_DIR\"), {in_web:?})) as &[u8]),"
        )
        .expect("writing to a String");
    }
    table.push(']');
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("set by cargo"));
    std::fs::write(out.join("web_assets.rs"), table).expect("OUT_DIR is writable");
}

/// Every regular file under `dir`, depth first; hidden files (editor swap files,
/// `.DS_Store`) are left out. A missing `web/` is an empty table.
fn collect(dir: &Path, files: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if entry.file_name().to_string_lossy().starts_with('.') {
            continue;
        }
        if path.is_dir() {
            collect(&path, files);
        } else if path.is_file() {
            files.push(path);
        }
    }
}
