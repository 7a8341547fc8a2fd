//! A first scene for a DEM (`lavascape new-scene`): one eruption (of basalt unless another
//! preset is asked for) from the crater by the DEM's summit (or the summit, or a given
//! vent), sized to the DEM and to a particle budget, every key commented with its
//! alternatives; the caller checks it as `run` checks a scene before writing it.
//!
//! Reads: a loaded DEM (in metres) and the reader settings it was loaded with. Writes
//! nothing: returns the scene's TOML text and what was chosen.

use crate::campaign::units::{PACKING, Units};
use crate::dem::ReadOptions;
use crate::error::{Error, Result};
use crate::particles::ModelParams;
use crate::terrain::Heightfield;

use super::vent_search::{
    OtherSummit, crater, crater_depth_min, fill_levels, other_summits, summit,
};

/// What `new-scene` is asked for; `None` leaves the choice to [`draft`].
#[derive(Clone, Debug, Default)]
pub struct DraftOptions {
    /// The vent in map coordinates (default: the crater by the summit where there is one,
    /// else the summit, the highest cell away from the DEM's edges).
    pub vent: Option<(f64, f64)>,
    /// The lava erupted, m^3 (default: sized to the DEM, [`default_volume_m3`]).
    pub volume_m3: Option<f64>,
    /// The particles the eruption should emit (default [`DEFAULT_PARTICLES`]): the spacing
    /// follows from the volume.
    pub particles: Option<usize>,
    /// The model preset (default `basalt`; `paper`, `paper-fig6`).
    pub preset: Option<String>,
}

/// The particles a drafted eruption emits unless told otherwise: a run of a minute or two
/// on two cores.
pub const DEFAULT_PARTICLES: usize = 3000;

/// Where a drafted scene's vent is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum VentChoice {
    /// Where asked ([`DraftOptions::vent`]).
    Given,
    /// The deepest point of a crater by the summit, `depth` metres below the level where
    /// it spills over.
    Crater { depth: f64 },
    /// The summit: the highest cell away from the DEM's edges, where no crater by it is
    /// deeper than `crater_depth` metres (what [`draft`] asks of a crater: a fiftieth of the
    /// DEM's relief).
    Summit { crater_depth: f64 },
}

/// A drafted scene.
#[derive(Clone, Debug)]
pub struct Draft {
    /// The scene file's text.
    pub toml: String,
    /// The vent: map x, y and the ground's height there (m).
    pub vent: [f64; 3],
    /// How the vent was chosen.
    pub vent_chosen: VentChoice,
    pub volume_m3: f64,
    /// Particle spacing c, m.
    pub spacing_m: f64,
    /// How long the vent erupts and how long the run lasts, real seconds.
    pub duration_s: f64,
    pub run_s: f64,
    /// The DEM's most prominent summits but the vent's, listed in the scene's comments
    /// ([`super::OTHER_SUMMITS`] at most).
    pub other_summits: Vec<OtherSummit>,
}

/// The draft's words on how the ground reads `dem` under a ground lattice `lattice_m`
/// metres apart: nothing where its cells are too coarse for the window means to apply.
fn ground_note(dem: &Heightfield, lattice_m: f64) -> String {
    match crate::particles::ground::smoothing_steps(dem, lattice_m) {
        None => String::new(),
        Some((kx, ky)) => format!(
            "# The DEM has {kx} x {ky} cells to a ground-lattice spacing: \"window-means\" reads it\n# \
             through its means over windows of that spacing, for detail below a particle that is\n# \
             noise (vegetation, boulders); the default \"points\", its own heights.\n\
             # ground_heights = \"window-means\"\n"
        ),
    }
}

