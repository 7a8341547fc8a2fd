//! The bad-input corpus: files made by the test itself, each with the error it must get (or
//! the documented way it is read), through the CLI: exit code 1, one line naming the problem,
//! no panic, no output left behind. docs/robustness.md lists the same table.

mod common;

use std::path::{Path, PathBuf};

use common::lavascape;

struct Case {
    name: &'static str,
    /// Arguments, with `{IN}` and `{OUT}` replaced by the case's input and output paths.
    args: &'static [&'static str],
    /// Substring the error line must contain.
    error: &'static str,
}

fn asc(body: &str) -> Vec<u8> {
    body.as_bytes().to_vec()
}

fn tiff_bytes() -> Vec<u8> {
    std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/paper_cone.tif"))
        .expect("terrain")
}

/// A little-endian classic TIFF with `width` x `height` claimed and no real data.
fn tiff_claiming(width: u32, height: u32) -> Vec<u8> {
    let mut b = b"II*\0".to_vec();
    b.extend_from_slice(&8u32.to_le_bytes());
    let entries: [(u16, u16, u32, u32); 8] = [
        (256, 4, 1, width),
        (257, 4, 1, height),
        (258, 3, 1, 32),
        (259, 3, 1, 1),
        (262, 3, 1, 1),
        (273, 4, 1, 200),
        (278, 4, 1, height),
        (279, 4, 1, 4),
    ];
    b.extend_from_slice(&(entries.len() as u16).to_le_bytes());
    for (tag, ty, n, v) in entries {
        b.extend_from_slice(&tag.to_le_bytes());
        b.extend_from_slice(&ty.to_le_bytes());
        b.extend_from_slice(&n.to_le_bytes());
        if ty == 3 {
            b.extend_from_slice(&(v as u16).to_le_bytes());
            b.extend_from_slice(&[0, 0]);
        } else {
            b.extend_from_slice(&v.to_le_bytes());
        }
    }
    b.extend_from_slice(&0u32.to_le_bytes());
    b.resize(204, 0);
    b
}

fn scene(body: &str) -> Vec<u8> {
    format!("[terrain]\nsynthetic = \"plane\"\nsize = 30\n{body}").into_bytes()
}

const ERUPTION: &str = "[[eruption]]\nvent_cell = [15, 15]\nparticles_per_burst = 5\nburst_interval_steps = 50\nsteps = 200\n";

