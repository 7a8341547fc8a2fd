//! The committed synthetic terrains are exactly what `lavascape terrain` makes.

mod common;

use lavascape::dem::{ReadOptions, read_dem};

#[test]
fn committed_terrains_regenerate_exactly() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().expect("tempdir");
    for (kind, file, extra) in [
        ("paper-cone", "paper_cone.tif", vec![]),
        ("plane", "plane.tif", vec![]),
        ("incline", "incline.tif", vec!["--slope", "15"]),
    ] {
        let out = dir.path().join(file);
        let mut args = vec!["terrain", kind, out.to_str().expect("utf8")];
        args.extend(extra);
        let o = common::lavascape(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let fresh = read_dem(&out, &ReadOptions::default()).expect("reads").dem;
        let committed = read_dem(&root.join("terrains").join(file), &ReadOptions::default())
            .expect("committed terrain reads")
            .dem;
        assert_eq!(fresh.values(), committed.values(), "{file}");
        assert_eq!(fresh.transform, committed.transform, "{file}");
        assert_eq!((fresh.rows(), fresh.cols()), (200, 200));
    }
}
