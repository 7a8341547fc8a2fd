//! Binary little-endian PLY: particles (x, y, z, vx, vy, vz, temperature, state) and the
//! terrain as a triangle mesh.

use std::io::{BufRead, Read, Write};
use std::path::Path;

use crate::dem::atomic;
use crate::error::{Error, Result};
use crate::terrain::Heightfield;

/// Particles in the export frame: metres from the DEM's lower-left corner, m/s.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParticleCloud {
    pub origin: [f64; 2],
    pub epsg: Option<u32>,
    pub t_max: f64,
    pub spacing_m: f64,
    pub pos: Vec<[f32; 3]>,
    pub vel: Vec<[f32; 3]>,
    pub temp: Vec<f32>,
    /// 0 fluid, 1 solid.
    pub state: Vec<u8>,
}

impl ParticleCloud {
    /// Map coordinates (metres) of every particle.
    pub fn map_positions(&self) -> Vec<[f64; 3]> {
        self.pos
            .iter()
            .map(|p| {
                [
                    self.origin[0] + p[0] as f64,
                    self.origin[1] + p[1] as f64,
                    p[2] as f64,
                ]
            })
            .collect()
    }
}

fn header_comments(w: &mut Vec<u8>, what: &str, origin: [f64; 2], epsg: Option<u32>) {
    let _ = writeln!(w, "comment lavascape {what}");
    let _ = writeln!(
        w,
        "comment x, y: metres east and north of (origin_x, origin_y), the DEM's lower-left corner, in the DEM's CRS; z: metres of elevation"
    );
    let _ = writeln!(w, "comment origin_x {}", origin[0]);
    let _ = writeln!(w, "comment origin_y {}", origin[1]);
    match epsg {
        Some(e) => {
            let _ = writeln!(w, "comment epsg {e}");
        }
        None => {
            let _ = writeln!(w, "comment epsg none");
        }
    }
}

/// Writes particles as binary little-endian PLY, atomically.
pub fn write_particles(path: &Path, cloud: &ParticleCloud) -> Result<()> {
    let n = cloud.pos.len();
    let mut b = Vec::with_capacity(256 + n * 29);
    let _ = writeln!(b, "ply\nformat binary_little_endian 1.0");
    header_comments(&mut b, "particles", cloud.origin, cloud.epsg);
    let _ = writeln!(b, "comment t_max {}", cloud.t_max);
    let _ = writeln!(b, "comment spacing_m {}", cloud.spacing_m);
    let _ = writeln!(
        b,
        "comment vx, vy, vz: m/s; temperature: the model's scale (eq. 12 uses t_max); state: 0 fluid, 1 solid"
    );
    let _ = writeln!(b, "element vertex {n}");
    for p in ["x", "y", "z", "vx", "vy", "vz", "temperature"] {
        let _ = writeln!(b, "property float {p}");
    }
    let _ = writeln!(b, "property uchar state\nend_header");
    for i in 0..n {
        for v in cloud.pos[i]
            .iter()
            .chain(&cloud.vel[i])
            .chain(std::iter::once(&cloud.temp[i]))
        {
            b.extend_from_slice(&v.to_le_bytes());
        }
        b.push(cloud.state[i]);
    }
    atomic::write_bytes_atomic(path, &b)
}

