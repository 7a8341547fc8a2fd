//! ESRI ASCII grid (`.asc`): header keys `ncols`, `nrows`, `xllcorner`|`xllcenter`,
//! `yllcorner`|`yllcenter`, `cellsize` or `dx`/`dy`, optional `NODATA_value` (keys in any case,
//! any whitespace, CRLF allowed), then `nrows` rows of `ncols` values, north row first.
//! A `.prj` beside the file gives the CRS.

use std::path::{Path, PathBuf};

use crate::dem::{ReadOptions, ReadWarning, Remedy, WriteReport, atomic, check_size};
use crate::error::{Error, Result};
use crate::terrain::Heightfield;
use crate::terrain::georef::{Crs, GeoTransform};

#[derive(Default)]
struct Header {
    ncols: Option<u64>,
    nrows: Option<u64>,
    xll: Option<(f64, bool)>, // (value, is_center)
    yll: Option<(f64, bool)>,
    cellsize: Option<f64>,
    dx: Option<f64>,
    dy: Option<f64>,
    nodata: Option<f64>,
}

/// The `.prj` path beside a grid.
pub fn prj_path(path: &Path) -> PathBuf {
    path.with_extension("prj")
}

/// Reads an ESRI ASCII grid and the `.prj` beside it.
pub fn read(path: &Path, opts: &ReadOptions) -> Result<(Heightfield, Vec<ReadWarning>)> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse(path, &bytes, opts, true)
}

/// Parses an ESRI ASCII grid from bytes; `path` names it in messages and, when `sidecars`,
/// locates the `.prj`.
pub fn parse(
    path: &Path,
    bytes: &[u8],
    opts: &ReadOptions,
    sidecars: bool,
) -> Result<(Heightfield, Vec<ReadWarning>)> {
    let text = std::str::from_utf8(bytes)
        .map_err(|_| Error::format(path, "the file is not text (not an ASCII grid)"))?;
    let mut h = Header::default();
    let mut rest = text;
    loop {
        let line_end = rest.find('\n').map_or(rest.len(), |i| i + 1);
        let line = rest[..line_end].trim();
        if line.is_empty() {
            if line_end == 0 {
                break;
            }
            rest = &rest[line_end..];
            continue;
        }
        let mut parts = line.split_whitespace();
        let key = parts.next().unwrap_or_default().to_ascii_lowercase();
        if key.starts_with(|c: char| c.is_ascii_digit() || c == '-' || c == '+' || c == '.') {
            break; // first data row
        }
        let value = parts
            .next()
            .ok_or_else(|| Error::format(path, format!("header key '{key}' has no value")))?;
        let num = || -> Result<f64> {
            value.parse::<f64>().map_err(|_| {
                Error::format(
                    path,
                    format!("header key '{key}' has a value '{value}' that is not a number"),
                )
            })
        };
        let count = || -> Result<u64> {
            value.parse::<u64>().map_err(|_| {
                Error::format(
                    path,
                    format!("header key '{key}' must be a positive whole number, got '{value}'"),
                )
            })
        };
        match key.as_str() {
            "ncols" => h.ncols = Some(count()?),
            "nrows" => h.nrows = Some(count()?),
            "xllcorner" => h.xll = Some((num()?, false)),
            "xllcenter" => h.xll = Some((num()?, true)),
            "yllcorner" => h.yll = Some((num()?, false)),
            "yllcenter" => h.yll = Some((num()?, true)),
            "cellsize" => h.cellsize = Some(num()?),
            "dx" => h.dx = Some(num()?),
            "dy" => h.dy = Some(num()?),
            "nodata_value" => h.nodata = Some(num()?),
            _ => {
                return Err(Error::format(
                    path,
                    format!(
                        "unknown header key '{key}' (expected ncols, nrows, xllcorner, yllcorner, cellsize, NODATA_value)"
                    ),
                ));
            }
        }
        rest = &rest[line_end..];
    }
    let missing = |k: &str| Error::format(path, format!("the header has no '{k}'"));
    let ncols = h.ncols.ok_or_else(|| missing("ncols"))?;
    let nrows = h.nrows.ok_or_else(|| missing("nrows"))?;
    check_size(path, ncols, nrows, opts)?;
    let (dx, dy) = match (h.cellsize, h.dx, h.dy) {
        (Some(c), _, _) => (c, c),
        (None, Some(dx), Some(dy)) => (dx, dy),
        (None, Some(dx), None) => (dx, dx),
        _ => return Err(missing("cellsize")),
    };
    if !(dx > 0.0 && dy > 0.0 && dx.is_finite() && dy.is_finite()) {
        return Err(Error::format(
            path,
            format!(
                "the cell size ({dx}, {dy}) must be positive; a negative cell size is not a valid ASCII grid"
            ),
        ));
    }
    let (xll, xc) = h.xll.ok_or_else(|| missing("xllcorner"))?;
    let (yll, yc) = h.yll.ok_or_else(|| missing("yllcorner"))?;
    let x0 = if xc { xll - dx / 2.0 } else { xll };
    let y_bottom = if yc { yll - dy / 2.0 } else { yll };
    let y0 = y_bottom + nrows as f64 * dy;

    let n = (ncols * nrows) as usize;
    let mut z = Vec::with_capacity(n);
    for tok in rest.split_ascii_whitespace() {
        if z.len() == n {
            return Err(Error::format(
                path,
                format!("more values than the header's {ncols} x {nrows} = {n}"),
            ));
        }
        let v: f64 = tok.parse().map_err(|_| {
            Error::format(
                path,
                format!("value {} ('{tok}') is not a number", z.len() + 1),
            )
        })?;
        z.push(v as f32);
    }
    if z.len() != n {
        return Err(Error::format(
            path,
            format!(
                "too few values: the header says {ncols} x {nrows} = {n}, the file has {}",
                z.len()
            ),
        ));
    }
    let mut warnings = Vec::new();
    let prj = prj_path(path);
    let crs = if sidecars && prj.is_file() {
        let wkt = std::fs::read_to_string(&prj).map_err(|e| Error::io(&prj, e))?;
        let crs = Crs::from_wkt(&wkt);
        if crs.epsg.is_none() && crs.local_name().is_none() {
            warnings.push(ReadWarning::note(format!(
                "{}: no EPSG code recognised in the WKT; it is kept verbatim",
                prj.display()
            )));
        }
        crs
    } else {
        if opts.epsg.is_none() {
            warnings.push(ReadWarning::settled_by(
                "no .prj beside the grid: CRS unknown",
                Remedy::Crs,
            ));
        }
        Crs::default()
    };
    if opts.cell_size.is_some() || opts.origin.is_some() {
        warnings.push(ReadWarning::note(
            "the header gives the cell size and corner: the cell size and origin given are ignored",
        ));
    }
    let t = GeoTransform::new(x0, y0, dx, dy).map_err(|e| Error::format(path, e.to_string()))?;
    let dem = Heightfield::new(nrows as usize, ncols as usize, z, t, crs, h.nodata)
        .map_err(|e| Error::format(path, e.to_string()))?;
    Ok((dem, warnings))
}

