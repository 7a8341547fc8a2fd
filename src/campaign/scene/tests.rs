//! The scene's parsing, validation and derived parameters.

use super::*;

const BASE: &str = "[terrain]\nsynthetic = \"plane\"\n[[eruption]]\nvent_cell = [10, 10]\nparticles_per_burst = 5\nburst_interval_steps = 100\nsteps = 1000\n";

#[test]
fn overrides_merge_into_the_preset() {
    let s = Scene::from_toml(
        &format!("{BASE}[model]\npreset = \"paper-fig6\"\nR = 1.6\n[model.ground]\nk_hg = 7e-6\n"),
        Path::new("."),
    )
    .expect("valid");
    let p = s.model_params().expect("valid");
    assert_eq!(p.r_cut, 1.6);
    assert_eq!(p.ground.k_hg, 7e-6);
    assert_eq!(p.ground.a_d, 0.0055, "fig6 preset kept");
}

#[test]
fn similar_to_spacing_rescales_the_parameters_and_is_checked() {
    let plain = Scene::from_toml(
        &format!("{BASE}[model]\nspacing_m = 2.0\nb_d = 0.02\n[model.ground]\nb_v = 0.3\n"),
        Path::new("."),
    )
    .expect("valid");
    let similar = Scene::from_toml(
        &format!(
            "{BASE}[model]\nspacing_m = 2.0\nsimilar_to_spacing_m = 0.5\nb_d = 0.02\n\
             [model.ground]\nb_v = 0.3\n"
        ),
        Path::new("."),
    )
    .expect("valid");
    let (a, b) = (
        plain.model_params().unwrap(),
        similar.model_params().unwrap(),
    );
    // The overrides first, then the rescaling from 0.5 m to 2 m (s = 1/4).
    assert_eq!(b, crate::campaign::units::physically_similar(&a, 0.5, 2.0));
    assert!((b.b_d - 0.005).abs() < 1e-15);
    assert!((b.ground.b_v - 0.15).abs() < 1e-15);
    for (extra, want) in [
        ("similar_to_spacing_m = 0.5\n", "needs [model] spacing_m"),
        (
            "spacing_m = 1.0\nsimilar_to_spacing_m = -1.0\n",
            "positive number of metres",
        ),
    ] {
        let text = format!("{BASE}[model]\n{extra}");
        let err = Scene::from_toml(&text, Path::new(".")).expect_err(extra);
        assert!(err.to_string().contains(want), "{err}");
    }
}

#[test]
fn compression_scales_the_cooling_constants_only() {
    let plain = Scene::from_toml(BASE, Path::new(".")).expect("valid");
    let fast = Scene::from_toml(&format!("{BASE}[time]\ncompression = 8\n"), Path::new("."))
        .expect("valid");
    let (a, b) = (plain.model_params().unwrap(), fast.model_params().unwrap());
    assert_eq!(b.k_ha, 8.0 * a.k_ha);
    assert_eq!(b.k_h, 8.0 * a.k_h);
    assert_eq!(b.ground.k_hg, 8.0 * a.ground.k_hg);
    assert_eq!((b.b_v, b.g, b.ground.b_v), (a.b_v, a.g, a.ground.b_v));
    for bad in ["0", "-2", "nan"] {
        let e = Scene::from_toml(
            &format!("{BASE}[time]\ncompression = {bad}\n"),
            Path::new("."),
        )
        .expect_err("not a compression");
        assert!(e.to_string().contains("compression"), "{e}");
    }
}

#[test]
fn unknown_keys_suggest_the_nearest_one() {
    let e = Scene::from_toml(
        &BASE.replace("steps = 1000", "stpes = 1000"),
        Path::new("."),
    )
    .expect_err("typo");
    assert!(e.to_string().contains("did you mean `steps`?"), "{e}");
    let e = Scene::from_toml(&format!("{BASE}[model]\nk_hs = 1e-6\n"), Path::new("."))
        .expect_err("typo");
    assert!(e.to_string().contains("did you mean `k_h"), "{e}");
    assert_eq!(edit_distance("kitten", "sitting"), 3);
}

#[test]
fn bad_scenes_say_what_is_wrong() {
    let e =
        Scene::from_toml(&format!("{BASE}[model]\nR = 0.5\n"), Path::new(".")).expect_err("R <= c");
    assert!(e.to_string().contains("model.R"), "{e}");
    let e =
        Scene::from_toml(&format!("{BASE}[model]\nRR = 2\n"), Path::new(".")).expect_err("unknown");
    assert!(e.to_string().contains("RR"), "{e}");
    let e = Scene::from_toml(&format!("{BASE}[time]\ndt = \"fast\"\n"), Path::new("."))
        .expect_err("dt");
    assert!(e.to_string().contains("dt"), "{e}");
    let e =
        Scene::from_toml("[terrain]\nsynthetic = \"plane\"\n", Path::new(".")).expect_err("none");
    assert!(e.to_string().contains("no [[eruption]]"), "{e}");
    let s = Scene::from_toml(&format!("{BASE}[time]\ndt = 1\n"), Path::new(".")).expect("fixed dt");
    assert_eq!(s.time_step().expect("ok"), TimeStep::Fixed(1.0));
}
