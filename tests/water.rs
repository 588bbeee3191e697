//! `seadock render --water` and `--scene` through the binary: other waters
//! give other pixels, the same seed the same ones, random scenes are recorded
//! and repeat, and a bad scene file or water name is one line and exit
//! status 2.

mod common;

use std::path::Path;

use common::*;

/// The left image of one pair rendered into `dir` with `extra` flags.
fn left(dir: &Path, name: &str, extra: &[&str]) -> Vec<u8> {
    let out = dir.join(name);
    let out = out.to_str().unwrap();
    let mut args = vec![
        "render",
        "--out",
        out,
        "--pose",
        "500,0,0,0,0,10",
        "--seed",
        "3",
    ];
    args.extend_from_slice(extra);
    seadock_ok(&args);
    std::fs::read(format!("{out}/left/000000.png")).unwrap()
}

#[test]
fn other_waters_render_other_pairs_deterministically() {
    let dir = tempfile::tempdir().unwrap();
    let clear = left(dir.path(), "clear", &[]);
    assert_eq!(
        left(dir.path(), "clear-named", &["--water", "clear"]),
        clear
    );
    for water in ["3C", "10ftu"] {
        let a = left(dir.path(), &format!("{water}-a"), &["--water", water]);
        let b = left(dir.path(), &format!("{water}-b"), &["--water", water]);
        assert_eq!(a, b, "{water} is deterministic for a seed");
        assert_ne!(a, clear, "{water} differs from clear water");
    }
    // A scene file naming the water renders what the flag does; the flag wins.
    let scene = dir.path().join("coast.toml");
    std::fs::write(&scene, "[water]\nkind = \"jerlov\"\nwater_type = \"3C\"\n").unwrap();
    let scene = scene.to_str().unwrap();
    let by_file = left(dir.path(), "file", &["--scene", scene]);
    assert_eq!(by_file, left(dir.path(), "flag", &["--water", "3C"]));
    let overridden = left(dir.path(), "over", &["--scene", scene, "--water", "clear"]);
    assert_eq!(overridden, clear);
}

#[test]
fn bad_waters_and_scene_files_are_one_line_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    let bad = dir.path().join("typo.toml");
    std::fs::write(&bad, "[water]\nkind = \"turbid\"\nftu = 10.0\nmud = 2\n").unwrap();
    let missing = dir.path().join("missing.toml");
    for (args, needle) in [
        (vec!["--water", "4C"], "9C"),
        (vec!["--scene", bad.to_str().unwrap()], "typo.toml"),
        (vec!["--scene", missing.to_str().unwrap()], "missing.toml"),
    ] {
        let mut full = vec!["render", "--out", out, "--pose", "500,0,0,0,0,0"];
        full.extend(args);
        let run = seadock(&full);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{full:?}: {stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
        assert!(stderr.contains(needle), "{stderr:?} should name {needle:?}");
    }
}

#[test]
fn random_scenes_are_recorded_and_repeat_for_a_seed_and_take_the_water() {
    let dir = tempfile::tempdir().unwrap();
    let render = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let o = out.to_str().unwrap().to_owned();
        let mut args = vec![
            "render", "--out", &o, "--scene", "random", "--random", "3", "--seed", "8",
        ];
        args.extend_from_slice(extra);
        seadock_ok(&args);
        out
    };
    let (a, b) = (render("a", &[]), render("b", &[]));
    let truth = truth(&a);
    assert_eq!(truth.len(), 3);
    for record in &truth {
        // The contract's fields, and the scene's added beside them.
        for key in [
            "frame",
            "pose",
            "balls",
            "scene_seed",
            "objects",
            "occlusion",
        ] {
            assert!(record.get(key).is_some(), "{key} in {record}");
        }
    }
    for side in ["left", "right"] {
        for k in 0..3 {
            let name = format!("{side}/{k:06}.png");
            let (pa, pb) = (a.join(&name), b.join(&name));
            assert_eq!(
                std::fs::read(&pa).unwrap(),
                std::fs::read(&pb).unwrap(),
                "{name}"
            );
        }
    }
    // The random scenes keep the water they are given.
    let murky = render("murky", &["--water", "9C"]);
    assert_ne!(
        std::fs::read(a.join("left/000000.png")).unwrap(),
        std::fs::read(murky.join("left/000000.png")).unwrap()
    );
}