/// Writes an ESRI ASCII grid, and a `.prj` beside it when the CRS has a WKT form.
pub fn write(dem: &Heightfield, path: &Path) -> Result<WriteReport> {
    use std::io::Write;
    let t = dem.transform;
    // Another value where a valid cell holds the grid's own (Heightfield::nodata_to_write).
    let nodata_to_write = dem.nodata_to_write(false);
    let has_nodata = nodata_to_write.is_some();
    let nodata = nodata_to_write.unwrap_or(-9999.0);
    let io = |e| Error::io(path, e);
    atomic::write_atomic(path, |w| {
        writeln!(w, "ncols {}", dem.cols()).map_err(io)?;
        writeln!(w, "nrows {}", dem.rows()).map_err(io)?;
        writeln!(w, "xllcorner {}", t.origin_x).map_err(io)?;
        writeln!(
            w,
            "yllcorner {}",
            t.origin_y - dem.rows() as f64 * t.cell_height
        )
        .map_err(io)?;
        if t.cell_width == t.cell_height {
            writeln!(w, "cellsize {}", t.cell_width).map_err(io)?;
        } else {
            writeln!(w, "dx {}", t.cell_width).map_err(io)?;
            writeln!(w, "dy {}", t.cell_height).map_err(io)?;
        }
        if has_nodata {
            writeln!(
                w,
                "NODATA_value {}",
                crate::dem::geotiff::format_nodata(nodata)
            )
            .map_err(io)?;
        }
        let mut line = String::new();
        for row in dem.values().chunks(dem.cols()) {
            line.clear();
            for (i, v) in row.iter().enumerate() {
                if i > 0 {
                    line.push(' ');
                }
                if v.is_nan() {
                    line.push_str(&crate::dem::geotiff::format_nodata(nodata));
                } else {
                    line.push_str(&v.to_string());
                }
            }
            line.push('\n');
            w.write_all(line.as_bytes()).map_err(io)?;
        }
        Ok(())
    })?;
    let mut files = vec![path.to_path_buf()];
    let mut warnings = Vec::new();
    let prj = prj_path(path);
    match (dem.crs.wkt_for_output(), dem.crs.epsg) {
        (Some(wkt), _) => {
            atomic::write_bytes_atomic(&prj, wkt.as_bytes())?;
            files.push(prj);
        }
        (None, Some(epsg)) => warnings.push(format!(
            "no {} written: lavascape has no WKT for EPSG:{epsg} (it knows WGS 84, NAD83 and their UTM zones); `gdalsrsinfo -o wkt_esri --single-line EPSG:{epsg} > {}` writes one",
            prj.display(),
            prj.display()
        )),
        (None, None) if !dem.crs.is_unknown() => warnings.push(format!(
            "no {} written: the CRS has no EPSG code and its GeoTIFF keys have no WKT lavascape can write; `gdalsrsinfo -o wkt_esri --single-line SOURCE.tif > {}` of the GeoTIFF it came from writes one",
            prj.display(),
            prj.display()
        )),
        (None, None) => {}
    }
    Ok(WriteReport {
        files,
        warnings,
        ..Default::default()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read_str(text: &str) -> Result<Heightfield> {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("g.asc");
        std::fs::write(&p, text).expect("write");
        read(&p, &ReadOptions::default()).map(|(h, _)| h)
    }

    #[test]
    fn header_variants_crlf_tabs_case_and_centers() {
        let h = read_str("NCOLS\t3\r\nnRows 2  \r\nXLLCENTER 10\r\nyllcenter 20\r\nCellSize 2\r\nnodata_value -1\r\n1 2 3\r\n4\t-1 6 \r\n")
            .expect("valid grid");
        assert_eq!((h.cols(), h.rows()), (3, 2));
        assert_eq!(h.transform.origin_x, 9.0);
        assert_eq!(h.transform.origin_y, 19.0 + 4.0);
        assert_eq!(h.get(0, 1), Some(4.0));
        assert_eq!(h.get(1, 1), None);
        assert_eq!(h.nodata_value, Some(-1.0));
    }

    /// A CRS lavascape can describe gets a `.prj`; one it cannot is reported, not dropped
    /// silently.
    #[test]
    fn the_prj_is_written_or_its_absence_reported() {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut h = read_str("ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\n5 6\n")
            .expect("valid");
        h.crs = Crs::from_epsg(32610);
        let utm = dir.path().join("utm.asc");
        let r = write(&h, &utm).expect("write");
        assert_eq!(r.files, vec![utm.clone(), prj_path(&utm)]);
        assert!(r.warnings.is_empty(), "{:?}", r.warnings);
        h.crs = Crs::from_epsg(2193);
        let nz = dir.path().join("nz.asc");
        let r = write(&h, &nz).expect("write");
        assert_eq!(r.files, vec![nz.clone()]);
        assert!(!prj_path(&nz).exists());
        assert_eq!(r.warnings.len(), 1);
        assert!(r.warnings[0].contains("EPSG:2193") && r.warnings[0].contains("gdalsrsinfo"));
    }

    #[test]
    fn dx_dy_and_no_nodata() {
        let h = read_str("ncols 2\nnrows 1\nxllcorner 0\nyllcorner 0\ndx 3\ndy 4\n5 6\n")
            .expect("valid");
        assert_eq!(
            (h.transform.cell_width, h.transform.cell_height),
            (3.0, 4.0)
        );
        assert_eq!(h.nodata_value, None);
    }

    #[test]
    fn bad_headers_and_counts_are_named() {
        let few = read_str("ncols 3\nnrows 2\nxllcorner 0\nyllcorner 0\ncellsize 1\n1 2 3 4 5\n")
            .expect_err("too few");
        assert!(few.to_string().contains("too few values"), "{few}");
        let neg = read_str("ncols 1\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize -5\n1\n")
            .expect_err("neg");
        assert!(neg.to_string().contains("must be positive"), "{neg}");
        let nan = read_str("ncols 1\nnrows 1\nxllcorner 0\nyllcorner 0\ncellsize 1\nabc\n")
            .expect_err("nan");
        assert!(nan.to_string().contains("'abc'"), "{nan}");
    }
}
