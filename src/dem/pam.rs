//! GDAL's PAM sidecar (`NAME.aux.xml`): where GDAL keeps what a format cannot hold itself. A
//! PNG written by `gdal_translate -of PNG` has its CRS and geotransform there (no world file
//! unless asked for), and a band's nodata value, scale, offset and unit type when it has them;
//! so has a GeoTIFF written with `-co PROFILE=BASELINE` (no GeoTIFF or GDAL tags).
//!
//! Reads: `NAME.aux.xml` beside `NAME`. Writes nothing (`dem::write_dem` removes one of an
//! older file of the name).

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::terrain::georef::GeoTransform;

/// What a PAM sidecar says of a single-band raster (all in GDAL's terms).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Pam {
    /// The CRS as WKT (`<SRS>`).
    pub srs_wkt: Option<String>,
    /// GDAL's geotransform: top-left x, pixel width, row rotation, top-left y, column
    /// rotation, pixel height (negative for north-up).
    pub geotransform: Option<[f64; 6]>,
    /// Band 1's nodata value, scale, offset and unit type.
    pub nodata: Option<f64>,
    pub scale: Option<f64>,
    pub offset: Option<f64>,
    pub unit_type: Option<String>,
}

/// `NAME.aux.xml` beside `NAME`.
pub fn pam_path(path: &Path) -> PathBuf {
    crate::dem::beside(path, ".aux.xml")
}

/// The PAM sidecar of `path`, where it has one.
pub fn read_beside(path: &Path) -> Result<Option<Pam>> {
    let pam = pam_path(path);
    if !pam.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&pam).map_err(|e| Error::io(&pam, e))?;
    parse(&text).map(Some).map_err(|m| {
        Error::format(
            &pam,
            format!(
                "{m}; this GDAL sidecar says how to read {} (its placement, CRS, nodata or scale): correct it, or remove it where the file says those itself",
                path.display()
            ),
        )
    })
}

/// The placement the PAM geotransform of `raster` gives, north-up only (`file`, the sidecar,
/// names it in messages).
pub fn north_up(file: &Path, raster: &Path, gt: [f64; 6]) -> Result<GeoTransform> {
    if gt[2] != 0.0 || gt[4] != 0.0 {
        return Err(Error::format(
            file,
            "the geotransform is rotated; lavascape needs a north-up grid (warp it with `gdalwarp`)",
        ));
    }
    if !(gt[1] > 0.0 && gt[5] < 0.0) {
        return Err(Error::format(
            file,
            format!(
                "the grid (GDAL's pixel size ({}, {})) is not north-up; `gdalwarp {} {out}` writes one that is",
                gt[1],
                gt[5],
                raster.display(),
                out = crate::dem::suggested_output(raster),
            ),
        ));
    }
    GeoTransform::new(gt[0], gt[3], gt[1], -gt[5]).map_err(|e| Error::format(file, e.to_string()))
}

