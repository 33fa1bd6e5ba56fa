//! A sweep cut into shards (`--shard K/N`) and merged gives the whole sweep's files byte
//! for byte, whatever N, whatever order the shards are given in, and after a shard was
//! killed and resumed; a missing, foreign or unfinished shard is refused and nothing is
//! written.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use common::{stderr, xpdcs};

/// A grid with network dimensions: two topologies, two rates, two channel protocols.
const GRID: &str = "tests/fixtures/network-grid.toml";

fn fresh(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("xpdcs-shards-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Every file under `dir` (hidden ones included), by relative path, with its bytes.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let path = e.path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let relative = path
                    .strip_prefix(dir)
                    .unwrap()
                    .to_string_lossy()
                    .into_owned();
                out.insert(relative, std::fs::read(&path).unwrap());
            }
        }
    }
    out
}

fn ok(out: &std::process::Output, what: &str) {
    assert!(out.status.success(), "{what}: {}", stderr(out));
}

fn shard(k: usize, n: usize, dir: &Path, extra: &[&str]) -> std::process::Output {
    let id = format!("{k}/{n}");
    let mut args = vec![
        "sweep",
        GRID,
        "--shard",
        &id,
        "--out",
        dir.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    xpdcs(&args)
}

fn merge(dirs: &[PathBuf], out: &Path) -> std::process::Output {
    let mut args = vec!["sweep", "merge"];
    args.extend(dirs.iter().map(|d| d.to_str().unwrap()));
    args.extend(["--out", out.to_str().unwrap()]);
    xpdcs(&args)
}

#[test]
fn merged_shards_are_the_whole_sweep_byte_for_byte() {
    let root = fresh("identity");
    let whole = root.join("whole");
    ok(
        &xpdcs(&["sweep", GRID, "--out", whole.to_str().unwrap(), "--logs"]),
        "whole",
    );
    let expected = files(&whole);
    assert!(expected.contains_key("results.csv") && expected.keys().any(|k| k.ends_with(".svg")));
    assert!(expected.keys().any(|k| k.starts_with("logs/")));
    for n in [1, 3, 7] {
        let dirs: Vec<PathBuf> = (1..=n).map(|k| root.join(format!("n{n}-{k}"))).collect();
        let mut cells = 0;
        for (k, dir) in dirs.iter().enumerate() {
            let out = shard(k + 1, n, dir, &["--logs"]);
            ok(&out, &format!("shard {}/{n}", k + 1));
            cells += std::fs::read_dir(dir.join("cells")).map_or(0, |d| d.count());
        }
        assert_eq!(cells, 8, "N = {n}: every cell in exactly one shard");
        // Any order: the merge sorts the shards out.
        let mut given = dirs.clone();
        given.reverse();
        let merged = root.join(format!("merged-{n}"));
        let out = merge(&given, &merged);
        ok(&out, &format!("merge of {n}"));
        let said = String::from_utf8_lossy(&out.stdout);
        assert!(said.contains(&format!("{n} shards, 8 cells")), "{said}");
        let got = files(&merged);
        assert_eq!(
            got.keys().collect::<Vec<_>>(),
            expected.keys().collect::<Vec<_>>(),
            "N = {n}: the same files"
        );
        for (name, bytes) in &expected {
            if name.starts_with("logs/") {
                // Logs hold the wall clock of their run; their messages are compared by the
                // determinism tests. Here: present, and finished.
                assert!(mcap::Summary::read(&got[name]).unwrap().is_some(), "{name}");
                continue;
            }
            assert!(
                &got[name] == bytes,
                "N = {n}: {name} differs from the whole sweep's"
            );
        }
    }

    // A missing shard: exit 1, named, and nothing written.
    let partial = root.join("merged-partial");
    let dirs: Vec<PathBuf> = [1, 3]
        .iter()
        .map(|k| root.join(format!("n3-{k}")))
        .collect();
    let out = merge(&dirs, &partial);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("shard 2/3 of the sweep is missing"),
        "{}",
        stderr(&out)
    );
    assert!(!partial.exists());
    // Shards of two partitions, and one shard twice: exit 2.
    let mixed = [root.join("n3-1"), root.join("n7-2")];
    let out = merge(&mixed, &partial);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("another partition"),
        "{}",
        stderr(&out)
    );
    let twice = [root.join("n3-1"), root.join("n3-1"), root.join("n3-2")];
    let out = merge(&twice, &partial);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("are both shard 1/3"),
        "{}",
        stderr(&out)
    );
    // A shard that lost a cell is unfinished: exit 1, and --resume is the fix.
    let lost = std::fs::read_dir(root.join("n3-2/cells"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    std::fs::remove_file(&lost).unwrap();
    let dirs: Vec<PathBuf> = (1..=3).map(|k| root.join(format!("n3-{k}"))).collect();
    let out = merge(&dirs, &partial);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("shard 2/3") && stderr(&out).contains("--resume"),
        "{}",
        stderr(&out)
    );
    assert!(!partial.exists());
    // A directory that is no shard: exit 2.
    let out = merge(std::slice::from_ref(&whole), &partial);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("not a shard directory"),
        "{}",
        stderr(&out)
    );
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn a_killed_shard_resumes_and_merges_to_the_same_bytes() {
    let root = fresh("resume");
    let whole = root.join("whole");
    ok(
        &xpdcs(&["sweep", GRID, "--out", whole.to_str().unwrap()]),
        "whole",
    );
    let dir = root.join("shard");
    // One job, so cells end one by one; killed once the first is stored.
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_xpdcs"))
        .args(["sweep", GRID, "--shard", "1/1", "--jobs", "1", "--out"])
        .arg(&dir)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let started = std::time::Instant::now();
    // Whole cell files only: a cell is written to a hidden temporary file, then renamed.
    let stored = |d: &Path| {
        std::fs::read_dir(d.join("cells")).map_or(0, |e| {
            e.flatten()
                .filter(|f| !f.file_name().to_string_lossy().starts_with('.'))
                .count()
        })
    };
    while stored(&dir) == 0 {
        assert!(started.elapsed().as_secs() < 60, "no cell was stored");
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let before = stored(&dir);
    assert!(before < 8, "killed after {before} of 8 cells");
    let out = shard(1, 1, &dir, &["--resume"]);
    ok(&out, "resumed");
    assert!(
        stderr(&out).contains(&format!("{} of 8 cells", 8 - before)),
        "only the unfinished cells run: {}",
        stderr(&out)
    );
    let merged = root.join("merged");
    ok(&merge(std::slice::from_ref(&dir), &merged), "merge");
    assert_eq!(files(&merged), files(&whole));
    // --resume on another grid's shard is refused; without it the shard starts afresh.
    let out = xpdcs(&[
        "sweep",
        GRID,
        "--law",
        "pd",
        "--shard",
        "1/1",
        "--resume",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("of another grid"), "{}", stderr(&out));
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn an_estimate_runs_nothing_and_a_bad_shard_is_a_usage_error() {
    let root = fresh("estimate");
    let dir = root.join("never");
    let out = shard(2, 3, &dir, &["--estimate"]);
    ok(&out, "estimate");
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        said.contains("shard 2/3 of") && said.contains("s wall on"),
        "{said}"
    );
    assert!(!dir.exists(), "an estimate writes nothing");
    for bad in ["0/3", "4/3", "3", "a/b", "1/0"] {
        let out = xpdcs(&["sweep", GRID, "--shard", bad]);
        assert_eq!(out.status.code(), Some(2), "{bad}: {}", stderr(&out));
        assert!(stderr(&out).contains("K/N"), "{bad}: {}", stderr(&out));
    }
    // A bad config fails in every shard, and in the whole sweep, with one message.
    let bad = "tests/fixtures/bad-sweep/rate-out-of-range.toml";
    let whole = xpdcs(&["sweep", bad, "--out", dir.to_str().unwrap()]);
    assert_eq!(whole.status.code(), Some(2), "{}", stderr(&whole));
    for k in ["1/3", "3/3"] {
        let out = xpdcs(&["sweep", bad, "--shard", k, "--out", dir.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{k}: {}", stderr(&out));
        assert_eq!(stderr(&out), stderr(&whole), "{k}");
    }
    assert!(!dir.exists(), "a refused config writes nothing");
    // A shard writes only into a new, empty or shard directory.
    std::fs::write(root.join("mine.txt"), "mine").unwrap();
    let out = shard(1, 2, &root, &[]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert_eq!(
        std::fs::read_to_string(root.join("mine.txt")).unwrap(),
        "mine"
    );
    std::fs::remove_dir_all(&root).unwrap();
}
