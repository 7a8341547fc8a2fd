//! The little WKT that lavascape needs: the EPSG code of a WKT string, and a WKT1 string for
//! the common EPSG codes (UTM zones on WGS 84 and NAD83, geographic WGS 84 and NAD83) so that
//! an ASCII grid written from a GeoTIFF gets a `.prj` that GDAL identifies.

/// The EPSG code of a WKT string: its top-level `AUTHORITY["EPSG","n"]` (WKT1) or
/// `ID["EPSG",n]` (WKT2); else an ESRI-style UTM or geographic name.
pub fn epsg_of_wkt(wkt: &str) -> Option<u32> {
    top_level_authority(wkt).or_else(|| epsg_of_esri_name(wkt))
}

fn top_level_authority(wkt: &str) -> Option<u32> {
    top_level_find(wkt, |rest| {
        let body = ["AUTHORITY[", "ID["]
            .iter()
            .find_map(|kw| strip_prefix_ignore_case(rest, kw))?;
        let end = body.find(']')?;
        let mut parts = body[..end].split(',');
        let auth = parts.next()?.trim().trim_matches('"');
        let code = parts.next()?.trim().trim_matches('"');
        if auth.eq_ignore_ascii_case("EPSG") {
            code.parse().ok()
        } else {
            None
        }
    })
}

/// The length unit of a projected CRS's WKT: its top-level `UNIT["name",metres]` (WKT1,
/// ESRI) or `LENGTHUNIT["name",metres]` (WKT2), as (name, metres per unit).
///
/// ```
/// use lavascape::terrain::wkt::linear_unit_of_wkt;
/// let prj = r#"PROJCS["NAD_1983_StatePlane_California_III_FIPS_0403_Feet",GEOGCS["GCS_North_American_1983",UNIT["Degree",0.0174532925199433]],PROJECTION["Lambert_Conformal_Conic"],UNIT["Foot_US",0.3048006096012192]]"#;
/// assert_eq!(linear_unit_of_wkt(prj), Some(("Foot_US".to_string(), 0.3048006096012192)));
/// ```
pub fn linear_unit_of_wkt(wkt: &str) -> Option<(String, f64)> {
    top_level_find(wkt, |rest| {
        let body = ["UNIT[", "LENGTHUNIT["]
            .iter()
            .find_map(|kw| strip_prefix_ignore_case(rest, kw))?;
        let name_start = body.find('"')? + 1;
        let name_len = body[name_start..].find('"')?;
        let name = &body[name_start..name_start + name_len];
        let after = body[name_start + name_len + 1..]
            .trim_start()
            .strip_prefix(',')?;
        let end = after.find([',', ']'])?;
        let metres: f64 = after[..end].trim().parse().ok()?;
        Some((name.to_string(), metres))
    })
}

/// `s` without `prefix`, compared ignoring ASCII case; None where it does not start so.
fn strip_prefix_ignore_case<'a>(s: &'a str, prefix: &str) -> Option<&'a str> {
    let head = s.get(..prefix.len())?;
    head.eq_ignore_ascii_case(prefix)
        .then(|| &s[prefix.len()..])
}

/// The first `Some` that `f` gives for the text from a word start at the top level of the
/// WKT (inside its outermost brackets, outside quotes). Any text, ASCII or not, is safe.
fn top_level_find<T>(wkt: &str, mut f: impl FnMut(&str) -> Option<T>) -> Option<T> {
    let bytes = wkt.as_bytes();
    let mut depth = 0usize;
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'[' | b'(' => depth += 1,
            b']' | b')' => depth = depth.saturating_sub(1),
            b'"' => {
                // skip quoted text
                i += 1;
                while i < bytes.len() && bytes[i] != b'"' {
                    i += 1;
                }
            }
            _ if depth == 1 => {
                let at_word_start = i == 0 || matches!(bytes[i - 1], b',' | b' ' | b'\n');
                if at_word_start && let Some(found) = wkt.get(i..).and_then(&mut f) {
                    return Some(found);
                }
            }
            _ => {}
        }
        i += 1;
    }
    None
}

fn epsg_of_esri_name(wkt: &str) -> Option<u32> {
    let lower = wkt.to_ascii_lowercase();
    let zone_of = |prefix: &str| -> Option<(u32, char)> {
        let at = lower.find(prefix)? + prefix.len();
        let digits: String = lower[at..]
            .chars()
            .take_while(|c| c.is_ascii_digit())
            .collect();
        let hemi = lower[at + digits.len()..].chars().next()?;
        let zone: u32 = digits.parse().ok()?;
        ((1..=60).contains(&zone) && (hemi == 'n' || hemi == 's')).then_some((zone, hemi))
    };
    if lower.starts_with("projcs") {
        if let Some((zone, hemi)) =
            zone_of("wgs_1984_utm_zone_").or_else(|| zone_of("wgs 84 / utm zone "))
        {
            return Some(if hemi == 'n' {
                32600 + zone
            } else {
                32700 + zone
            });
        }
        if let Some((zone, 'n')) =
            zone_of("nad_1983_utm_zone_").or_else(|| zone_of("nad83 / utm zone "))
        {
            return (zone <= 23).then_some(26900 + zone);
        }
        return None;
    }
    if lower.starts_with("geogcs") {
        if lower.contains("wgs_1984") || lower.contains("wgs 84") {
            return Some(4326);
        }
        if lower.contains("north_american_1983") || lower.contains("nad83") {
            return Some(4269);
        }
    }
    None
}

