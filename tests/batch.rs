//! `scripts/batch.sh`: a manifest of transcodes through GNU parallel (installed by
//! scripts/setup-debian.sh; without it the test is skipped unless
//! `DTM_REQUIRE_FOOTAGE=1`, as in CI).

mod common;

use std::process::Command;

use common::*;

#[test]
fn a_three_row_manifest_runs_every_row_and_lists_the_failure() {
    if Command::new("parallel").arg("--version").output().is_err() {
        assert!(
            std::env::var("DTM_REQUIRE_FOOTAGE").as_deref() != Ok("1"),
            "GNU parallel is missing: scripts/setup-debian.sh installs it"
        );
        eprintln!("skipping: GNU parallel is not installed");
        return;
    }
    let d = tmpdir("batch");
    let clip = d.join("in.mkv");
    write_clip(&clip, 12, 64, 48, 30, true);
    let still = d.join("still.png");
    write_subject(&still);
    let cfg = d.join("fast.toml");
    std::fs::write(&cfg, "[encoder]\npreset = \"ultrafast\"\n").unwrap();
    let out = |k: u32| d.join(format!("out{k}.mp4"));
    let manifest = d.join("jobs.csv");
    std::fs::write(
        &manifest,
        format!(
            "performer,subject,output,config\n{c},{s},{o1}\n# a comment\n{m},{s},{o2}\n\n{c},{s},{o3},{f}\n",
            c = clip.display(),
            s = still.display(),
            m = d.join("missing.mkv").display(),
            o1 = out(1).display(),
            o2 = out(2).display(),
            o3 = out(3).display(),
            f = cfg.display(),
        ),
    )
    .unwrap();
    let o = Command::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/batch.sh"))
        .arg(&manifest)
        .args(["-j", "2"])
        .env("DTM_RETARGET", env!("CARGO_BIN_EXE_dtm-retarget"))
        .output()
        .unwrap();
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("batch: 2 of 3 rows done"), "{e}");
    assert!(
        e.contains("failed: row 2:") && e.contains("missing.mkv"),
        "{e}"
    );
    assert_eq!(ffprobe(&out(1)).0, 12);
    assert_eq!(ffprobe(&out(3)).0, 12);
    assert!(!out(2).exists());
    // Bad usage: exit 2 with one line.
    let o = Command::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/batch.sh"))
        .arg(d.join("nope.csv"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).starts_with("error: "), "{}", stderr(&o));
}
