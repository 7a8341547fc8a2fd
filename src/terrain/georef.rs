//! Georeferencing: the north-up geotransform and the coordinate reference system.

use crate::error::{Error, Result};

/// A north-up affine transform from grid to map coordinates.
///
/// `origin_x`, `origin_y` are the map coordinates of the **outer top-left corner** of the
/// top-left cell (GDAL's convention, "PixelIsArea"). Columns grow east by `cell_width`, rows
/// grow south by `cell_height`; both are positive lengths in map units (metres for a
/// projected CRS). Rotated or sheared transforms are refused when a file is read.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GeoTransform {
    pub origin_x: f64,
    pub origin_y: f64,
    pub cell_width: f64,
    pub cell_height: f64,
}

impl GeoTransform {
    /// A transform, checked: cell sizes must be finite and positive, origin finite.
    pub fn new(origin_x: f64, origin_y: f64, cell_width: f64, cell_height: f64) -> Result<Self> {
        if !(cell_width.is_finite() && cell_width > 0.0) {
            return Err(Error::invalid(format!(
                "cell width must be a positive number, got {cell_width}"
            )));
        }
        if !(cell_height.is_finite() && cell_height > 0.0) {
            return Err(Error::invalid(format!(
                "cell height must be a positive number, got {cell_height}"
            )));
        }
        if !(origin_x.is_finite() && origin_y.is_finite()) {
            return Err(Error::invalid(format!(
                "origin must be finite, got ({origin_x}, {origin_y})"
            )));
        }
        Ok(GeoTransform {
            origin_x,
            origin_y,
            cell_width,
            cell_height,
        })
    }

    /// Map coordinates of the centre of cell (`col`, `row`); fractional indices allowed.
    pub fn cell_center(&self, col: f64, row: f64) -> (f64, f64) {
        (
            self.origin_x + (col + 0.5) * self.cell_width,
            self.origin_y - (row + 0.5) * self.cell_height,
        )
    }

    /// Fractional (col, row) of a map point, in the node frame: integer values are cell centres.
    pub fn map_to_grid(&self, x: f64, y: f64) -> (f64, f64) {
        (
            (x - self.origin_x) / self.cell_width - 0.5,
            (self.origin_y - y) / self.cell_height - 0.5,
        )
    }

    /// GDAL's six-coefficient form `[x0, dx, 0, y0, 0, -dy]`.
    pub fn to_gdal(&self) -> [f64; 6] {
        [
            self.origin_x,
            self.cell_width,
            0.0,
            self.origin_y,
            0.0,
            -self.cell_height,
        ]
    }
}

/// GeoTIFF GeoKey directory, kept verbatim so that a round trip writes back what came in.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GeoKeys {
    /// GeoKeyDirectoryTag (34735) as SHORTs.
    pub directory: Vec<u16>,
    /// GeoDoubleParamsTag (34736).
    pub doubles: Vec<f64>,
    /// GeoAsciiParamsTag (34737).
    pub ascii: String,
}

/// GeoKey ids used by lavascape.
pub mod key {
    pub const GT_MODEL_TYPE: u16 = 1024;
    pub const GT_RASTER_TYPE: u16 = 1025;
    pub const GEOGRAPHIC_TYPE: u16 = 2048;
    pub const PROJECTED_CS_TYPE: u16 = 3072;
    /// GTCitationGeoKey: the CRS's name, in GeoAsciiParamsTag.
    pub const GT_CITATION: u16 = 1026;
    /// ProjLinearUnitsGeoKey.
    pub const PROJ_LINEAR_UNITS: u16 = 3076;
    /// The GeoAsciiParamsTag, where ASCII-valued keys point.
    pub const GEO_ASCII_PARAMS_TAG: u16 = 34737;
    /// ProjLinearUnitsGeoKey value for the metre (EPSG:9001).
    pub const LINEAR_UNIT_METRE: u16 = 9001;
    /// VerticalCSTypeGeoKey: the vertical CRS's EPSG code.
    pub const VERTICAL_CS_TYPE: u16 = 4096;
    /// VerticalUnitsGeoKey.
    pub const VERTICAL_UNITS: u16 = 4099;
    /// GTRasterTypeGeoKey value for PixelIsArea.
    pub const RASTER_PIXEL_IS_AREA: u16 = 1;
    /// GTRasterTypeGeoKey value for PixelIsPoint.
    pub const RASTER_PIXEL_IS_POINT: u16 = 2;
}

