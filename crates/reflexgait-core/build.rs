//! The core's build identity (`reflexgait_core::BUILD`): a hash of the sources and the locked
//! dependencies that make its numbers. Every run records it (`config.resolved.toml`, `[run]
//! build`), so that a rerun on another build can say that its walk need not be bitwise the
//! recorded one. Compiler flags are not in it: the builds for x86-64-v3 and the baseline walk
//! bitwise alike by design (docs/performance.md).

use std::fs;
use std::path::{Path, PathBuf};

// FNV-1a, 64 bits: an identity, not a defence against forgery; its five lines need no crate.
struct Fnv(u64);

impl Fnv {
    fn feed(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 = (self.0 ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
}

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<PathBuf> = fs::read_dir(dir).expect("the crate's src folder").map(|e| e.expect("a folder entry").path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    sources(&root.join("src"), &mut files);
    files.push(root.join("Cargo.toml"));
    // the workspace's lock pins libm and the rest; a source tree without one hashes without it
    let lock = root.join("../../Cargo.lock");
    if lock.is_file() {
        files.push(lock.clone());
        println!("cargo:rerun-if-changed={}", lock.display());
    }
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    for f in &files {
        let name = f.strip_prefix(root).unwrap_or(f).to_string_lossy().replace('\\', "/");
        h.feed(name.as_bytes());
        // line endings as git checks them out on any platform
        h.feed(fs::read_to_string(f).expect("a source file").replace("\r\n", "\n").as_bytes());
    }
    println!("cargo:rerun-if-changed=src");
    println!("cargo:rerun-if-changed=Cargo.toml");
    println!("cargo:rustc-env=REFLEXGAIT_BUILD={}-{:016x}", env!("CARGO_PKG_VERSION"), h.0);
}