fn corpus() -> Vec<(Case, &'static str, Vec<u8>)> {
    let t = tiff_bytes();
    let mut flipped = t.clone();
    flipped[0] = b'J';
    let mut bad_offset = t.clone();
    bad_offset[4..8].copy_from_slice(&0xfff0_0000u32.to_le_bytes());
    let conv: &'static [&'static str] = &["convert", "{IN}", "{OUT}"];
    vec![
        (
            Case {
                name: "truncated GeoTIFF",
                args: conv,
                error: "truncated",
            },
            "tif",
            t[..t.len() / 3].to_vec(),
        ),
        (
            Case {
                name: "GeoTIFF, first byte flipped",
                args: conv,
                error: "unrecognised first bytes",
            },
            "tif",
            flipped,
        ),
        (
            Case {
                name: "GeoTIFF, IFD offset past the end",
                args: conv,
                error: "truncated",
            },
            "tif",
            bad_offset,
        ),
        (
            Case {
                name: "TIFF claiming 100000 x 100000 cells",
                args: conv,
                error: "GiB",
            },
            "tif",
            tiff_claiming(100_000, 100_000),
        ),
        (
            Case {
                name: "TIFF claiming 0 x 10 cells",
                args: conv,
                error: "TIFF",
            },
            "tif",
            tiff_claiming(0, 10),
        ),
        (
            Case {
                name: "ASCII grid claiming 10^9 x 10^9 cells",
                args: conv,
                error: "more than the limit",
            },
            "asc",
            asc(
                "ncols 1000000000\nnrows 1000000000\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n",
            ),
        ),
        (
            Case {
                name: "ASCII grid with too many values",
                args: conv,
                error: "more values than",
            },
            "asc",
            asc("ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3\n"),
        ),
        (
            Case {
                name: "ASCII grid with ncols 0",
                args: conv,
                error: "the grid is empty",
            },
            "asc",
            asc("ncols 0\nnrows 5\nxllcorner 0\nyllcorner 0\ncellsize 1\n"),
        ),
        (
            Case {
                name: "ASCII grid with a word among the values",
                args: conv,
                error: "is not a number",
            },
            "asc",
            asc("ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 x\n"),
        ),
        (
            Case {
                name: "ASCII grid without cellsize",
                args: conv,
                error: "no 'cellsize'",
            },
            "asc",
            asc("ncols 1\nnrows 1\nxllcorner 0\nyllcorner 0\n1\n"),
        ),
        (
            Case {
                name: "binary bytes named .asc",
                args: conv,
                error: "unrecognised first bytes",
            },
            "asc",
            vec![0, 1, 2, 3, 255],
        ),
        (
            Case {
                name: "empty file",
                args: conv,
                error: "empty",
            },
            "tif",
            Vec::new(),
        ),
        (
            Case {
                name: "1 x 1 DEM in a scene",
                args: &["run", "{SCENE}", "--out", "{OUT_DIR}"],
                error: "at least 2 x 2",
            },
            "asc",
            asc("ncols 1\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n5\n"),
        ),
        (
            Case {
                name: "scene: unknown key",
                args: &["run", "{IN}", "--out", "{OUT_DIR}"],
                error: "did you mean `particles_per_burst`",
            },
            "toml",
            scene(&ERUPTION.replace("particles_per_burst", "particles_per_brust")),
        ),
        (
            Case {
                name: "scene: vent outside the DEM",
                args: &["run", "{IN}", "--out", "{OUT_DIR}"],
                error: "outside the DEM",
            },
            "toml",
            scene(&ERUPTION.replace("vent_cell = [15, 15]", "vent = [500.0, 5.0]")),
        ),
        (
            Case {
                name: "scene: negative rate",
                args: &["run", "{IN}", "--out", "{OUT_DIR}"],
                error: "positive rate_m3_s",
            },
            "toml",
            scene("[[eruption]]\nvent_cell = [15, 15]\nrate_m3_s = -2.0\nsteps = 100\n"),
        ),
        (
            Case {
                name: "scene: NaN rate",
                args: &["run", "{IN}", "--out", "{OUT_DIR}"],
                error: "positive rate_m3_s",
            },
            "toml",
            scene("[[eruption]]\nvent_cell = [15, 15]\nrate_m3_s = nan\nsteps = 100\n"),
        ),
        (
            Case {
                name: "scene: an eruption with both steps and run_s",
                args: &["run", "{IN}", "--out", "{OUT_DIR}"],
                error: "give the run's length as one of steps (model time units) or run_s (seconds)",
            },
            "toml",
            scene(&format!("{ERUPTION}run_s = 10.0\n")),
        ),
        (
            Case {
                name: "scene: run_s = 0",
                args: &["run", "{IN}", "--out", "{OUT_DIR}"],
                error: "run_s must be positive (seconds), got 0",
            },
            "toml",
            scene(&ERUPTION.replace("\nsteps = 200", "\nrun_s = 0.0")),
        ),
        (
            Case {
                name: "scene: cell_size neither a number nor [width, height]",
                args: &["run", "{IN}", "--out", "{OUT_DIR}"],
                error: "or [width, height]",
            },
            "toml",
            scene(&format!("cell_size = [1, \"x\"]\n{ERUPTION}")),
        ),
        (
            Case {
                name: "convert: a vertical scale for a GeoTIFF",
                args: &["convert", "{IN}", "{OUT}", "--z-scale", "0.1"],
                error: "PNG heightmaps only",
            },
            "tif",
            t.clone(),
        ),
        (
            Case {
                name: "convert: --epsg that is no EPSG code",
                args: &["convert", "{IN}", "{OUT}", "--epsg", "999999"],
                error: "EPSG:999999 is not an EPSG code",
            },
            "tif",
            t.clone(),
        ),
        (
            Case {
                name: "scene: a PNG's vertical scale on a synthetic terrain",
                args: &["run", "{IN}", "--out", "{OUT_DIR}"],
                error: "[terrain] z_scale describes a DEM file",
            },
            "toml",
            scene(&format!("z_scale = 0.1\n{ERUPTION}")),
        ),
        (
            Case {
                name: "scene: time compression of zero",
                args: &["run", "{IN}", "--out", "{OUT_DIR}"],
                error: "compression must be a positive number",
            },
            "toml",
            scene(&format!("{ERUPTION}[time]\ncompression = 0\n")),
        ),
        (
            Case {
                name: "scene: unknown pair kernel",
                args: &["run", "{IN}", "--out", "{OUT_DIR}"],
                error: "kernel must be \"exact\" or \"fast\"",
            },
            "toml",
            scene(&format!("{ERUPTION}[model]\nkernel = \"turbo\"\n")),
        ),
        (
            Case {
                name: "scene: unknown ground heights",
                args: &["run", "{IN}", "--out", "{OUT_DIR}"],
                error: "ground_heights must be \"points\" or \"window-means\"",
            },
            "toml",
            scene(&format!("{ERUPTION}[model]\nground_heights = \"smooth\"\n")),
        ),
        (
            Case {
                name: "scene: similar_to_spacing_m without spacing_m",
                args: &["run", "{IN}", "--out", "{OUT_DIR}"],
                error: "similar_to_spacing_m needs [model] spacing_m",
            },
            "toml",
            scene(&format!("{ERUPTION}[model]\nsimilar_to_spacing_m = 0.5\n")),
        ),
        (
            Case {
                name: "scene: negative similar_to_spacing_m",
                args: &["run", "{IN}", "--out", "{OUT_DIR}"],
                error: "similar_to_spacing_m must be a positive number of metres, got -2",
            },
            "toml",
            scene(&format!(
                "{ERUPTION}[model]\nspacing_m = 1.0\nsimilar_to_spacing_m = -2\n"
            )),
        ),
        (
            Case {
                name: "scene: no eruption",
                args: &["run", "{IN}", "--out", "{OUT_DIR}"],
                error: "no [[eruption]]",
            },
            "toml",
            scene(""),
        ),
        (
            Case {
                name: "scene: output folder is a file",
                args: &["run", "{IN}", "--out", "{IN}"],
                error: "is a file",
            },
            "toml",
            scene(ERUPTION),
        ),
        (
            Case {
                name: "scene: 10^12 particles",
                args: &["run", "{IN}", "--out", "{OUT_DIR}"],
                error: "GiB",
            },
            "toml",
            scene(
                &ERUPTION
                    .replace(
                        "particles_per_burst = 5",
                        "particles_per_burst = 4000000000",
                    )
                    .replace("steps = 200", "steps = 100000"),
            ),
        ),
        (
            Case {
                name: "run: a scene file that does not exist",
                args: &["run", "{IN}.missing.toml", "--out", "{OUT_DIR}"],
                error: "the scene file does not exist",
            },
            "toml",
            scene(ERUPTION),
        ),
        (
            Case {
                name: "bench: a checkpoint that does not exist",
                args: &[
                    "bench",
                    "--scene",
                    "{IN}",
                    "--checkpoint",
                    "{IN}.missing.bin",
                ],
                error: "the checkpoint does not exist",
            },
            "toml",
            scene(ERUPTION),
        ),
        (
            Case {
                name: "bench: more particles than the machine's memory",
                args: &["bench", "--particles", "100000000000"],
                error: "100000000000 particles need about 23841.9 GiB",
            },
            "toml",
            scene(ERUPTION),
        ),
        (
            Case {
                name: "bench: a DEM larger than a synthetic terrain",
                args: &["bench", "--particles", "10", "--dem-size", "30000"],
                error: "on a plane of 30000 x 30000 1 m cells: more than the 20000",
            },
            "toml",
            scene(ERUPTION),
        ),
        (
            Case {
                name: "resume: no checkpoint in the folder",
                args: &["run", "{IN}", "--out", "{OUT_DIR}", "--resume"],
                error: "nothing to resume: no checkpoint.bin here",
            },
            "toml",
            scene(ERUPTION),
        ),
        (
            Case {
                name: "calibrate: a budget below the first simplex",
                args: &[
                    "calibrate",
                    "{SCENE}",
                    "--real",
                    "{IN}",
                    "--params",
                    "b_v",
                    "--budget",
                    "1",
                    "--out",
                    "{OUT_DIR}",
                ],
                error: "--budget 1 is less than the 2 trials of the first simplex",
            },
            "tif",
            t.clone(),
        ),
        (
            Case {
                name: "score: --map over the mapped flow",
                args: &["score", "{IN}", "{IN}", "--map", "{IN}"],
                error: "the output would overwrite the input",
            },
            "tif",
            t.clone(),
        ),
        (
            Case {
                name: "render: --out over its --dem",
                args: &["render", "{OUT_DIR}", "--dem", "{IN}", "--out", "{IN}"],
                error: "the output would overwrite the input",
            },
            "tif",
            t.clone(),
        ),
        (
            Case {
                name: "render: an image named .jpg",
                args: &["render", "{IN}", "--out", "{IN}.jpg"],
                error: "lavascape writes images as PNG; name the output .png",
            },
            "tif",
            t.clone(),
        ),
        (
            Case {
                name: "checkpoint: not a checkpoint",
                args: &["run", "{SCENE}", "--out", "{OUT_DIR}", "--resume"],
                error: "not a lavascape checkpoint",
            },
            "bin",
            b"hello".to_vec(),
        ),
        (
            Case {
                name: "checkpoint: another version's format",
                args: &["run", "{SCENE}", "--out", "{OUT_DIR}", "--resume"],
                error: "(written by another version); run the scene again (without --resume)",
            },
            "bin",
            checkpoint_bytes(lavascape::campaign::checkpoint::VERSION - 1, &[0; 16]),
        ),
        (
            Case {
                name: "checkpoint: this version's header, corrupt body",
                args: &["run", "{SCENE}", "--out", "{OUT_DIR}", "--resume"],
                error: "the checkpoint is corrupt",
            },
            "bin",
            checkpoint_bytes(lavascape::campaign::checkpoint::VERSION, &[0xff; 16]),
        ),
    ]
}

