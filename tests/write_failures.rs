//! Failed writes (a full disk, a read-only filesystem: small tmpfs mounts, as root) leave the
//! previous output intact and say what failed; Ctrl-C saves a checkpoint that resumes; a
//! closed stdout pipe ends a command quietly.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// A tmpfs mounted for the test, unmounted on drop.
struct Mount(PathBuf);
impl Mount {
    fn new(dir: &Path, opts: &str) -> Option<Mount> {
        std::fs::create_dir_all(dir).ok()?;
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", opts, "tmpfs"])
            .arg(dir)
            .status()
            .is_ok_and(|s| s.success());
        ok.then(|| Mount(dir.to_path_buf()))
    }
}
impl Drop for Mount {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

fn tmp_names(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.contains(".tmp-"))
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn a_full_disk_or_read_only_folder_keeps_the_previous_output() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let small = root.join("terrains/plane.tif");
    let big = root.join("terrains/paper_cone.tif");
    let dir = tempfile::tempdir().expect("tempdir");
    let mnt = dir.path().join("full");
    let Some(_m) = Mount::new(&mnt, "size=256k") else {
        eprintln!(
            "SKIPPED: cannot mount a tmpfs here (needs root); the atomic-write unit tests cover the logic"
        );
        return;
    };
    let out = mnt.join("out.asc");
    let o = common::lavascape(&[
        "convert",
        small.to_str().expect("u"),
        out.to_str().expect("u"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let before = std::fs::read(&out).expect("previous output");
    // The plane as an ASCII grid is 80 KB; the cone is ~400 KB and cannot fit in 256 KB.
    let o = common::lavascape(&[
        "convert",
        big.to_str().expect("u"),
        out.to_str().expect("u"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("out.asc") && err.to_lowercase().contains("no space left"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(&out).expect("still there"),
        before,
        "the previous output changed"
    );
    assert!(
        tmp_names(&mnt).is_empty(),
        "temporary files left: {:?}",
        tmp_names(&mnt)
    );

    let ro = dir.path().join("ro");
    let Some(_r) = Mount::new(&ro, "size=64k,ro") else {
        return;
    };
    let target = ro.join("x.tif");
    let o = common::lavascape(&[
        "convert",
        small.to_str().expect("u"),
        target.to_str().expect("u"),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("x.tif") && err.to_lowercase().contains("read-only"),
        "{err}"
    );
}

#[test]
fn ctrl_c_saves_a_checkpoint_and_resumes_to_the_same_dem() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = format!(
        "[terrain]\ndem = \"{}\"\n[output]\ncheckpoint_every = 0\nviews = []\n[[eruption]]\nvent_cell = [99.5, 99.5]\nparticles_per_burst = 25\nburst_interval_steps = 250\nsteps = 5000\n",
        root.join("terrains/paper_cone.tif").display()
    );
    let scene_path = dir.path().join("s.toml");
    std::fs::write(&scene_path, &scene).expect("write");
    let bin = env!("CARGO_BIN_EXE_lavascape");
    let (whole, cut) = (dir.path().join("whole"), dir.path().join("cut"));
    assert!(
        Command::new(bin)
            .args([
                "run",
                scene_path.to_str().expect("u"),
                "-q",
                "--out",
                whole.to_str().expect("u")
            ])
            .status()
            .expect("run")
            .success()
    );
    let child = Command::new(bin)
        .args([
            "run",
            scene_path.to_str().expect("u"),
            "-q",
            "--out",
            cut.to_str().expect("u"),
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    // No periodic checkpoints: wait until the run is under way, then interrupt it.
    let start = Instant::now();
    while !cut.is_dir() {
        assert!(start.elapsed() < Duration::from_secs(30));
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status()
            .expect("kill")
            .success()
    );
    let out = child.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(
        err.contains("interrupted") && err.contains("--resume"),
        "{err}"
    );
    let c = lavascape::campaign::checkpoint::Checkpoint::load(&cut.join("checkpoint.bin"))
        .expect("checkpoint saved on Ctrl-C");
    assert!(c.in_progress.is_some(), "saved mid-eruption");
    assert!(
        Command::new(bin)
            .args([
                "run",
                scene_path.to_str().expect("u"),
                "-q",
                "--resume",
                "--out",
                cut.to_str().expect("u")
            ])
            .status()
            .expect("resume")
            .success()
    );
    let v = |p: PathBuf| {
        lavascape::dem::read_dem(&p, &Default::default())
            .expect("dem")
            .dem
            .values()
            .to_vec()
    };
    assert_eq!(v(cut.join("dem_final.tif")), v(whole.join("dem_final.tif")));
}

/// `lavascape bench | head -1` where the reader is gone before bench prints: the command
/// ends on SIGPIPE, as other tools do, without a panic's message on stderr.
#[cfg(unix)]
#[test]
fn a_closed_stdout_pipe_ends_the_command_without_a_panic() {
    use std::os::unix::process::ExitStatusExt;
    use std::process::Stdio;
    let bin = env!("CARGO_BIN_EXE_lavascape");
    let mut child = Command::new(bin)
        .args(["bench", "--particles", "2000", "--steps", "20"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("bench");
    // The read end closes at once; bench prints only after building and timing the block.
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(out.status.signal(), Some(libc::SIGPIPE), "{:?}", out.status);
}
