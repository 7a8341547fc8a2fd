//! GDAL's metadata tag (TIFF tag 42112, `GDAL_METADATA`): an XML list of items, of which a
//! DEM reader needs the band's scale and offset (the height is the stored value x scale +
//! offset; GDAL reports them, QGIS applies them) and its unit type (the heights' unit). GDAL writes the list as
//! `<GDALMetadata><Item name="SCALE" sample="0" role="scale">0.1</Item>...</GDALMetadata>`.

/// The band's scale and offset, as GDAL's metadata gives them for sample 0 (or for no
/// sample: the dataset's). `Ok(None)` where it gives neither; an error names an item whose
/// value is not a number.
///
/// ```
/// use lavascape::dem::geotiff::scale_and_offset;
/// let xml = r#"<GDALMetadata>
///   <Item name="OFFSET" sample="0" role="offset">100</Item>
///   <Item name="SCALE" sample="0" role="scale">0.1</Item>
/// </GDALMetadata>"#;
/// assert_eq!(scale_and_offset(xml), Ok(Some((0.1, 100.0))));
/// assert_eq!(scale_and_offset("<GDALMetadata></GDALMetadata>"), Ok(None));
/// ```
pub fn scale_and_offset(xml: &str) -> Result<Option<(f64, f64)>, String> {
    let (mut scale, mut offset) = (None, None);
    for item in items(xml) {
        let (slot, role) = match item.role {
            Some("scale") => (&mut scale, "scale"),
            Some("offset") => (&mut offset, "offset"),
            _ => continue,
        };
        let text = item.text;
        let value = text
            .parse::<f64>()
            .map_err(|_| format!("GDAL_METADATA's {role} '{text}' is not a number"))?;
        *slot = Some(value);
    }
    Ok(match (scale, offset) {
        (None, None) => None,
        (s, o) => Some((s.unwrap_or(1.0), o.unwrap_or(0.0))),
    })
}

/// The band's unit type (the unit of its values, `gdal_edit.py -units`) as GDAL's metadata
/// gives it for sample 0 (or for no sample), where it gives one.
///
/// ```
/// use lavascape::dem::geotiff::unit_type;
/// let xml = r#"<GDALMetadata><Item name="UNITTYPE" sample="0" role="unittype">ft</Item></GDALMetadata>"#;
/// assert_eq!(unit_type(xml), Some("ft".to_string()));
/// assert_eq!(unit_type("<GDALMetadata></GDALMetadata>"), None);
/// ```
pub fn unit_type(xml: &str) -> Option<String> {
    items(xml)
        .find(|i| i.role == Some("unittype"))
        .map(|i| i.text.to_string())
        .filter(|t| !t.is_empty())
}

/// An item of sample 0 (or of no sample): its role and its text.
struct Item<'a> {
    role: Option<&'a str>,
    text: &'a str,
}

fn items(xml: &str) -> impl Iterator<Item = Item<'_>> {
    xml.split("<Item").skip(1).filter_map(|item| {
        let (attrs, rest) = item.split_once('>')?;
        let attr = |name: &str| -> Option<&str> {
            let start = attrs.find(&format!("{name}=\""))? + name.len() + 2;
            attrs[start..].split('"').next()
        };
        if !matches!(attr("sample"), None | Some("0")) {
            return None;
        }
        Some(Item {
            role: attr("role"),
            text: rest.split("</Item>").next().unwrap_or("").trim(),
        })
    })
}

#[cfg(test)]
mod tests {
    use super::scale_and_offset;

    #[test]
    fn other_samples_and_items_are_left_alone_and_a_missing_half_is_the_identity() {
        let xml = r#"<GDALMetadata>
  <Item name="STATISTICS_MAXIMUM" sample="0">36</Item>
  <Item name="SCALE" sample="1" role="scale">7</Item>
  <Item name="OFFSET" sample="0" role="offset">-5.5</Item>
</GDALMetadata>"#;
        assert_eq!(scale_and_offset(xml), Ok(Some((1.0, -5.5))));
        let only_scale = r#"<Item name="SCALE" role="scale">0.01</Item>"#;
        assert_eq!(scale_and_offset(only_scale), Ok(Some((0.01, 0.0))));
        let bad = r#"<Item name="SCALE" sample="0" role="scale">tenth</Item>"#;
        let err = scale_and_offset(bad).expect_err("not a number");
        assert!(err.contains("scale 'tenth'"), "{err}");
    }
}