/// The draft's words on the terrain mesh of `dem`: its size, and where the DEM is larger
/// than the default `terrain_mesh_max_side`, the window means it is made of.
fn mesh_note(dem: &Heightfield) -> String {
    // 12 bytes a vertex, 13 a triangle, two triangles a cell.
    let mb = |cols: usize, rows: usize| (38.0 * cols as f64 * rows as f64 / 1e6).ceil();
    let max_side = crate::campaign::scene::DEFAULT_MESH_MAX_SIDE;
    match crate::terrain::window_means::steps_to_fit(dem, max_side) {
        1 => format!(
            "about {} MB for this DEM; one of more nodes a side than terrain_mesh_max_side\n# \
             is meshed through its window means",
            mb(dem.cols(), dem.rows())
        ),
        k => {
            let (cols, rows) =
                crate::terrain::window_means::coarse_size(dem.cols(), dem.rows(), k, k);
            format!(
                "for this DEM its window means every {k} nodes, {cols} x {rows} nodes, about {} \
                 MB\n# (terrain_mesh_max_side = {} for all its nodes, {} MB)",
                mb(cols, rows),
                dem.cols().max(dem.rows()),
                mb(dem.cols(), dem.rows())
            )
        }
    }
}

/// A volume for a first eruption on `dem`: a flow over a twentieth of its valid area, as
/// thick as the DEM is wide / 500 (0.1 to 10 m): 800 m^3 on the 200 m paper cone, 4.9e6 m^3
/// on the 3 x 4.4 km St Helens crater DEM; two significant digits.
///
/// ```
/// use lavascape::campaign::scene::default_volume_m3;
/// assert_eq!(default_volume_m3(4.0e4), 800.0);
/// assert_eq!(default_volume_m3(1.0e10), 5.0e9);
/// ```
pub fn default_volume_m3(valid_area_m2: f64) -> f64 {
    let thickness = (valid_area_m2.sqrt() / 500.0).clamp(0.1, 10.0);
    two_digits(0.05 * valid_area_m2 * thickness)
}

fn two_digits(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return x;
    }
    // Through the decimal text, so that 0.7 is 0.7 and not 0.7000000000000001.
    format!("{x:.1e}").parse().unwrap_or(x)
}

/// The scene's comment lines on [`other_summits`]: a vent line, commented, for each summit
/// and its depression; nothing where there are none.
fn other_summits_note(others: &[OtherSummit]) -> String {
    if others.is_empty() {
        return String::new();
    }
    let mut note = String::from(
        "# The DEM's other summits, the most prominent first (prominence: how far a summit\n\
         # stands above the lowest point on its way to higher ground); for a vent at one:\n",
    );
    for o in others {
        let [x, y, z] = o.at;
        note += &format!(
            "# vent = [{}, {}]    # a summit {} m high, {} m prominent\n",
            toml_number(x),
            toml_number(y),
            metres(z),
            metres(o.prominence)
        );
        if let Some([x, y, depth]) = o.depression {
            note += &format!(
                "# vent = [{}, {}]    # the floor of a closed depression by it, {} m deep\n",
                toml_number(x),
                toml_number(y),
                metres(depth)
            );
        }
    }
    note
}

/// A TOML number, as the toml crate writes it (reads back as `x`).
fn toml_number(x: f64) -> String {
    toml::Value::Float(x).to_string()
}

/// A TOML string, quoted and escaped as the toml crate writes it.
fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// The `[terrain]` keys that tell the reader what `read` told it (a heightmap's cell size,
/// corner, CRS and vertical scale), so that `run` reads the DEM as it was read here.
fn terrain_keys(read: &ReadOptions) -> String {
    let mut keys = String::new();
    if let Some(c) = read.cell_size {
        if c.width == c.height {
            keys += &format!("cell_size = {}\n", toml_number(c.width));
        } else {
            keys += &format!(
                "cell_size = [{}, {}]\n",
                toml_number(c.width),
                toml_number(c.height)
            );
        }
    }
    if let Some((x, y)) = read.origin {
        keys += &format!("origin = [{}, {}]\n", toml_number(x), toml_number(y));
    }
    if let Some(e) = read.epsg {
        keys += &format!("epsg = {e}\n");
    }
    if let Some(s) = read.z_scale {
        keys += &format!("z_scale = {}\n", toml_number(s));
    }
    if let Some(o) = read.z_offset {
        keys += &format!("z_offset = {}\n", toml_number(o));
    }
    keys
}