/// Reads a particle PLY written by [`write_particles`].
pub fn read_particles(path: &Path) -> Result<ParticleCloud> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut r = std::io::BufReader::new(file);
    let mut cloud = ParticleCloud::default();
    let mut n = None;
    let mut line = String::new();
    let bad = |m: &str| Error::format(path, m.to_string());
    // The vertex properties as written by `write_particles`, and the other elements named.
    let mut props: Vec<String> = Vec::new();
    let mut others: Vec<String> = Vec::new();
    let mut in_vertex = false;
    loop {
        line.clear();
        if r.read_line(&mut line).map_err(|e| Error::io(path, e))? == 0 {
            return Err(bad("the PLY header has no end_header"));
        }
        let t = line.trim();
        let mut parts = t.split_whitespace();
        match (parts.next(), parts.next(), parts.next()) {
            (Some("end_header"), _, _) => break,
            (Some("format"), Some(f), _) if f != "binary_little_endian" => {
                return Err(bad(
                    "only binary_little_endian PLY written by lavascape is read",
                ));
            }
            (Some("element"), Some("vertex"), Some(c)) => {
                n = c.parse::<usize>().ok();
                in_vertex = true;
            }
            (Some("element"), Some(other), _) => {
                others.push(other.to_string());
                in_vertex = false;
            }
            (Some("property"), Some(_), Some(_)) if in_vertex => {
                props.push(t.trim_start_matches("property").trim().to_string());
            }
            (Some("comment"), Some("origin_x"), Some(v)) => {
                cloud.origin[0] = v.parse().map_err(|_| bad("bad origin_x"))?
            }
            (Some("comment"), Some("origin_y"), Some(v)) => {
                cloud.origin[1] = v.parse().map_err(|_| bad("bad origin_y"))?
            }
            (Some("comment"), Some("epsg"), Some(v)) => cloud.epsg = v.parse().ok(),
            (Some("comment"), Some("t_max"), Some(v)) => {
                cloud.t_max = v.parse().map_err(|_| bad("bad t_max"))?
            }
            (Some("comment"), Some("spacing_m"), Some(v)) => {
                cloud.spacing_m = v.parse().map_err(|_| bad("bad spacing_m"))?
            }
            _ => {}
        }
    }
    let n = n.ok_or_else(|| bad("the PLY has no vertex element"))?;
    const PROPERTIES: [&str; 8] = [
        "float x",
        "float y",
        "float z",
        "float vx",
        "float vy",
        "float vz",
        "float temperature",
        "uchar state",
    ];
    if props != PROPERTIES || !others.is_empty() {
        let what = if others.iter().any(|e| e == "face") {
            "a mesh (it has faces: terrain_final.ply is the terrain's), not particles".to_string()
        } else {
            format!("its vertices hold ({})", props.join(", "))
        };
        return Err(bad(&format!(
            "not a lavascape particle PLY: {what}; particles.ply and particles_final.ply hold \
             x, y, z, vx, vy, vz, temperature (floats) and state (uchar)"
        )));
    }
    let mut rec = [0u8; 29];
    for _ in 0..n {
        r.read_exact(&mut rec)
            .map_err(|_| bad("the PLY is truncated"))?;
        let f = |i: usize| {
            f32::from_le_bytes([rec[4 * i], rec[4 * i + 1], rec[4 * i + 2], rec[4 * i + 3]])
        };
        cloud.pos.push([f(0), f(1), f(2)]);
        cloud.vel.push([f(3), f(4), f(5)]);
        cloud.temp.push(f(6));
        cloud.state.push(rec[28]);
    }
    Ok(cloud)
}

