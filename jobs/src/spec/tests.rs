//! The spec's enums map onto the libraries' by name.

use super::*;

#[test]
fn spec_enums_become_the_library_enum_of_the_same_name() {
    use anim::skinning::Skinning;
    for (spec, lib) in
        [(SkinningSpec::Rigid, Skinning::Rigid), (SkinningSpec::Lbs, Skinning::Lbs), (SkinningSpec::Dqs, Skinning::Dqs)]
    {
        assert_eq!(Skinning::from(spec), lib);
        // The job file's name of the method is the one reports use.
        assert_eq!(serde_json::to_value(spec).unwrap(), lib.name());
    }
    assert_eq!(Skinning::from(SkinningSpec::default()), Skinning::default());
    use raytracer::{Compression, PixelType};
    assert_eq!(PixelType::from(PixelSpec::Half), PixelType::Half);
    assert_eq!(PixelType::from(PixelSpec::Float), PixelType::Float);
    assert_eq!(PixelType::from(PixelSpec::default()), PixelType::default());
    for (spec, lib) in [
        (CompressionSpec::None, Compression::None),
        (CompressionSpec::Rle, Compression::Rle),
        (CompressionSpec::Zip, Compression::Zip),
        (CompressionSpec::Piz, Compression::Piz),
        (CompressionSpec::Pxr24, Compression::Pxr24),
    ] {
        assert_eq!(Compression::from(spec), lib);
    }
    assert_eq!(Compression::from(CompressionSpec::default()), Compression::default());
    use anim::mocap::{RootPosition, UpAxis};
    assert_eq!(RootPosition::from(RootPositionSpec::Replace), RootPosition::Replace);
    assert_eq!(RootPosition::from(RootPositionSpec::AddToOffset), RootPosition::AddToOffset);
    assert_eq!(UpAxis::from(UpAxisSpec::Y), UpAxis::Y);
    assert_eq!(UpAxis::from(UpAxisSpec::Z), UpAxis::Z);
}

#[test]
fn a_bvh_clip_without_options_reads_as_the_parser_defaults_and_each_option_is_passed_on() {
    let none: BvhClipSpec = serde_json::from_value(serde_json::json!({"path": "a.bvh"})).unwrap();
    assert_eq!(none.options(), anim::mocap::BvhOptions::default());
    let all: BvhClipSpec = serde_json::from_value(
        serde_json::json!({"path": "a.bvh", "root_position": "add_to_offset", "scale": 0.01, "up_axis": "z"}),
    )
    .unwrap();
    let o = all.options();
    assert_eq!(o.root_position, anim::mocap::RootPosition::AddToOffset);
    assert_eq!(o.up_axis, anim::mocap::UpAxis::Z);
    assert_eq!(o.scale, 0.01);
}

#[test]
fn lights_and_materials_become_the_renderers_with_the_sun_direction_normalised() {
    use glam::Vec3;
    use raytracer::{Light, Material};
    let sun = LightSpec::Sun { direction: [0.0, -2.0, 0.0], irradiance: [1.0, 2.0, 3.0], angular_diameter_deg: 0.53 };
    assert_eq!(
        Light::from(&sun),
        Light::Sun { direction: Vec3::NEG_Y, irradiance: Vec3::new(1.0, 2.0, 3.0), angular_diameter_deg: 0.53 }
    );
    let rect = LightSpec::Rect { center: [0.0, 1.0, 0.0], u: [2.0, 0.0, 0.0], v: [0.0, 0.0, 3.0], radiance: [4.0; 3] };
    assert_eq!(
        Light::from(&rect),
        Light::Rect {
            center: Vec3::Y,
            u: Vec3::new(2.0, 0.0, 0.0),
            v: Vec3::new(0.0, 0.0, 3.0),
            radiance: Vec3::splat(4.0)
        }
    );
    let point = LightSpec::Point { position: [1.0, 2.0, 3.0], intensity: [5.0; 3] };
    assert_eq!(Light::from(&point), Light::Point { position: Vec3::new(1.0, 2.0, 3.0), intensity: Vec3::splat(5.0) });
    let sphere = LightSpec::Sphere { center: [0.0; 3], radius: 0.5, radiance: [6.0; 3] };
    assert_eq!(Light::from(&sphere), Light::Sphere { center: Vec3::ZERO, radius: 0.5, radiance: Vec3::splat(6.0) });
    let diffuse = MaterialSpec::Diffuse { mesh: None, albedo: [0.1, 0.2, 0.3] };
    assert_eq!(Material::from(&diffuse), Material::Diffuse { albedo: Vec3::new(0.1, 0.2, 0.3) });
    let mr = MaterialSpec::MetallicRoughness {
        mesh: Some("a".into()),
        base_color: [0.5; 3],
        metallic: 1.0,
        roughness: 0.25,
    };
    assert_eq!(
        Material::from(&mr),
        Material::MetallicRoughness { base_color: Vec3::splat(0.5), metallic: 1.0, roughness: 0.25 }
    );
}