impl GeoKeys {
    /// The value of a SHORT-valued key stored inline in the directory.
    pub fn short(&self, id: u16) -> Option<u16> {
        let d = &self.directory;
        if d.len() < 4 {
            return None;
        }
        let n = d[3] as usize;
        (0..n).find_map(|i| {
            let e = d.get(4 + 4 * i..8 + 4 * i)?;
            (e[0] == id && e[1] == 0 && e[2] == 1).then_some(e[3])
        })
    }

    /// A minimal directory for an EPSG code: model type, PixelIsArea, and the CRS key.
    pub fn for_epsg(epsg: u32) -> Option<Self> {
        let code = u16::try_from(epsg).ok()?;
        let geographic = crate::terrain::epsg::is_geographic(epsg);
        let (model, crs_key) = if geographic {
            (2, key::GEOGRAPHIC_TYPE)
        } else {
            (1, key::PROJECTED_CS_TYPE)
        };
        Some(GeoKeys {
            directory: vec![
                1,
                1,
                0,
                3,
                key::GT_MODEL_TYPE,
                0,
                1,
                model,
                key::GT_RASTER_TYPE,
                0,
                1,
                key::RASTER_PIXEL_IS_AREA,
                crs_key,
                0,
                1,
                code,
            ],
            doubles: Vec::new(),
            ascii: String::new(),
        })
    }

    /// A local (engineering) CRS in metres named `name`: PixelIsArea, the name as the
    /// citation and metres as the linear unit, without a model type: the keys GDAL writes
    /// for a `LOCAL_CS` and reads back as one (checked with GDAL 3.6 in `tests/terrains.rs`).
    /// `name` must not hold `|` (GeoTIFF's separator of ASCII keys).
    pub fn local_metres(name: &str) -> Self {
        let ascii = format!("{name}|");
        GeoKeys {
            directory: vec![
                1,
                1,
                0,
                3,
                key::GT_RASTER_TYPE,
                0,
                1,
                key::RASTER_PIXEL_IS_AREA,
                key::GT_CITATION,
                key::GEO_ASCII_PARAMS_TAG,
                ascii.len() as u16,
                0,
                key::PROJ_LINEAR_UNITS,
                0,
                1,
                key::LINEAR_UNIT_METRE,
            ],
            doubles: Vec::new(),
            ascii,
        }
    }

    /// The text of the ASCII-valued key `id`, without its `|`.
    pub fn ascii_value(&self, id: u16) -> Option<&str> {
        let d = &self.directory;
        let n = *d.get(3)? as usize;
        (0..n).find_map(|i| {
            let e = d.get(4 + 4 * i..8 + 4 * i)?;
            if e[0] != id || e[1] != key::GEO_ASCII_PARAMS_TAG {
                return None;
            }
            let (count, offset) = (e[2] as usize, e[3] as usize);
            let text = self.ascii.get(offset..offset + count)?;
            Some(text.trim_end_matches(['|', '\0']))
        })
    }

    /// True when the raster type key says PixelIsPoint.
    pub fn is_pixel_is_point(&self) -> bool {
        self.short(key::GT_RASTER_TYPE) == Some(key::RASTER_PIXEL_IS_POINT)
    }
}

/// The WKT 1 of a local CRS in metres, as GDAL writes a `LOCAL_CS`.
fn local_metres_wkt(name: &str) -> String {
    format!(
        "LOCAL_CS[\"{name}\",UNIT[\"metre\",1],AXIS[\"Easting\",EAST],AXIS[\"Northing\",NORTH]]"
    )
}

