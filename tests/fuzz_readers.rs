//! A bounded mutation fuzz run of every reader (GeoTIFF, ASCII grid, PNG, scene TOML,
//! checkpoint), seeded with the real files in ../shared/terrains and files lavascape writes.
//! Every input must give Ok or a clean Err, never a panic. CI runs this (a minute in all);
//! the cargo-fuzz targets in fuzz/ run the same entry points for longer (docs/robustness.md).

mod common;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::time::{Duration, Instant};

use lavascape::campaign::Scene;
use lavascape::campaign::checkpoint::Checkpoint;
use lavascape::dem::{DemFormat, ReadOptions, read_dem_bytes};

/// xorshift64*: deterministic, so a failure reproduces from its iteration number.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// One to four mutations: bit flips, interesting bytes, truncation, chunk duplication or
/// removal, random insertions, and (for text) number replacement.
fn mutate(rng: &mut Rng, seed: &[u8], text: bool) -> Vec<u8> {
    let mut d = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        if d.is_empty() {
            d.push(rng.next() as u8);
        }
        let at = rng.below(d.len());
        match rng.below(if text { 8 } else { 7 }) {
            0 => d[at] ^= 1 << rng.below(8),
            1 => d[at] = [0, 0xff, 0x7f, 0x80, 1][rng.below(5)],
            2 => d.truncate(at),
            3 => {
                let len = rng.below(64).min(d.len() - at);
                let chunk = d[at..at + len].to_vec();
                let to = rng.below(d.len());
                d.splice(to..to, chunk);
            }
            4 => {
                let len = rng.below(64).min(d.len() - at);
                d.drain(at..at + len);
            }
            5 => {
                let n = 1 + rng.below(8);
                let bytes: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                d.splice(at..at, bytes);
            }
            6 => {
                // A 4-byte little-endian integer set to an extreme (sizes, offsets, counts).
                if at + 4 <= d.len() {
                    let v = [0u32, 1, 0xffff, 0xffff_ffff, 0x7fff_ffff, 65536][rng.below(6)];
                    d[at..at + 4].copy_from_slice(&v.to_le_bytes());
                }
            }
            _ => {
                // Text: replace the number around `at` with an extreme one.
                let word = [
                    "-1",
                    "0",
                    "1e308",
                    "NaN",
                    "-inf",
                    "99999999999",
                    "4294967296",
                    "-0.0",
                ][rng.below(8)];
                let start = d[..at]
                    .iter()
                    .rposition(|b| b.is_ascii_whitespace() || *b == b'=')
                    .map_or(0, |i| i + 1);
                let end = d[at..]
                    .iter()
                    .position(|b| b.is_ascii_whitespace())
                    .map_or(d.len(), |i| at + i);
                d.splice(start..end, word.bytes());
            }
        }
    }
    d
}

/// Fuzzes `target` on mutations of `seeds` for `iterations` or `budget`, whichever ends first.
fn fuzz(
    name: &str,
    seeds: &[Vec<u8>],
    text: bool,
    iterations: usize,
    budget: Duration,
    target: impl Fn(&[u8]),
) -> usize {
    assert!(!seeds.is_empty(), "{name}: no seeds");
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15 ^ name.len() as u64);
    // `LAVASCAPE_FUZZ_SECONDS=N` turns the bounded CI run into a long one:
    // N seconds per target, no iteration cap (docs/robustness.md).
    let (iterations, budget) = match std::env::var("LAVASCAPE_FUZZ_SECONDS")
        .ok()
        .and_then(|s| s.parse::<u64>().ok())
    {
        Some(secs) => (usize::MAX, Duration::from_secs(secs)),
        None => (iterations, budget),
    };
    let start = Instant::now();
    let mut n = 0;
    for s in seeds {
        let r = catch_unwind(AssertUnwindSafe(|| target(s)));
        assert!(r.is_ok(), "{name}: panicked on a seed");
    }
    while n < iterations && start.elapsed() < budget {
        let seed = &seeds[rng.below(seeds.len())];
        let input = mutate(&mut rng, seed, text);
        if catch_unwind(AssertUnwindSafe(|| target(&input))).is_err() {
            let path = std::env::temp_dir().join(format!("lavascape-fuzz-{name}-{n}.bin"));
            let _ = std::fs::write(&path, &input);
            panic!(
                "{name}: panic at iteration {n}; input saved to {}",
                path.display()
            );
        }
        n += 1;
    }
    eprintln!(
        "{name}: {n} inputs, {} seeds, {:.1} s, no panic",
        seeds.len(),
        start.elapsed().as_secs_f64()
    );
    n
}