/// Writes the terrain as a PLY triangle mesh (two triangles per cell between valid nodes),
/// in a local frame with its origin at `origin` (map coordinates): the particles' frame is
/// the DEM's lower-left corner, `dem.bounds()`' first two, which a mesh of the DEM's window
/// means ([`crate::terrain::window_means::fitted`]) has to be given, its own corner lying
/// elsewhere. Streamed to the file (its vertices numbered from the valid nodes, one row of
/// them at a time): a 5,000 x 5,000 DEM's 950 MB mesh was built in memory whole, 2.4 GB at
/// the peak of a run.
pub fn write_terrain_mesh(path: &Path, dem: &Heightfield, origin: [f64; 2]) -> Result<()> {
    let [x0, y0] = origin;
    let (cols, rows) = (dem.cols(), dem.rows());
    let valid = |c: usize, r: usize| dem.get(c, r).is_some();
    let vertices: usize = (0..rows)
        .map(|r| (0..cols).filter(|&c| valid(c, r)).count())
        .sum();
    let triangles = |r: usize, c: usize| {
        let q = [
            valid(c, r),
            valid(c + 1, r),
            valid(c, r + 1),
            valid(c + 1, r + 1),
        ];
        [[q[0], q[2], q[1]], [q[1], q[2], q[3]]].map(|t| t.iter().all(|&v| v))
    };
    let faces: usize = (0..rows.saturating_sub(1))
        .map(|r| {
            (0..cols.saturating_sub(1))
                .map(|c| triangles(r, c).iter().filter(|&&t| t).count())
                .sum::<usize>()
        })
        .sum();
    if vertices > u32::MAX as usize {
        return Err(Error::invalid(format!(
            "{}: the DEM has {vertices} valid nodes, more than a PLY mesh's int indices hold",
            path.display()
        )));
    }
    let mut head = Vec::with_capacity(512);
    let _ = writeln!(head, "ply\nformat binary_little_endian 1.0");
    header_comments(&mut head, "terrain mesh", [x0, y0], dem.crs.epsg);
    let _ = writeln!(
        head,
        "element vertex {vertices}\nproperty float x\nproperty float y\nproperty float z"
    );
    let _ = writeln!(
        head,
        "element face {faces}\nproperty list uchar int vertex_indices\nend_header"
    );
    let io = |e: std::io::Error| Error::io(path, e);
    atomic::write_atomic(path, |w| {
        w.write_all(&head).map_err(io)?;
        for r in 0..rows {
            for c in 0..cols {
                if let Some(z) = dem.get(c, r) {
                    let (x, y) = dem.node_xy(c, r);
                    for v in [(x - x0) as f32, (y - y0) as f32, z as f32] {
                        w.write_all(&v.to_le_bytes()).map_err(io)?;
                    }
                }
            }
        }
        // Each row's first vertex index, from the valid nodes above it.
        let mut row_start = 0u32;
        let mut this_row: Vec<u32> = vec![u32::MAX; cols];
        let mut next_row: Vec<u32> = vec![u32::MAX; cols];
        let number = |row: &mut Vec<u32>, r: usize, start: &mut u32| {
            for (c, slot) in row.iter_mut().enumerate() {
                *slot = if valid(c, r) {
                    *start += 1;
                    *start - 1
                } else {
                    u32::MAX
                };
            }
        };
        if rows > 0 {
            number(&mut this_row, 0, &mut row_start);
        }
        for r in 0..rows.saturating_sub(1) {
            number(&mut next_row, r + 1, &mut row_start);
            for c in 0..cols.saturating_sub(1) {
                let q = [this_row[c], this_row[c + 1], next_row[c], next_row[c + 1]];
                // Counter-clockwise seen from above (normals up).
                for t in [[q[0], q[2], q[1]], [q[1], q[2], q[3]]] {
                    if t.iter().all(|&i| i != u32::MAX) {
                        w.write_all(&[3]).map_err(io)?;
                        for i in t {
                            w.write_all(&(i as i32).to_le_bytes()).map_err(io)?;
                        }
                    }
                }
            }
            std::mem::swap(&mut this_row, &mut next_row);
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn particles_round_trip() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("p.ply");
        let cloud = ParticleCloud {
            origin: [561194.5, 5115054.25],
            epsg: Some(26910),
            t_max: 1000.0,
            spacing_m: 10.0,
            pos: vec![[1.0, 2.0, 3.0], [4.5, 5.5, 6.5]],
            vel: vec![[0.1, 0.2, 0.3], [0.0, 0.0, -1.0]],
            temp: vec![1000.0, 12.5],
            state: vec![0, 1],
        };
        write_particles(&p, &cloud).expect("write");
        assert_eq!(read_particles(&p).expect("read"), cloud);
        assert_eq!(cloud.map_positions()[1], [561199.0, 5115059.75, 6.5]);
    }

    #[test]
    fn a_terrain_mesh_with_nodata_numbers_its_vertices_and_faces_consistently() {
        use crate::terrain::{Crs, GeoTransform};
        // 4 x 3 nodes of 2 m, node (1, 1) nodata: 11 vertices; of the 6 cells' 12 triangles
        // the 6 that touch (1, 1), in the 4 cells around it, are left out.
        let mut z: Vec<f32> = (0..12).map(|k| k as f32).collect();
        z[4 + 1] = f32::NAN;
        let t = GeoTransform::new(100.0, 206.0, 2.0, 2.0).expect("t");
        let dem = Heightfield::new(3, 4, z, t, Crs::local_metres("t"), None).expect("dem");
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("m.ply");
        let (x0, y0, _, _) = dem.bounds();
        write_terrain_mesh(&path, &dem, [x0, y0]).expect("write");
        let bytes = std::fs::read(&path).expect("read");
        let end = b"end_header\n";
        let at = bytes
            .windows(end.len())
            .position(|w| w == end)
            .expect("header")
            + end.len();
        let head = String::from_utf8_lossy(&bytes[..at]);
        assert!(head.contains("element vertex 11\n") && head.contains("element face 6\n"));
        let f = |k: usize| f32::from_le_bytes(bytes[k..k + 4].try_into().expect("4"));
        let verts: Vec<[f32; 3]> = (0..11)
            .map(|v| [f(at + 12 * v), f(at + 12 * v + 4), f(at + 12 * v + 8)])
            .collect();
        // The vertices in row order, nodata skipped: their heights are the grid's values.
        let want: Vec<f32> = (0..12).filter(|&k| k != 5).map(|k| k as f32).collect();
        assert_eq!(verts.iter().map(|v| v[2]).collect::<Vec<_>>(), want);
        let faces = at + 12 * 11;
        assert_eq!(bytes.len(), faces + 6 * 13);
        for k in 0..6 {
            let rec = &bytes[faces + 13 * k..faces + 13 * (k + 1)];
            assert_eq!(rec[0], 3);
            let idx = |i: usize| {
                i32::from_le_bytes(rec[1 + 4 * i..5 + 4 * i].try_into().expect("4")) as usize
            };
            let [a, b, c] = [0, 1, 2].map(|i| verts[idx(i)]);
            // A triangle of one cell's corners, counter-clockwise seen from above.
            for p in [a, b, c] {
                assert!((p[0] - a[0]).abs() <= 2.0 && (p[1] - a[1]).abs() <= 2.0);
            }
            let cross = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
            assert!(cross > 0.0, "face {k} is clockwise");
        }
    }
}
