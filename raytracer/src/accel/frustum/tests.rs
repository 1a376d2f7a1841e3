use glam::{Vec2, Vec3};

use super::*;
use crate::{Camera, camera::CameraRays, fixtures};

/// Two icospheres (one static, one deforming) and a floor, so both layers have leaves.
fn accel() -> SceneAccel {
    let mut scene = fixtures::empty_scene(0.5);
    let mut fixed = fixtures::icosphere("fixed", Vec3::new(-0.6, 0.0, 0.0), 0.5, 4, true);
    fixed.is_static = true;
    scene.meshes.push(fixed);
    scene.meshes.push(fixtures::icosphere("moving", Vec3::new(0.5, 0.1, -0.3), 0.6, 3, true));
    scene.meshes.push(fixtures::floor_quad("floor", -0.5, 3.0));
    SceneAccel::build(&scene).unwrap()
}

fn xorshift(state: &mut u32) -> f32 {
    *state ^= *state << 13;
    *state ^= *state >> 17;
    *state ^= *state << 5;
    (*state >> 8) as f32 / (1u32 << 24) as f32
}

#[test]
fn pixel_leaves_give_the_traversals_hits_bit_for_bit() {
    let accel = accel();
    let (w, h) = (48, 32);
    for camera in [
        Camera::look_at(Vec3::new(0.0, 0.4, 3.0), Vec3::ZERO, Vec3::Y, 40.0),
        // Close and tilted: pixels cover many triangles, some frusta overflow.
        Camera::look_at(Vec3::new(1.5, 1.2, 0.2), Vec3::new(-0.6, 0.0, 0.0), Vec3::Y, 70.0),
    ] {
        let cam = CameraRays::new(&camera, w, h).unwrap();
        let mut leaves = PixelLeaves::default();
        let (mut used, mut hits, mut state) = (0, 0, 7u32);
        for y in 0..h {
            for x in 0..w {
                let f = Frustum::pixel(cam.origin(), x, y, |r| cam.direction(r)).unwrap();
                if !leaves.gather(&accel, &f) {
                    continue;
                }
                used += 1;
                // Corners and edges of the pixel as well as its inside.
                let mut points =
                    vec![Vec2::ZERO, Vec2::new(0.999_999, 0.0), Vec2::new(0.0, 0.999_999), Vec2::splat(0.5)];
                points.extend((0..12).map(|_| Vec2::new(xorshift(&mut state), xorshift(&mut state))));
                for p in points {
                    let dir = cam.direction(Vec2::new(x as f32, y as f32) + p);
                    let ray = Ray::new(cam.origin().into(), dir.into(), 0.0, f32::INFINITY);
                    let want = accel.intersect(ray).map(|h| (h.t.to_bits(), h.slot));
                    let got = leaves.intersect(&accel, ray).map(|h| (h.t.to_bits(), h.slot));
                    assert_eq!(got, want, "pixel {x},{y} at {p}");
                    hits += usize::from(want.is_some());
                    // A shorter ray (the ground or a light in front) too.
                    let short = Ray { tmax: 2.5, ..ray };
                    let want = accel.intersect(short).map(|h| (h.t.to_bits(), h.slot));
                    assert_eq!(leaves.intersect(&accel, short).map(|h| (h.t.to_bits(), h.slot)), want);
                }
            }
        }
        assert!(used > (w * h) as usize / 2, "only {used} pixels used their leaves");
        assert!(hits > 1000, "{hits}");
    }
}

#[test]
fn frusta_reject_boxes_outside_and_keep_boxes_inside() {
    let f = Frustum::new(
        Vec3::ZERO,
        [
            Vec3::new(-0.1, -0.1, -1.0),
            Vec3::new(0.1, -0.1, -1.0),
            Vec3::new(0.1, 0.1, -1.0),
            Vec3::new(-0.1, 0.1, -1.0),
        ],
    )
    .unwrap();
    // On the axis, in front.
    assert!(f.may_touch(Vec3::new(-0.01, -0.01, -5.0), Vec3::new(0.01, 0.01, -4.0)));
    // Straddling a side plane (the frustum is 0.2 wide on each side at z = -2).
    assert!(f.may_touch(Vec3::new(0.1, 0.0, -2.1), Vec3::new(0.3, 0.1, -2.0)));
    // Beside the frustum, and behind the eye.
    assert!(!f.may_touch(Vec3::new(0.5, 0.0, -2.1), Vec3::new(0.7, 0.1, -2.0)));
    assert!(!f.may_touch(Vec3::new(-0.05, -0.05, 1.0), Vec3::new(0.05, 0.05, 2.0)));
    // A degenerate square has no frustum.
    assert!(Frustum::new(Vec3::ZERO, [Vec3::NEG_Z; 4]).is_none());
}

#[test]
fn a_frustum_around_directions_holds_them_and_gives_their_hits() {
    let accel = accel();
    let origin = Vec3::new(0.2, 0.5, 2.5);
    let mut leaves = PixelLeaves::default();
    let (mut state, mut gathered) = (11u32, 0);
    for _ in 0..300 {
        // Eight directions within a small cone around a random aim at the scene.
        let aim = (Vec3::new(xorshift(&mut state) - 0.5, xorshift(&mut state) - 0.7, -1.0)).normalize();
        let spread = 0.02 * xorshift(&mut state);
        let dirs: [Vec3; 8] = std::array::from_fn(|_| {
            let j = Vec3::new(xorshift(&mut state), xorshift(&mut state), xorshift(&mut state)) - 0.5;
            (aim + spread * j).normalize()
        });
        let f = Frustum::around(origin, &dirs).expect("a narrow cone has a frustum");
        for d in dirs {
            assert!(f.normals.iter().all(|n| n.dot(d) > 0.0));
        }
        if !leaves.gather(&accel, &f) {
            continue;
        }
        gathered += 1;
        for d in dirs {
            let ray = Ray::new(origin.into(), d.into(), 0.0, f32::INFINITY);
            let (a, b) = (leaves.intersect(&accel, ray), accel.intersect(ray));
            assert_eq!(a.map(|h| (h.t.to_bits(), h.slot)), b.map(|h| (h.t.to_bits(), h.slot)), "{d}");
        }
    }
    assert!(gathered > 200, "{gathered}");
    // Identical directions have one, directions too far apart none.
    assert!(Frustum::around(origin, &[Vec3::Z; 8]).is_some());
    assert!(Frustum::around(origin, &[Vec3::Z, Vec3::X, Vec3::NEG_X]).is_none());
    assert!(Frustum::around(origin, &[Vec3::Z, -Vec3::Z]).is_none());
}
