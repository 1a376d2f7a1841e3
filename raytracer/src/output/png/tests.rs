use super::*;

#[test]
fn curves_are_monotone_and_bounded() {
    assert_eq!(aces_narkowicz(0.0), 0.0);
    assert_eq!(aces_narkowicz(f32::NAN), 0.0);
    assert_eq!(aces_narkowicz(f32::INFINITY), 1.0);
    assert!((aces_narkowicz(1e6) - 1.0).abs() < 1e-3 || aces_narkowicz(1e6) == 1.0);
    let mut last = 0.0;
    for i in 1..1000 {
        let y = srgb_encode(aces_narkowicz(i as f32 * 0.01));
        assert!(y >= last && y <= 1.0);
        last = y;
    }
    // Piecewise sRGB is continuous at the break point and maps 1 to 1.
    assert!((srgb_encode(0.003_130_8) - 0.040_45).abs() < 1e-4);
    assert!((srgb_encode(1.0) - 1.0).abs() < 1e-6);
}

#[test]
fn writes_a_decodable_png() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("preview.png");
    let mut film = Film::new(7, 4);
    film.beauty[3] = [1.0, 0.5, 100.0, 1.0];
    write_png_preview(&path, &film, &PreviewOptions { exposure: 1.0, overlay: true, ..Default::default() }).unwrap();
    let decoded = ::image::open(&path).unwrap();
    assert_eq!(decoded.color(), ::image::ColorType::Rgb8);
    let img = decoded.to_rgb8();
    assert_eq!(img.dimensions(), (7, 4));
    let p = img.get_pixel(3, 0).0;
    assert!(p[2] > p[0] && p[0] > p[1], "{p:?}");
    // 1.0 -> ACES 0.8038 -> sRGB 0.9082 -> 232.
    assert_eq!(p[0], 232);
    assert_eq!(img.get_pixel(0, 0).0, [0, 0, 0]);
    assert!(write_png_preview(&path, &film, &PreviewOptions { exposure: f32::NAN, ..Default::default() }).is_err());
    let err = write_png_preview(&dir.path().join("nope/p.png"), &film, &PreviewOptions::default()).unwrap_err();
    assert!(err.to_string().contains("p.png"), "{err}");
}

#[test]
fn overlay_tints_flagged_faces() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("overlay.png");
    let mut film = Film::new(5, 1);
    film.beauty = vec![[0.2, 0.2, 0.2, 1.0]; 5];
    let chan = |name: &str, values: Vec<f32>| crate::FilmChannel { name: name.into(), values };
    film.face_channels = vec![
        chan(INTERSECTION_CHANNEL, vec![0.0, 1.0, 0.0, 1.0, 0.0]),
        chan(VOLUME_CHANNEL, vec![0.0, 0.0, -0.2, 0.2, -0.03]),
    ];
    let draw = |overlay: bool| {
        write_png_preview(&path, &film, &PreviewOptions { exposure: 1.0, overlay, ..Default::default() }).unwrap();
        let img = ::image::open(&path).unwrap().to_rgb8();
        (0..5).map(|x| img.get_pixel(x, 0).0).collect::<Vec<_>>()
    };
    let plain = draw(false);
    assert!(plain.iter().all(|p| *p == plain[0] && p[0] == p[1] && p[1] == p[2]), "{plain:?}");
    let tinted = draw(true);
    assert_eq!(tinted[0], plain[0]); // unflagged
    assert!(tinted[1][0] > 200 && tinted[1][1] < 100 && tinted[1][2] < 100, "{:?}", tinted[1]); // red
    assert!(tinted[2][2] > 200 && tinted[2][0] < 100, "{:?}", tinted[2]); // volume loss: blue
    assert!(tinted[3][0] > 200 && tinted[3][2] < 100, "{:?}", tinted[3]); // intersection wins
    assert_eq!(tinted[4], plain[0]); // a 3% change is well inside the 10% threshold: no tint
}
