//! Volumes of the pieces of a partitioned surface, each piece closed at its cuts, so that the
//! pieces' volumes add up to the whole mesh's.
//!
//! A piece ("cell") of a closed surface is an open patch and encloses nothing by itself. We
//! close it where it was cut: every *cut* (the edges a cell shares with one neighbouring
//! cell, or the mesh-boundary edges of one cell) gets a cap point `c` (the mean of the cut's
//! vertices, recomputed on every frame), and every cut edge `(u, v)` of the cell, oriented as
//! in the cell's face, is closed by the triangle `(v, u, c)`. The cell's volume is the
//! divergence-theorem sum (Zhang & Chen, ICIP 2001) over its faces and caps,
//!
//! ```text
//! V_cell = 1/6 sum over faces and caps of (p0 - o) . ((p1 - o) x (p2 - o))
//! ```
//!
//! The neighbour across a cut sees each shared edge in the other direction and caps it with
//! the same point, so the two caps cancel: the cells' volumes sum to the mesh's volume
//! exactly, on the bind pose and on every deformed frame. A cut made of closed edge loops
//! closes its cell exactly (then `V_cell` does not depend on `o`); where three or more cells
//! meet at a vertex the cut is an open chain and the fan leaves a sliver unclosed, so `o` is
//! taken at the mean of the cell's own cap points, which keeps the sliver's lever arm small.
//!
//! Why not the cone over the patch from an apex on the bone (the first version of this
//! check): the regions' cones do not fill the solid, so their volumes neither add up nor
//! see a twist that moves the surface along the cut: a 170° LBS twist of a capped tube lost
//! 15.5% of its volume while its two cone regions read 0.994 and 1.045.

use std::collections::HashMap;

use glam::{DVec3, Vec3};
use rayon::prelude::*;

/// Marks a face that belongs to no cell.
pub const NO_CELL: u32 = u32::MAX;

/// One cut: the vertices whose mean is its cap point.
#[derive(Debug, Clone, PartialEq)]
struct Cut {
    vertices: Vec<u32>,
}

/// One cell: its faces and its cut edges.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Cell {
    /// Indices of the mesh faces in the cell.
    pub faces: Vec<u32>,
    /// Cut edges `(u, v)` as oriented in the cell's face, with their cut's index.
    caps: Vec<(u32, u32, u32)>,
    /// Indices of the cuts this cell touches (for its origin).
    cuts: Vec<u32>,
    /// Per (cut, welded vertex): edges out minus edges in (all 0: the cuts are loops).
    balance: HashMap<(u32, u32), i32>,
}

/// A partition of a mesh's faces into cells, with the cuts that close them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ClosedCells {
    /// The cells, indexed by the cell ids the partition was built from.
    pub cells: Vec<Cell>,
    cuts: Vec<Cut>,
}

/// One face's use of a welded edge: `(face, raw a, raw b, welded a, welded b)`.
type EdgeUse = (u32, u32, u32, u32, u32);

impl ClosedCells {
    /// Closes the cells of `face_cell` (face -> cell index below `count`, or [`NO_CELL`]).
    /// Adjacency is decided on `welded` triangles, so UV seams do not cut a cell; cap points
    /// are taken on the unwelded vertices (the first of each welded id).
    pub fn new(indices: &[[u32; 3]], welded: &[[u32; 3]], face_cell: &[u32], count: usize) -> ClosedCells {
        let mut cells: Vec<Cell> = vec![Cell::default(); count];
        // Undirected welded edge -> the faces' (face, raw directed edge) using it.
        let mut edges: HashMap<(u32, u32), Vec<EdgeUse>> = HashMap::with_capacity(indices.len() * 3 / 2);
        for (f, (t, w)) in indices.iter().zip(welded).enumerate() {
            if face_cell[f] == NO_CELL {
                continue;
            }
            cells[face_cell[f] as usize].faces.push(f as u32);
            for e in 0..3 {
                let (a, b) = (w[e], w[(e + 1) % 3]);
                edges.entry((a.min(b), a.max(b))).or_default().push((f as u32, t[e], t[(e + 1) % 3], a, b));
            }
        }
        // Cut key: (cell, neighbour cell), or (cell, NO_CELL) for the cell's open edges.
        let mut cut_of: HashMap<(u32, u32), u32> = HashMap::new();
        let mut cuts: Vec<Cut> = Vec::new();
        let mut keyed: Vec<_> = edges.into_iter().collect();
        // Deterministic cut numbering whatever the hash order.
        keyed.sort_unstable_by_key(|(k, _)| *k);
        for (_, uses) in keyed {
            let cell_of = |u: &(u32, u32, u32, u32, u32)| face_cell[u.0 as usize];
            let interior = uses.len() == 2 && cell_of(&uses[0]) == cell_of(&uses[1]);
            if interior {
                continue;
            }
            for u in &uses {
                let me = cell_of(u);
                // A manifold edge between two cells is their shared cut; any other edge (open,
                // or used by three or more faces) closes its cell on its own.
                let other = if uses.len() == 2 {
                    uses.iter().map(cell_of).find(|&c| c != me).unwrap_or(NO_CELL)
                } else {
                    NO_CELL
                };
                let key = if other == NO_CELL { (me, NO_CELL) } else { (me.min(other), me.max(other)) };
                let next = cuts.len() as u32;
                let cut = *cut_of.entry(key).or_insert_with(|| {
                    cuts.push(Cut { vertices: Vec::new() });
                    next
                });
                cuts[cut as usize].vertices.extend([u.1, u.2]);
                let cell = &mut cells[me as usize];
                cell.caps.push((u.1, u.2, cut));
                *cell.balance.entry((cut, u.3)).or_default() += 1;
                *cell.balance.entry((cut, u.4)).or_default() -= 1;
                if !cell.cuts.contains(&cut) {
                    cell.cuts.push(cut);
                }
            }
        }
        for c in &mut cuts {
            c.vertices.sort_unstable();
            c.vertices.dedup();
        }
        ClosedCells { cells, cuts }
    }

