//! Skinning a 100k-vertex, 4-influence mesh (positions and normals) on two cores.
//! Goal (issue 5): under 2 ms per mesh.

use criterion::{Criterion, criterion_group, criterion_main};
use kinetrace_anim::skinning::{SkinnedVertices, Skinning, skin};

mod common;

fn bench(c: &mut Criterion) {
    let mesh = common::chain_tube(400, 250);
    assert!(mesh.positions.len() >= 100_000);
    let world = common::chain_pose(0.25, 0.3);
    let pool = common::two_cores();
    let mut out = SkinnedVertices::default();
    let mut group = c.benchmark_group(format!("skin_{}k_vertices_4_influences_2_threads", mesh.positions.len() / 1000));
    for method in [Skinning::Rigid, Skinning::Lbs, Skinning::Dqs] {
        group.bench_function(method.name(), |b| b.iter(|| pool.install(|| skin(&mesh, &world, method, &[], &mut out))));
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
