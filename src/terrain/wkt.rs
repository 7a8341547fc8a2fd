//! The little WKT that lavascape needs: the EPSG code of a WKT string, and a WKT1 string for
//! the common EPSG codes (UTM zones on WGS 84 and NAD83, geographic WGS 84 and NAD83) so that
//! an ASCII grid written from a GeoTIFF gets a `.prj` that GDAL identifies.

/// The EPSG code of a WKT string: its top-level `AUTHORITY["EPSG","n"]` (WKT1) or
/// `ID["EPSG",n]` (WKT2); else an ESRI-style UTM or geographic name.
pub fn epsg_of_wkt(wkt: &str) -> Option<u32> {
    top_level_authority(wkt).or_else(|| epsg_of_esri_name(wkt))
}

fn top_level_authority(wkt: &str) -> Option<u32> {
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
                let rest = &wkt[i..];
                for kw in ["AUTHORITY[", "ID["] {
                    let at_word_start = i == 0 || matches!(bytes[i - 1], b',' | b' ' | b'\n');
                    if at_word_start
                        && rest.len() >= kw.len()
                        && rest[..kw.len()].eq_ignore_ascii_case(kw)
                    {
                        let body = &rest[kw.len()..];
                        let end = body.find(']')?;
                        let mut parts = body[..end].split(',');
                        let auth = parts.next()?.trim().trim_matches('"');
                        let code = parts.next()?.trim().trim_matches('"');
                        if auth.eq_ignore_ascii_case("EPSG") {
                            return code.parse().ok();
                        }
                    }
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