    /// Whether each cell is exactly closed by its caps: every cut's edges form closed loops
    /// (no vertex where the cut meets a third cell), so its volume does not depend on the
    /// origin. On a limb (rings of faces) slabs are closed; where regions meet in a fan of
    /// three or more they are not.
    pub fn exactly_closed(&self) -> Vec<bool> {
        self.cells.iter().map(|c| c.balance.values().all(|&b| b == 0)).collect()
    }

    /// Each cell's volume on `positions` (same vertex order as at construction).
    pub fn volumes(&self, positions: &[Vec3], indices: &[[u32; 3]]) -> Vec<f64> {
        let points = self.cap_points(positions);
        self.cells.par_iter().map(|c| cell_volume(c, positions, indices, &points)).collect()
    }

    /// Each cell's surface area, caps included (the caps as fans to their cap points).
    pub fn areas(&self, positions: &[Vec3], indices: &[[u32; 3]]) -> Vec<f64> {
        let points = self.cap_points(positions);
        let p = |v: u32| positions[v as usize].as_dvec3();
        let tri = |a: DVec3, b: DVec3, c: DVec3| (b - a).cross(c - a).length() * 0.5;
        self.cells
            .iter()
            .map(|c| {
                let faces: f64 =
                    c.faces.iter().map(|&f| indices[f as usize].map(p)).map(|t| tri(t[0], t[1], t[2])).sum();
                let caps: f64 = c.caps.iter().map(|&(u, v, k)| tri(p(u), p(v), points[k as usize])).sum();
                faces + caps
            })
            .collect()
    }

    fn cap_points(&self, positions: &[Vec3]) -> Vec<DVec3> {
        self.cuts
            .iter()
            .map(|c| {
                c.vertices.iter().map(|&v| positions[v as usize].as_dvec3()).sum::<DVec3>() / c.vertices.len() as f64
            })
            .collect()
    }
}

fn cell_volume(c: &Cell, positions: &[Vec3], indices: &[[u32; 3]], points: &[DVec3]) -> f64 {
    let p = |v: u32| positions[v as usize].as_dvec3();
    let origin = if c.cuts.is_empty() {
        c.faces.first().map_or(DVec3::ZERO, |&f| p(indices[f as usize][0]))
    } else {
        c.cuts.iter().map(|&k| points[k as usize]).sum::<DVec3>() / c.cuts.len() as f64
    };
    let tet = |a: DVec3, b: DVec3, d: DVec3| (a - origin).dot((b - origin).cross(d - origin));
    let faces: f64 = c
        .faces
        .iter()
        .map(|&f| {
            let t = indices[f as usize];
            tet(p(t[0]), p(t[1]), p(t[2]))
        })
        .sum();
    let caps: f64 = c.caps.iter().map(|&(u, v, k)| tet(p(v), p(u), points[k as usize])).sum();
    (faces + caps) / 6.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::deform::intersect::Welding;
    use crate::deform::testmesh::{Tube, tube};
    use crate::deform::volume::signed_volume;

    #[test]
    fn cells_of_a_closed_mesh_add_up_and_close() {
        let spec = Tube { rings: 21, segments: 16, ..Default::default() };
        let (p, t) = tube(&spec);
        let welded = Welding::new(&p).triangles(&t);
        // Five slabs along x by face centroid: cuts are ring loops (jagged where triangles
        // straddle), caps at the tube's ends stay in the end cells.
        let face_cell: Vec<u32> = t
            .iter()
            .map(|f| {
                let x = f.iter().map(|&v| p[v as usize].x).sum::<f32>() / 3.0;
                ((x / spec.length * 5.0) as u32).min(4)
            })
            .collect();
        let cells = ClosedCells::new(&t, &welded, &face_cell, 5);
        let whole = signed_volume(&p, &t);
        let v = cells.volumes(&p, &t);
        assert!((v.iter().sum::<f64>() - whole).abs() < 1e-9 * whole.abs(), "{v:?} vs {whole}");
        // Each slab is a fifth of a prism.
        for x in &v {
            assert!((x / whole - 0.2).abs() < 0.03, "{v:?}");
        }
        // Deform (shear and squash): the sum still equals the whole, and a cell's volume does
        // not depend on where the world origin is.
        let q: Vec<Vec3> = p.iter().map(|a| Vec3::new(a.x, a.y * (1.0 + 0.3 * a.x), a.z + 0.2 * a.x * a.x)).collect();
        let moved: Vec<Vec3> = q.iter().map(|a| *a + Vec3::new(40.0, -7.0, 3.0)).collect();
        let (vq, vm) = (cells.volumes(&q, &t), cells.volumes(&moved, &t));
        assert!((vq.iter().sum::<f64>() - signed_volume(&q, &t)).abs() < 1e-6);
        for (a, b) in vq.iter().zip(&vm) {
            assert!((a - b).abs() < 1e-4 * a.abs(), "{a} vs {b}");
        }
        assert!(cells.exactly_closed().iter().all(|c| *c));
        let areas = cells.areas(&p, &t);
        assert!(areas.iter().all(|a| *a > 0.0));
    }
}