/// The EPSG length units GeoTIFF files use: (name, metres per unit).
fn length_unit_of_code(code: u16) -> Option<(String, f64)> {
    let (name, metres) = match code {
        9001 => ("metre", 1.0),
        9002 => ("foot", 0.3048),
        9003 => ("US survey foot", 1200.0 / 3937.0),
        9005 => ("Clarke's foot", 0.304_797_265_4),
        9036 => ("kilometre", 1000.0),
        9070 => ("German legal metre", 1.000_013_596_5),
        _ => return None,
    };
    Some((name.to_string(), metres))
}

/// A height unit by the names GDAL's band unit type takes (`m`, `metre`, `ft`, `foot`,
/// `US survey foot`, ...), as (name, metres per unit); None for a name it does not know.
///
/// ```
/// use lavascape::terrain::georef::height_unit_of_name;
/// assert_eq!(height_unit_of_name("ft"), Some(("foot".to_string(), 0.3048)));
/// assert_eq!(height_unit_of_name("Metre"), Some(("metre".to_string(), 1.0)));
/// assert_eq!(height_unit_of_name("furlong"), None);
/// ```
pub fn height_unit_of_name(name: &str) -> Option<(String, f64)> {
    let code = match name.trim().to_ascii_lowercase().as_str() {
        "m" | "metre" | "meter" | "metres" | "meters" => 9001,
        "ft" | "foot" | "feet" | "international foot" => 9002,
        "us-ft" | "ftus" | "us survey foot" | "us survey feet" | "foot_us" => 9003,
        "km" | "kilometre" | "kilometer" => 9036,
        "dm" | "decimetre" | "decimeter" => return Some(("decimetre".to_string(), 0.1)),
        "cm" | "centimetre" | "centimeter" => return Some(("centimetre".to_string(), 0.01)),
        "mm" | "millimetre" | "millimeter" => return Some(("millimetre".to_string(), 0.001)),
        _ => return None,
    };
    length_unit_of_code(code)
}

/// True where a unit of `metres_per_unit` metres is the metre to a part in ten thousand: a
/// WKT's `UNIT["metre",1.0000001]`, and the German legal metre (1.0000136 m) of old German
/// and Namibian grids, a scale far below what the model resolves.
pub fn is_metre(metres_per_unit: f64) -> bool {
    (metres_per_unit - 1.0).abs() <= 1e-4
}

/// The WGS 84 / UTM zone (EPSG:326zz north, 327zz south) of a point in degrees: where a
/// geographic DEM is best reprojected to metres.
pub fn utm_epsg_of(lon: f64, lat: f64) -> u32 {
    let zone = (((lon + 180.0) / 6.0).floor() as i64 + 1).clamp(1, 60) as u32;
    if lat >= 0.0 {
        32600 + zone
    } else {
        32700 + zone
    }
}

/// The coordinate reference system of a DEM, as far as it is known.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Crs {
    /// EPSG code when known.
    pub epsg: Option<u32>,
    /// The GeoTIFF keys as read (verbatim), when the DEM came from a GeoTIFF.
    pub geokeys: Option<GeoKeys>,
    /// A WKT string as read (e.g. from a `.prj`), verbatim.
    pub wkt: Option<String>,
    /// The unit the file names for its heights outside the CRS: a GeoTIFF band's unit type
    /// (GDAL_METADATA's UNITTYPE, `gdal_edit.py -units ft`). Not kept in checkpoints.
    #[serde(skip)]
    pub band_unit: Option<String>,
}

impl Crs {
    /// A CRS known only by its EPSG code.
    pub fn from_epsg(epsg: u32) -> Self {
        Crs {
            epsg: Some(epsg),
            geokeys: GeoKeys::for_epsg(epsg),
            wkt: None,
            band_unit: None,
        }
    }