/// A checkpoint's header (magic and format version) before `body`.
fn checkpoint_bytes(version: u32, body: &[u8]) -> Vec<u8> {
    let mut b = b"LAVACKPT".to_vec();
    b.extend_from_slice(&version.to_le_bytes());
    b.extend_from_slice(body);
    b
}

#[test]
fn every_bad_input_gets_its_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (k, (case, ext, bytes)) in corpus().into_iter().enumerate() {
        let case_dir = dir.path().join(format!("case{k}"));
        std::fs::create_dir_all(&case_dir).expect("mkdir");
        let input = case_dir.join(format!("input.{ext}"));
        std::fs::write(&input, &bytes).expect("write");
        let out_dir = case_dir.join("out");
        // Scenes that run on the input DEM, or resume from the input checkpoint.
        let scene_path = case_dir.join("scene.toml");
        let dem_scene = format!("[terrain]\ndem = \"input.{ext}\"\n{ERUPTION}");
        std::fs::write(
            &scene_path,
            if ext == "bin" {
                String::from_utf8(scene(ERUPTION)).expect("utf8")
            } else {
                dem_scene
            },
        )
        .expect("write scene");
        if ext == "bin" {
            std::fs::create_dir_all(&out_dir).expect("mkdir");
            std::fs::copy(&input, out_dir.join("checkpoint.bin")).expect("copy");
        }
        let out_file = case_dir.join("output.tif");
        let sub = |a: &str| -> String {
            a.replace("{IN}", input.to_str().expect("u"))
                .replace("{OUT_DIR}", out_dir.to_str().expect("u"))
                .replace("{OUT}", out_file.to_str().expect("u"))
                .replace("{SCENE}", scene_path.to_str().expect("u"))
        };
        let args: Vec<String> = case.args.iter().map(|a| sub(a)).collect();
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = lavascape(&argv);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(
            o.status.code(),
            Some(1),
            "{}: exit {:?}, stderr {err}",
            case.name,
            o.status.code()
        );
        assert!(!err.contains("panicked"), "{}: panic: {err}", case.name);
        let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
        assert_eq!(lines.len(), 1, "{}: one error line: {err}", case.name);
        assert!(
            lines[0].contains(case.error),
            "{}: expected '{}' in: {}",
            case.name,
            case.error,
            lines[0]
        );
        assert!(!out_file.exists(), "{}: output written", case.name);
        assert!(
            !out_dir.join("report.json").exists(),
            "{}: report written",
            case.name
        );
        // A refused command leaves no folder behind either (the checkpoint cases made theirs).
        assert!(
            ext == "bin" || !out_dir.exists(),
            "{}: the output folder was created",
            case.name
        );
        let untouched: Vec<u8> = std::fs::read(&input).unwrap_or_default();
        assert_eq!(untouched, bytes, "{}: the input was modified", case.name);
        eprintln!("{:45} -> {}", case.name, lines[0]);
    }
}