fn opts() -> ReadOptions {
    // Keep what a mutated header can make the readers allocate small.
    ReadOptions {
        max_cells: Some(4_000_000),
        ..Default::default()
    }
}

fn read_all(dir: &Path, names: &[&str]) -> Vec<Vec<u8>> {
    names
        .iter()
        .filter_map(|n| std::fs::read(dir.join(n)).ok())
        .collect()
}

const ITER: usize = 200_000;
const BUDGET: Duration = Duration::from_secs(10);

#[test]
fn fuzz_geotiff() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut seeds = read_all(&root.join("terrains"), &["plane.tif", "incline.tif"]);
    if let Some(t) = common::terrains() {
        seeds.extend(read_all(
            &t,
            &["marcath/topography.tif", "st-helens-dome/msh_2.tif"],
        ));
    }
    let label = Path::new("fuzz.tif");
    fuzz("geotiff", &seeds, false, ITER, BUDGET, |b| {
        let _ = read_dem_bytes(label, b, DemFormat::GeoTiff, &opts());
    });
}

#[test]
fn fuzz_ascii_grid() {
    let mut seeds = vec![b"ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\nNODATA_value -9999\n1 2 3\n4 -9999 6\n".to_vec()];
    if let Some(t) = common::terrains() {
        seeds.extend(read_all(&t, &["kilauea/topo.asc"]));
    }
    let label = Path::new("fuzz.asc");
    fuzz("ascii", &seeds, true, ITER, BUDGET, |b| {
        let _ = read_dem_bytes(label, b, DemFormat::AsciiGrid, &opts());
    });
}

#[test]
fn fuzz_png() {
    let dir = tempfile::tempdir().expect("tempdir");
    let small = dir.path().join("small.png");
    let dem = lavascape::terrain::synthetic::PaperCone {
        size: 32,
        ..Default::default()
    }
    .build()
    .expect("dem");
    lavascape::dem::write_dem(&dem, &small).expect("png");
    let mut seeds = read_all(dir.path(), &["small.png"]);
    if let Some(t) = common::terrains() {
        seeds.extend(read_all(&t, &["fuji/fuji_scoped.png"]));
    }
    let label = Path::new("fuzz.png");
    fuzz("png", &seeds, false, ITER / 4, BUDGET, |b| {
        let _ = read_dem_bytes(label, b, DemFormat::Png, &opts());
    });
}

#[test]
fn fuzz_scene_toml() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let seeds = read_all(
        &root.join("examples"),
        &[
            "paper_fig4.toml",
            "campaign_cone.toml",
            "st_helens_campaign.toml",
        ],
    );
    fuzz("scene", &seeds, true, ITER, BUDGET, |b| {
        if let Ok(text) = std::str::from_utf8(b)
            && let Ok(scene) = Scene::from_toml(text, root)
        {
            let _ = scene.model_params();
        }
    });
}

#[test]
fn fuzz_checkpoint() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = "[terrain]\nsynthetic = \"plane\"\nsize = 24\n[[eruption]]\nvent_cell = [12, 12]\nparticles_per_burst = 5\nburst_interval_steps = 50\nsteps = 300\n[output]\nviews = []\ncheckpoint_every = 100\n";
    let s = Scene::from_toml(scene, root).expect("scene");
    lavascape::campaign::run_campaign(&s, dir.path(), &Default::default(), &mut |_, _| {})
        .expect("run");
    let seeds = read_all(dir.path(), &["checkpoint.bin"]);
    let label = Path::new("fuzz.bin");
    fuzz("checkpoint", &seeds, false, ITER, BUDGET, |b| {
        let _ = Checkpoint::from_bytes(label, b);
    });
}
