//! What a scene's terrain must be: in metres ([`check_metres`]).

use crate::error::{Error, Result};
use crate::terrain::Heightfield;

/// A scene's terrain must be in metres, across and up: the model takes the DEM's map units
/// for metres. A DEM in degrees (a geographic CRS, as SRTM tiles come: cells a
/// ten-thousandth of a metre wide to the model) is refused with the `gdalwarp` command that
/// reprojects it to the UTM zone of its centre; one whose CRS says feet (GeoTIFF's linear
/// or vertical units key, a `.prj`'s top-level unit), or whose band's unit type does
/// (`gdal_edit.py -units ft`), with the commands that convert it. A
/// DEM with no CRS and sub-millimetre cells gets a warning (they may be degrees).
pub fn check_metres(path: &std::path::Path, dem: &Heightfield) -> Result<()> {
    let width = dem.transform.cell_width;
    if dem.crs.is_unknown() && width < 1e-3 {
        tracing::warn!(
            "{}: cells {width:.3e} wide and no CRS: if these are degrees (an arc-second is 2.78e-4), reproject the DEM to metres first (gdalwarp -t_srs EPSG:326zz, the UTM zone)",
            path.display()
        );
    }
    let not_metres =
        |u: Option<(String, f64)>| u.filter(|(_, m)| !crate::terrain::georef::is_metre(*m));
    if let Some((unit, metres)) = not_metres(dem.crs.linear_unit()) {
        return Err(Error::format(
            path,
            format!(
                "the DEM's horizontal unit is the {unit} ({metres} m) and the model needs metres: reproject it to a CRS in metres first, e.g. `gdalwarp -t_srs EPSG:326zz -r bilinear -dstnodata -9999 {} {out}` with zz the UTM zone of the area (327zz south of the equator); if its heights are in that unit too, scale them as well (`gdal_calc.py -A {out} --calc=\"A*{metres}\" --outfile OUT_m.tif`)",
                path.display(),
                out = crate::dem::suggested_output(path),
            ),
        ));
    }
    let band_unit = dem
        .crs
        .band_unit
        .as_deref()
        .and_then(|raw| Some((raw, crate::terrain::georef::height_unit_of_name(raw)?)));
    if let Some((raw, (unit, metres))) =
        band_unit.filter(|(_, (_, m))| !crate::terrain::georef::is_metre(*m))
    {
        return Err(Error::format(
            path,
            format!(
                "the DEM's height unit is the {unit} ({metres} m; its band's unit type is '{raw}') and the model needs metres: scale them first (`gdal_calc.py -A {} --calc=\"A*{metres}\" --outfile {out}`, which keeps the CRS and drops the unit type) and give {out} as [terrain] dem",
                path.display(),
                out = crate::dem::suggested_output(path),
            ),
        ));
    }
    if let Some((unit, metres)) = not_metres(dem.crs.vertical_unit()) {
        return Err(Error::format(
            path,
            format!(
                "the DEM's height unit is the {unit} ({metres} m) and the model needs metres: scale them first (`gdal_calc.py -A {} --calc=\"A*{metres}\" --outfile {out}`), give {out} its horizontal CRS alone (`gdal_edit.py -a_srs {} {out}`) and {out} as [terrain] dem",
                path.display(),
                dem.crs
                    .epsg
                    .map_or("EPSG:N".to_string(), |e| format!("EPSG:{e}")),
                out = crate::dem::suggested_output(path),
            ),
        ));
    }
    if !dem.crs.is_geographic() {
        return Ok(());
    }
    let (lon, lat) = dem
        .transform
        .cell_center(dem.cols() as f64 / 2.0 - 0.5, dem.rows() as f64 / 2.0 - 0.5);
    let utm = crate::terrain::georef::utm_epsg_of(lon, lat);
    let crs = dem
        .crs
        .epsg
        .map_or("a geographic CRS".to_string(), |e| format!("EPSG:{e}"));
    Err(Error::format(
        path,
        format!(
            "the DEM is in degrees ({crs}, cells {:.3e} degrees wide) and the model needs metres: reproject it first, e.g. `gdalwarp -t_srs EPSG:{utm} -r bilinear -dstnodata -9999 {} {out}` (UTM zone {}{}, where its centre lies; the corners the warp adds become nodata), and give {out} as [terrain] dem",
            width,
            path.display(),
            utm % 100,
            if utm < 32700 { "N" } else { "S" },
            out = crate::dem::suggested_output(path),
        ),
    ))
}