#[test]
fn odd_but_valid_grids_load_as_documented() {
    let dir = tempfile::tempdir().expect("tempdir");
    let load = |name: &str, text: &str| -> lavascape::terrain::Heightfield {
        let p: PathBuf = dir.path().join(name);
        std::fs::write(&p, text).expect("write");
        lavascape::dem::read_dem(&p, &Default::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"))
            .dem
    };
    // NaN and inf heights are nodata.
    let h = load(
        "naninf.asc",
        "ncols 3\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 nan inf\n",
    );
    assert_eq!(h.nodata_count(), 2);
    assert_eq!(h.min_max(), Some((1.0, 1.0)));
    // A nodata value that appears nowhere: no nodata cells, the value kept for output.
    let h = load(
        "unused.asc",
        "ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\nNODATA_value -9999\n1 2\n",
    );
    assert_eq!((h.nodata_count(), h.nodata_value), (0, Some(-9999.0)));
    // A 1 x 1 DEM loads (info works); running on it is refused (see the corpus).
    let h = load(
        "one.asc",
        "ncols 1\nnrows 1\nxllcorner 10\nyllcorner 20\ncellsize 5\n7\n",
    );
    assert_eq!((h.cols(), h.rows(), h.get(0, 0)), (1, 1, Some(7.0)));
    assert_eq!(h.height_at(12.5, 22.5), Some(7.0));
}