    /// A CRS from GeoKeys: the EPSG code is taken from the projected or geographic key.
    pub fn from_geokeys(keys: GeoKeys) -> Self {
        let epsg = keys
            .short(key::PROJECTED_CS_TYPE)
            .or_else(|| keys.short(key::GEOGRAPHIC_TYPE))
            .filter(|&c| c != 0 && c != 32767)
            .map(u32::from);
        let mut crs = Crs {
            epsg,
            geokeys: Some(keys),
            wkt: None,
            band_unit: None,
        };
        // A local CRS in metres gets its WKT as well, for a grid's `.prj`.
        let metres = crs.linear_unit().is_some_and(|(_, m)| is_metre(m));
        if let Some(name) = crs.local_name().filter(|n| metres && !n.contains('"')) {
            crs.wkt = Some(local_metres_wkt(&name));
        }
        crs
    }

    /// A CRS from a WKT string; the EPSG code comes from its top-level AUTHORITY/ID or, for
    /// ESRI-style UTM names such as `WGS_1984_UTM_Zone_40S`, from the name.
    pub fn from_wkt(wkt: &str) -> Self {
        let wkt = wkt.trim().to_string();
        let epsg = crate::terrain::wkt::epsg_of_wkt(&wkt);
        let mut crs = Crs {
            epsg,
            geokeys: epsg.and_then(GeoKeys::for_epsg),
            wkt: Some(wkt),
            band_unit: None,
        };
        // A local CRS in metres keeps its GeoTIFF keys too, so a GeoTIFF written from the
        // grid says what the .prj said.
        let metres = crs.linear_unit().is_some_and(|(_, m)| is_metre(m));
        let fits = |n: &String| n.len() < 1024 && !n.contains('|');
        if let Some(name) = crs.local_name().filter(|n| metres && fits(n)) {
            crs.geokeys = Some(GeoKeys::local_metres(&name));
        }
        crs
    }

    /// A local (engineering) CRS in metres: what a synthetic terrain has (its coordinates
    /// are metres from its own corner, on no map). GeoTIFF keys and a `LOCAL_CS` WKT for a
    /// grid's `.prj`; GDAL reads either as an engineering CRS of that name.
    ///
    /// ```
    /// use lavascape::terrain::Crs;
    /// let crs = Crs::local_metres("my sandbox");
    /// assert_eq!(crs.local_name(), Some("my sandbox".to_string()));
    /// assert_eq!(crs.epsg, None);
    /// assert!(!crs.is_unknown());
    /// ```
    pub fn local_metres(name: &str) -> Self {
        Crs {
            epsg: None,
            geokeys: Some(GeoKeys::local_metres(name)),
            wkt: Some(local_metres_wkt(name)),
            band_unit: None,
        }
    }

    /// The name of a local (engineering) CRS: a `LOCAL_CS` WKT's or, for GeoTIFF keys with
    /// no model type and no EPSG code, their citation. None for any other CRS.
    pub fn local_name(&self) -> Option<String> {
        if self.epsg.is_some() {
            return None;
        }
        if let Some(w) = &self.wkt {
            let rest = w.trim_start().strip_prefix("LOCAL_CS[\"")?;
            return rest.split('"').next().map(str::to_string);
        }
        let keys = self.geokeys.as_ref()?;
        let untyped = keys.short(key::GT_MODEL_TYPE).is_none();
        let no_crs_key = keys.short(key::PROJECTED_CS_TYPE).is_none()
            && keys.short(key::GEOGRAPHIC_TYPE).is_none();
        (untyped && no_crs_key)
            .then(|| keys.ascii_value(key::GT_CITATION).map(str::to_string))
            .flatten()
    }