/// Parses a PAM document.
///
/// ```
/// use lavascape::dem::pam::parse;
/// let pam = parse(r#"<PAMDataset>
///   <SRS>LOCAL_CS[&quot;site&quot;,UNIT[&quot;metre&quot;,1]]</SRS>
///   <GeoTransform> 1.0e+02, 2.0, 0.0, 5.0e+02, 0.0, -2.0</GeoTransform>
///   <PAMRasterBand band="1"><NoDataValue>0</NoDataValue><Offset>100</Offset><Scale>0.1</Scale></PAMRasterBand>
/// </PAMDataset>"#).unwrap();
/// assert_eq!(pam.srs_wkt.as_deref(), Some(r#"LOCAL_CS["site",UNIT["metre",1]]"#));
/// assert_eq!(pam.geotransform, Some([100.0, 2.0, 0.0, 500.0, 0.0, -2.0]));
/// assert_eq!((pam.nodata, pam.scale, pam.offset), (Some(0.0), Some(0.1), Some(100.0)));
/// ```
pub fn parse(xml: &str) -> std::result::Result<Pam, String> {
    let number = |what: &str, text: &str| -> std::result::Result<f64, String> {
        let t = text.trim();
        if t.eq_ignore_ascii_case("nan") {
            return Ok(f64::NAN);
        }
        t.parse::<f64>()
            .map_err(|_| format!("its {what} '{t}' is not a number"))
    };
    let mut pam = Pam {
        srs_wkt: element(xml, "SRS")
            .map(unescape)
            .filter(|s| !s.trim().is_empty()),
        ..Pam::default()
    };
    if let Some(gt) = element(xml, "GeoTransform") {
        let v = gt
            .split(',')
            .map(|t| number("GeoTransform", t))
            .collect::<std::result::Result<Vec<_>, _>>()?;
        pam.geotransform = Some(
            <[f64; 6]>::try_from(v)
                .map_err(|v| format!("its GeoTransform has {} numbers, not 6", v.len()))?,
        );
    }
    // Band 1's section (the dataset's other bands are no heights).
    let band = xml
        .split("<PAMRasterBand")
        .skip(1)
        .find(|b| {
            let head = b.split('>').next().unwrap_or("");
            head.contains("band=\"1\"") || !head.contains("band=")
        })
        .map(|b| b.split("</PAMRasterBand>").next().unwrap_or(b));
    if let Some(band) = band {
        let num = |name: &str| element(band, name).map(|t| number(name, t)).transpose();
        pam.nodata = num("NoDataValue")?;
        pam.scale = num("Scale")?;
        pam.offset = num("Offset")?;
        pam.unit_type = element(band, "UnitType")
            .map(|t| unescape(t).trim().to_string())
            .filter(|t| !t.is_empty());
    }
    Ok(pam)
}

/// The text of the first `<name>` or `<name attr...>` element.
fn element<'a>(xml: &'a str, name: &str) -> Option<&'a str> {
    let open = format!("<{name}");
    let mut from = 0;
    while let Some(at) = xml[from..].find(&open) {
        let start = from + at + open.len();
        let rest = &xml[start..];
        // `<SRS>` or `<SRS dataAxisToSRSAxisMapping=...>`, not `<SRSName>`.
        if rest.starts_with('>') || rest.starts_with(char::is_whitespace) {
            let body = &rest[rest.find('>')? + 1..];
            return body.find(&format!("</{name}>")).map(|end| &body[..end]);
        }
        from = start;
    }
    None
}

/// XML's five entities.
fn unescape(text: &str) -> String {
    text.replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&")
}

#[cfg(test)]
mod tests {
    use super::parse;

    #[test]
    fn what_gdal_writes_beside_a_png_and_what_it_refuses() {
        // gdal_translate -of PNG of the paper cone.
        let gdal = r#"<PAMDataset>
  <SRS dataAxisToSRSAxisMapping="1,2">LOCAL_CS["lavascape synthetic terrain, local metres",UNIT["metre",1,AUTHORITY["EPSG","9001"]]]</SRS>
  <GeoTransform>  0.0000000000000000e+00,  1.0000000000000000e+00,  0.0000000000000000e+00,  2.0000000000000000e+02,  0.0000000000000000e+00, -1.0000000000000000e+00</GeoTransform>
  <Metadata>
    <MDI key="AREA_OR_POINT">Area</MDI>
  </Metadata>
</PAMDataset>"#;
        let pam = parse(gdal).expect("parses");
        assert!(
            pam.srs_wkt
                .as_deref()
                .is_some_and(|w| w.starts_with("LOCAL_CS[\"lavascape"))
        );
        assert_eq!(pam.geotransform, Some([0.0, 1.0, 0.0, 200.0, 0.0, -1.0]));
        assert_eq!(pam.nodata, None);
        // Band 2's values are not band 1's.
        let two = r#"<PAMDataset><PAMRasterBand band="2"><NoDataValue>7</NoDataValue></PAMRasterBand><PAMRasterBand band="1"><UnitType>ft</UnitType></PAMRasterBand></PAMDataset>"#;
        let pam = parse(two).expect("parses");
        assert_eq!((pam.nodata, pam.unit_type.as_deref()), (None, Some("ft")));
        assert!(
            parse("<GeoTransform>1, 2, 3</GeoTransform>")
                .expect_err("three numbers")
                .contains("3 numbers")
        );
        assert!(
            parse(r#"<PAMRasterBand band="1"><Scale>tenth</Scale></PAMRasterBand>"#)
                .expect_err("a word")
                .contains("Scale 'tenth'")
        );
    }
}
