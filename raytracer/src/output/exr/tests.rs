use super::*;
use ::exr::prelude::{ReadChannels, ReadLayers, read};

fn film() -> Film {
    let mut f = Film::new(5, 3);
    f.face_channels = vec![
        crate::FilmChannel { name: "check.intersection".into(), values: (0..15).map(|i| (i % 3) as f32).collect() },
        crate::FilmChannel { name: "check.volume".into(), values: (0..15).map(|i| -0.01 * i as f32).collect() },
    ];
    for i in 0..f.pixel_count() {
        let x = i as f32;
        f.beauty[i] = [0.1 * x, 0.5 + x, 1000.0 * x, 0.25];
        f.depth[i] = if i == 2 { f32::INFINITY } else { 1.5 + x };
        f.normal[i] = [0.0, 1.0, -0.5];
        f.albedo[i] = [0.2, 0.4, 0.8];
        f.mesh_id[i] = if i % 2 == 0 { u32::MAX } else { i as u32 };
        f.joint_id[i] = if i % 3 == 0 { u32::MAX } else { 7 * i as u32 };
    }
    f
}

fn options(pixel_type: PixelType, compression: Compression) -> ExrOptions {
    ExrOptions {
        pixel_type,
        compression,
        attributes: (0..6).map(|i| (format!("kinetrace.key{i}"), format!("value {i}"))).collect(),
    }
}

fn read_back(path: &Path) -> ::exr::image::FlatImage {
    read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .from_file(path)
        .unwrap()
}

#[test]
fn round_trip_every_compression() {
    let dir = tempfile::tempdir().unwrap();
    let film = film();
    for pixel_type in [PixelType::Half, PixelType::Float] {
        for compression in [Compression::None, Compression::Rle, Compression::Zip, Compression::Piz, Compression::Pxr24]
        {
            let path = dir.path().join(format!("f_{pixel_type:?}_{compression:?}.exr"));
            write_exr(&path, &film, &options(pixel_type, compression)).unwrap();
            let img = read_back(&path);
            let layer = &img.layer_data[0];
            assert_eq!(layer.size.0, 5);
            assert_eq!(layer.size.1, 3);
            let names: Vec<String> = layer.channel_data.list.iter().map(|c| c.name.to_string()).collect();
            let want_names = [
                "R", "G", "B", "A", "Z", "N.X", "N.Y", "N.Z", "albedo.R", "albedo.G", "albedo.B", "id.mesh", "id.joint",
            ];
            for want in want_names {
                assert!(names.iter().any(|n| n == want), "{want} missing from {names:?}");
            }
            let chan =
                |name: &str| &layer.channel_data.list.iter().find(|c| c.name.to_string() == name).unwrap().sample_data;
            let r: Vec<f32> = chan("B").values_as_f32().collect();
            for (i, v) in r.iter().enumerate() {
                let want = film.beauty[i][2];
                match pixel_type {
                    PixelType::Float => assert_eq!(*v, want),
                    // f16 has an 11-bit significand: relative error <= 2^-11.
                    PixelType::Half => {
                        assert!((v - want).abs() <= want.abs() * 1e-3 + 1e-6, "{v} {want}")
                    }
                }
            }
            let z: Vec<f32> = chan("Z").values_as_f32().collect();
            if compression != Compression::Pxr24 {
                assert_eq!(z, film.depth);
            } else {
                assert!(z[2].is_infinite() && (z[1] - film.depth[1]).abs() < 1e-3);
            }
            for fc in &film.face_channels {
                let FlatSamples::F32(v) = chan(&fc.name) else { panic!("{} is not f32", fc.name) };
                if compression == Compression::Pxr24 {
                    // f24 keeps 15 significand bits.
                    assert!(v.iter().zip(&fc.values).all(|(a, b)| (a - b).abs() <= b.abs() * 1e-4));
                } else {
                    assert_eq!(v, &fc.values);
                }
            }
            let FlatSamples::U32(ids) = chan("id.mesh") else { panic!("id.mesh is not u32") };
            assert_eq!(ids, &film.mesh_id);
            let FlatSamples::U32(joints) = chan("id.joint") else { panic!("id.joint is not u32") };
            assert_eq!(joints, &film.joint_id);
            let ny: Vec<f32> = chan("N.Y").values_as_f32().collect();
            assert!(ny.iter().all(|&v| v == 1.0));
            let attrs = &layer.attributes;
            assert_eq!(attrs.software_name.as_ref().map(|t| t.to_string()).as_deref(), Some("kinetrace"));
            for i in 0..6 {
                let v = attrs.other.get(&Text::from(format!("kinetrace.key{i}").as_str()));
                assert!(matches!(v, Some(AttributeValue::Text(t)) if t.to_string() == format!("value {i}")), "{v:?}");
            }
        }
    }
}

#[test]
fn identical_input_gives_identical_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.exr"), dir.path().join("b.exr"));
    let opts = options(PixelType::Half, Compression::Zip);
    write_exr(&a, &film(), &opts).unwrap();
    write_exr(&b, &film(), &opts).unwrap();
    assert_eq!(std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
}

#[test]
fn bad_attributes_and_paths_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.exr");
    for key in ["", "compression", "software", "snow\u{2603}"] {
        let opts = ExrOptions { attributes: vec![(key.into(), "v".into())], ..ExrOptions::default() };
        let err = write_exr(&path, &film(), &opts).unwrap_err();
        assert!(matches!(err, RenderError::InvalidAttribute { .. }), "{key}: {err}");
    }
    let missing = dir.path().join("missing/x.exr");
    let err = write_exr(&missing, &film(), &ExrOptions::default()).unwrap_err();
    assert!(err.to_string().contains("x.exr"), "{err}");
    assert!(!path.exists());
}