const WGS84_GEOGCS: &str = r#"GEOGCS["WGS 84",DATUM["WGS_1984",SPHEROID["WGS 84",6378137,298.257223563,AUTHORITY["EPSG","7030"]],AUTHORITY["EPSG","6326"]],PRIMEM["Greenwich",0,AUTHORITY["EPSG","8901"]],UNIT["degree",0.0174532925199433,AUTHORITY["EPSG","9122"]],AUTHORITY["EPSG","4326"]]"#;
const NAD83_GEOGCS: &str = r#"GEOGCS["NAD83",DATUM["North_American_Datum_1983",SPHEROID["GRS 1980",6378137,298.257222101,AUTHORITY["EPSG","7019"]],AUTHORITY["EPSG","6269"]],PRIMEM["Greenwich",0,AUTHORITY["EPSG","8901"]],UNIT["degree",0.0174532925199433,AUTHORITY["EPSG","9122"]],AUTHORITY["EPSG","4269"]]"#;

/// A WKT1 string for an EPSG code lavascape knows how to describe, else `None`.
pub fn wkt_of_epsg(epsg: u32) -> Option<String> {
    match epsg {
        4326 => Some(WGS84_GEOGCS.to_string()),
        4269 => Some(NAD83_GEOGCS.to_string()),
        32601..=32660 => Some(utm("WGS 84", WGS84_GEOGCS, epsg - 32600, true, epsg)),
        32701..=32760 => Some(utm("WGS 84", WGS84_GEOGCS, epsg - 32700, false, epsg)),
        26901..=26923 => Some(utm("NAD83", NAD83_GEOGCS, epsg - 26900, true, epsg)),
        _ => None,
    }
}

fn utm(datum: &str, geogcs: &str, zone: u32, north: bool, epsg: u32) -> String {
    let hemi = if north { 'N' } else { 'S' };
    let false_northing = if north { 0 } else { 10_000_000 };
    let central_meridian = -183 + 6 * zone as i32;
    format!(
        r#"PROJCS["{datum} / UTM zone {zone}{hemi}",{geogcs},PROJECTION["Transverse_Mercator"],PARAMETER["latitude_of_origin",0],PARAMETER["central_meridian",{central_meridian}],PARAMETER["scale_factor",0.9996],PARAMETER["false_easting",500000],PARAMETER["false_northing",{false_northing}],UNIT["metre",1,AUTHORITY["EPSG","9001"]],AXIS["Easting",EAST],AXIS["Northing",NORTH],AUTHORITY["EPSG","{epsg}"]]"#
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn any_text_is_safe_to_scan() {
        // Multi-byte characters outside quotes used to slice inside a character (a panic).
        for wkt in [
            "PROJCS[\"x\", éé]",
            "PROJCS[é,UNIT[\"m\",1]]",
            "PROJCS[\"x\",ÜNIT[é]]",
            "é",
            "[[[",
            "UNIT[\"ft\",]",
        ] {
            let _ = epsg_of_wkt(wkt);
            let _ = linear_unit_of_wkt(wkt);
        }
        assert_eq!(
            linear_unit_of_wkt("PROJCS[é,UNIT[\"m\",1]]"),
            Some(("m".to_string(), 1.0))
        );
    }

    #[test]
    fn esri_utm_name_gives_epsg() {
        let prj = r#"PROJCS["WGS_1984_UTM_Zone_40S",GEOGCS["GCS_WGS_1984",DATUM["D_WGS_1984",SPHEROID["WGS_1984",6378137.0,298.257223563]],PRIMEM["Greenwich",0.0],UNIT["Degree",0.0174532925199433]],PROJECTION["Transverse_Mercator"],UNIT["Meter",1.0]]"#;
        assert_eq!(epsg_of_wkt(prj), Some(32740));
    }

    #[test]
    fn top_level_authority_wins_over_nested_ones() {
        let wkt = wkt_of_epsg(26910).expect("known code");
        assert_eq!(epsg_of_wkt(&wkt), Some(26910));
        let wkt2 = r#"PROJCRS["x",BASEGEOGCRS["NAD83",ID["EPSG",4269]],ID["EPSG",26910]]"#;
        assert_eq!(epsg_of_wkt(wkt2), Some(26910));
    }

    #[test]
    fn utm_central_meridian_is_right() {
        let wkt = wkt_of_epsg(32740).expect("known code");
        assert!(wkt.contains(r#"PARAMETER["central_meridian",57]"#), "{wkt}");
        assert!(wkt.contains(r#"PARAMETER["false_northing",10000000]"#));
        assert_eq!(wkt_of_epsg(12345), None);
    }
}