    /// True for a geographic CRS, whose coordinates are degrees: an EPSG code of one, GeoTIFF
    /// keys of the geographic model type, or a geographic WKT.
    pub fn is_geographic(&self) -> bool {
        if let Some(e) = self.epsg {
            return crate::terrain::epsg::is_geographic(e);
        }
        if self
            .geokeys
            .as_ref()
            .and_then(|k| k.short(key::GT_MODEL_TYPE))
            == Some(2)
        {
            return true;
        }
        self.wkt.as_deref().is_some_and(|w| {
            let w = w.trim_start().to_ascii_uppercase();
            ["GEOGCS[", "GEOGCRS[", "GEODCRS["]
                .iter()
                .any(|p| w.starts_with(p))
        })
    }

    /// The horizontal length unit where the CRS states one, as (name, metres per unit):
    /// GeoTIFF's ProjLinearUnitsGeoKey, else a WKT's top-level unit, else the unit of the
    /// EPSG code where it is not the metre ([`crate::terrain::epsg`]). None for geographic
    /// CRSs and where nothing says (a code in metres, or one lavascape does not know).
    pub fn linear_unit(&self) -> Option<(String, f64)> {
        if self.is_geographic() {
            return None;
        }
        let from_keys = self
            .geokeys
            .as_ref()
            .and_then(|k| k.short(key::PROJ_LINEAR_UNITS))
            .and_then(length_unit_of_code);
        from_keys
            .or_else(|| {
                self.wkt
                    .as_deref()
                    .and_then(crate::terrain::wkt::linear_unit_of_wkt)
            })
            .or_else(|| {
                let (name, metres) = crate::terrain::epsg::unit_not_metre(self.epsg?)?;
                Some((name.to_string(), metres))
            })
    }

    /// The unit of the heights where the file states one, as (name, metres per unit): a
    /// band unit type lavascape knows ([`height_unit_of_name`]), else VerticalUnitsGeoKey,
    /// else the unit of the vertical CRS (VerticalCSTypeGeoKey) for the common ones in feet
    /// (NAVD88 and NGVD29 heights in feet and US survey feet, MSL heights in feet), which
    /// GDAL writes without a units key.
    pub fn vertical_unit(&self) -> Option<(String, f64)> {
        if let Some(u) = self.band_unit.as_deref().and_then(height_unit_of_name) {
            return Some(u);
        }
        let keys = self.geokeys.as_ref()?;
        if let Some(u) = keys
            .short(key::VERTICAL_UNITS)
            .and_then(length_unit_of_code)
        {
            return Some(u);
        }
        match keys.short(key::VERTICAL_CS_TYPE)? {
            6360 | 5702 | 8052 => length_unit_of_code(9003),
            8228 | 8050 => length_unit_of_code(9002),
            _ => None,
        }
    }

    /// True when nothing is known.
    pub fn is_unknown(&self) -> bool {
        self.epsg.is_none() && self.geokeys.is_none() && self.wkt.is_none()
    }

