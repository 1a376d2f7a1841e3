use super::*;

#[test]
fn frame_is_orthonormal() {
    for n in [Vec3::X, Vec3::Y, Vec3::Z, -Vec3::Z, Vec3::new(0.3, -0.4, 0.866).normalize()] {
        let f = Frame::from_normal(n);
        assert!((f.t.length() - 1.0).abs() < 1e-5);
        assert!((f.b.length() - 1.0).abs() < 1e-5);
        assert!(f.t.dot(f.b).abs() < 1e-5 && f.t.dot(n).abs() < 1e-5 && f.b.dot(n).abs() < 1e-5);
        assert!((f.to_world(Vec3::Z) - n).length() < 1e-6);
    }
}

#[test]
fn offset_moves_along_the_normal() {
    for p in [Vec3::new(1000.0, -3.0, 0.001), Vec3::new(-5.0, 0.0, 2.0)] {
        let n = Vec3::new(0.6, -0.8, 0.0);
        let q = offset_ray_origin(p, n);
        assert!((q - p).dot(n) > 0.0, "{p} -> {q}");
        assert!((q - p).length() < 1e-2);
    }
}