/// Drafts a scene for `dem` (read from `dem_ref`, the path the scene names it by, relative
/// to the scene's folder, with `read`); `out_dir` is the scene's `[output] dir`. The DEM
/// must be in metres (`check_metres` first). The vent is checked to lie on data and the
/// scene as `run` checks one, by the caller, before writing it.
pub fn draft(
    dem_ref: &str,
    dem: &Heightfield,
    read: &ReadOptions,
    out_dir: &str,
    opts: &DraftOptions,
) -> Result<Draft> {
    let t = dem.transform;
    let levels = fill_levels(dem);
    let (vent_chosen, (vx, vy)) = match opts.vent {
        Some(v) => (VentChoice::Given, v),
        None => match crater(dem, &levels) {
            Some((c, r, depth)) => (VentChoice::Crater { depth }, dem.node_xy(c, r)),
            None => {
                let no_data = || Error::invalid("the DEM has no valid cell (every cell is nodata)");
                let (c, r) = summit(dem).ok_or_else(no_data)?;
                let crater_depth = crater_depth_min(dem).ok_or_else(no_data)?;
                (VentChoice::Summit { crater_depth }, dem.node_xy(c, r))
            }
        },
    };
    let (x0, y0, x1, y1) = dem.bounds();
    if !(x0..=x1).contains(&vx) || !(y0..=y1).contains(&vy) {
        return Err(Error::invalid(format!(
            "the vent ({vx}, {vy}) is off the DEM, which spans x {x0} to {x1} and y {y0} to {y1} (map coordinates)"
        )));
    }
    let vz = dem.height_at(vx, vy).ok_or_else(|| {
        Error::invalid(format!(
            "the vent ({vx}, {vy}) is on or next to a nodata cell, or within half a cell of the DEM's edge; give one on the terrain"
        ))
    })?;
    // The vent's node: on the DEM and by data (its height is), so the nearest node is one of
    // the four around it.
    let vent_node = dem
        .nearest_node(vx, vy)
        .ok_or_else(|| Error::invalid(format!("the vent ({vx}, {vy}) is off the DEM")))?;
    let other_summits = other_summits(dem, &levels, vent_node);
    drop(levels);
    let valid = (dem.cols() * dem.rows() - dem.nodata_count()) as f64;
    let area = valid * t.cell_width * t.cell_height;
    let volume_m3 = opts.volume_m3.unwrap_or_else(|| default_volume_m3(area));
    if !(volume_m3.is_finite() && volume_m3 > 0.0) {
        return Err(Error::invalid(format!(
            "the volume must be a positive number of m^3, got {volume_m3}"
        )));
    }
    let particles = opts.particles.unwrap_or(DEFAULT_PARTICLES);
    if particles == 0 {
        return Err(Error::invalid("the eruption needs at least one particle"));
    }
    let spacing_m = two_digits((volume_m3 / (particles as f64 * PACKING)).cbrt());
    // The paper's pace, 25 particles every 250 units of model time, for the vent's
    // emission; as long again for the lava to spread and cool.
    let preset = opts.preset.as_deref().unwrap_or("basalt");
    let params = ModelParams::preset(preset)?;
    let units = Units::new(spacing_m, params.g, PACKING);
    let emitted = volume_m3 / units.particle_volume_m3;
    let duration_s = two_digits(10.0 * emitted * units.time_s);
    let run_s = 2.0 * duration_s;
    let where_from = match vent_chosen {
        VentChoice::Summit { crater_depth } => format!(
            "the summit (the highest cell away from the edges, {} m; no crater by it\n# \
             deeper than {} m, a fiftieth of the DEM's relief: where the volcano's vent is\n# \
             elsewhere, set vent below or draft again with new-scene --vent X,Y)",
            metres(vz),
            metres(crater_depth)
        ),
        VentChoice::Crater { depth } => format!(
            "the crater by the summit (its floor at {} m, {} m below where it spills)",
            metres(vz),
            metres(depth)
        ),
        VentChoice::Given => format!("the vent asked for (ground at {} m)", metres(vz)),
    };
    let toml = format!(
        r#"# A first scene for its DEM, drafted by `lavascape new-scene`: one eruption of
# {volume} m^3 of lava (the {preset} preset) from
# {where_from},
# in {particles} particles of {spacing} m. Edit any key: `lavascape run THIS.toml --quick`
# runs its first 5,000 model time units in seconds, without --quick the whole eruption.
# Every key: README.md, "Scenes".

[terrain]
dem = {dem}
{terrain_keys}# For a file without georeferencing or vertical scale: cell_size = 90.0 (or [w, h]),
# origin = [x, y] (the lower-left corner), epsg = 32610, and for a PNG z_scale and
# z_offset (metres = grey level x z_scale + z_offset).

[model]
# "basalt": the paper's model with the gravity calibrated on mapped basalt flows
# (docs/validation.md); "paper": its own parameters, per particle; "paper-fig6".
preset = {preset_key}
# Particle spacing c in metres: halving it costs about 16 times the time (8 times the
# particles, and shorter steps), docs/tradeoff.md.
spacing_m = {spacing}
{ground_note}
[[eruption]]
{others_note}# Map coordinates; or vent_cell = [col, row], vents = [[x, y], ...], fissure = [[x, y], [x, y]].
vent = [{vx}, {vy}]
# The volume erupted over duration_s real seconds; or rate_m3_s = 5.0, or a schedule
# rate_m3_s = [5.0, 12.0, 3.0] with rate_interval_s = 3600.
volume_m3 = {volume}
duration_s = {duration}
# How long the run lasts, real seconds (here the eruption and as long again to cool).
# Lava that reaches the DEM's edge leaves it (`run` warns of it): a smaller volume_m3, a
# shorter run_s or a larger DEM keeps it on the terrain.
run_s = {run}
# temperature = 1000              # at the vent, the model's scale (t_max = 1000)

# More eruptions: another [[eruption]] each, on the terrain the earlier ones built.

[output]
# Relative to this file's folder.
dir = {out_dir}
views = ["top", "bird"]
# The final DEM as a mesh, DIR/terrain_final.ply (false skips it):
# {mesh_note}.
terrain_mesh = true
terrain_mesh_max_side = {mesh_max_side}
"#,
        dem = toml_string(dem_ref),
        preset_key = toml_string(preset),
        terrain_keys = terrain_keys(read),
        volume = toml_number(volume_m3),
        spacing = toml_number(spacing_m),
        vx = toml_number(vx),
        vy = toml_number(vy),
        duration = toml_number(duration_s),
        run = toml_number(run_s),
        out_dir = toml_string(out_dir),
        mesh_note = mesh_note(dem),
        ground_note = ground_note(dem, spacing_m * params.ground.spacing),
        mesh_max_side = crate::campaign::scene::DEFAULT_MESH_MAX_SIDE,
        others_note = other_summits_note(&other_summits),
    );
    Ok(Draft {
        toml,
        vent: [vx, vy, vz],
        vent_chosen,
        volume_m3,
        spacing_m,
        duration_s,
        run_s,
        other_summits,
    })
}

/// A height for the scene's first line, to a decimetre.
fn metres(x: f64) -> String {
    format!("{x:.1}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_back_and_round_to_two_digits() {
        for x in [1.0, 0.5, 1e7, 4.9e6, 1.25e-3, 561194.9985] {
            let t: toml::Value = toml::from_str(&format!("x = {}", toml_number(x))).unwrap();
            assert_eq!(t["x"].as_float(), Some(x), "{x}");
        }
        assert_eq!(two_digits(4_876_543.0), 4_900_000.0);
        assert_eq!(two_digits(0.064_49), 0.064);
        assert_eq!(two_digits(0.7012), 0.7);
        for text in [r#"a\b"c"#, "../dems/my dem.tif", r"C:\dems\it's.tif"] {
            let t: toml::Value = toml::from_str(&format!("x = {}", toml_string(text))).unwrap();
            assert_eq!(t["x"].as_str(), Some(text), "{text}");
        }
    }
}