    /// The WKT to write beside a grid (`.prj`): the verbatim one, or one generated from EPSG.
    pub fn wkt_for_output(&self) -> Option<String> {
        self.wkt
            .clone()
            .or_else(|| self.epsg.and_then(crate::terrain::wkt::wkt_of_epsg))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_utm_zone_is_that_of_the_point() {
        assert_eq!(utm_epsg_of(-122.19, 46.20), 32610); // Mount St Helens
        assert_eq!(utm_epsg_of(55.71, -21.24), 32740); // Piton de la Fournaise
        assert_eq!(utm_epsg_of(-116.0, 38.6), 32611); // Marcath
        assert_eq!(utm_epsg_of(6.0, 45.0), 32632); // a zone's west edge is the zone
        assert_eq!(utm_epsg_of(180.0, 0.0), 32660);
        assert_eq!(utm_epsg_of(-180.0, -0.5), 32701);
    }

    #[test]
    fn geographic_crss_are_told_from_projected_ones() {
        assert!(Crs::from_epsg(4326).is_geographic());
        assert!(!Crs::from_epsg(32610).is_geographic());
        assert!(Crs::from_wkt(r#"GEOGCS["WGS 84",DATUM["WGS_1984"]]"#).is_geographic());
        assert!(!Crs::local_metres("x").is_geographic());
        assert!(!Crs::default().is_geographic());
        // Geographic outside EPSG's 4000s (GDA2020, NAD83(2011)), projected inside them (WGS 84
        // / World Equidistant Cylindrical, MOLDREF99 / Moldova TM), by EPSG's own lists.
        for code in [7844, 6318] {
            assert!(Crs::from_epsg(code).is_geographic(), "{code}");
            assert_eq!(
                GeoKeys::for_epsg(code).and_then(|k| k.short(key::GT_MODEL_TYPE)),
                Some(2)
            );
        }
        for code in [4087, 4026] {
            assert!(!Crs::from_epsg(code).is_geographic(), "{code}");
            assert_eq!(
                GeoKeys::for_epsg(code).and_then(|k| k.short(key::GT_MODEL_TYPE)),
                Some(1)
            );
        }
        let mut keys = GeoKeys::for_epsg(4326).expect("keys");
        // Geographic by the model type alone (a user-defined geographic CRS).
        keys.directory[15] = 32767;
        assert!(Crs::from_geokeys(keys).is_geographic());
    }

    #[test]
    fn length_units_come_from_the_keys_or_the_wkt() {
        // GDAL's keys for EPSG:2227 (California III, US survey feet) and for a vertical
        // unit of feet.
        let keys = GeoKeys {
            directory: vec![
                1, 1, 0, 3, 1024, 0, 1, 1, 3072, 0, 1, 2227, 3076, 0, 1, 9003,
            ],
            ..Default::default()
        };
        let ft = Crs::from_geokeys(keys).linear_unit().expect("a unit");
        assert_eq!(ft.0, "US survey foot");
        assert!((ft.1 - 0.304_800_609_6).abs() < 1e-10);
        // The code alone says it too (EPSG's unit for it), as does one in feet (2222, Arizona
        // East (ft)); a code in metres and one lavascape does not know say nothing.
        let by_code = Crs::from_epsg(2227).linear_unit().expect("a unit");
        assert_eq!(by_code.0, "US survey foot");
        assert!((by_code.1 - ft.1).abs() < 1e-12);
        assert_eq!(
            Crs::from_epsg(2222).linear_unit(),
            Some(("foot".to_string(), 0.3048))
        );
        assert_eq!(Crs::from_epsg(26910).linear_unit(), None);
        assert_eq!(Crs::from_epsg(65000).linear_unit(), None);
        // The German legal metre is the metre to the model.
        let glm = Crs::from_epsg(29373).linear_unit();
        assert!(glm.is_some_and(|(n, m)| n == "German legal metre" && is_metre(m)));
        let keys = GeoKeys {
            directory: vec![1, 1, 0, 2, 3072, 0, 1, 32610, 4099, 0, 1, 9002],
            ..Default::default()
        };
        let crs = Crs::from_geokeys(keys);
        assert_eq!(crs.vertical_unit(), Some(("foot".to_string(), 0.3048)));
        // GDAL's keys for EPSG:32610+6360 (UTM 10N, NAVD88 height in US survey feet): the
        // vertical CRS's code, no units key.
        let keys = GeoKeys {
            directory: vec![
                1, 1, 1, 3, 1024, 0, 1, 1, 3072, 0, 1, 32610, 4096, 0, 1, 6360,
            ],
            ..Default::default()
        };
        let navd_ft = Crs::from_geokeys(keys).vertical_unit().expect("a unit");
        assert_eq!(navd_ft.0, "US survey foot");
        assert_eq!(crs.linear_unit(), None, "no linear units key, no WKT");
        let utm = Crs::from_wkt(&crate::terrain::wkt::wkt_of_epsg(32610).expect("known"));
        assert_eq!(utm.linear_unit().map(|u| u.1), Some(1.0));
        assert_eq!(Crs::local_metres("x").linear_unit().map(|u| u.1), Some(1.0));
        assert_eq!(Crs::from_epsg(4326).linear_unit(), None);
    }
}
