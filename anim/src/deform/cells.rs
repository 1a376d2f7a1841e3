//! Volumes of the pieces of a partitioned surface, each piece closed at its cuts, so that the
//! pieces' volumes add up to the whole mesh's.
//!
//! A piece ("cell") of a closed surface is an open patch and encloses nothing by itself. We
//! close it where it was cut, with cap triangles that the neighbour across the cut shares
//! in the opposite orientation, so that the caps cancel in the sum and every cell is a
//! closed surface of its own. The cell's volume is then the divergence-theorem sum
//! (Zhang & Chen, ICIP 2001) over its faces and caps,
//!
//! ```text
//! V_cell = 1/6 sum over faces and caps of (p0 - o) . ((p1 - o) x (p2 - o))
//! ```
//!
//! which does not depend on the origin `o` because the surface is closed. The caps:
//!
//! * **A cut loop** (the edges two cells share form a closed ring, as between the slabs of a
//!   limb) is fanned to its cut point, the mean of the cut's vertices: the neighbour fans
//!   the same edges, reversed, to the same point.
//! * **A cut chain**: where three or more cells meet at a vertex (a *junction*: an armpit,
//!   a hip, a slab cut running into a region cut), the edges two cells share are open
//!   chains from junction to junction. Each chain is fanned from its first vertex, the same
//!   fan for both cells (reversed for one). What is left open of the cell is then one chord
//!   per chain, from the chain's first junction to its last. The chords of a cell form
//!   closed polygons (the cell's boundary was closed); chords chain the junctions into
//!   networks, and every chord polygon of a network is fanned to one apex, the mean of the
//!   network's junctions, which the neighbour across each chord shares.
//!
//! Every cell is closed exactly, on the bind pose and on every deformed frame, and every
//! cap cancels against its neighbour's, so the cells' volumes add up to the mesh's exactly
//! (Fox's 68 cells: to 9e-16). The price of exactness is the network apex: where a network
//! spans a torso, the fans from its junction polygons to the apex are long cones through
//! the body, and a cell's share of them moves as the junctions move relative to each other
//! ([`ClosedCells::coned`] says which cells hold such cones; the local check does not judge
//! them alone). A chord and its reverse in one cell (two chains between the same two
//! junctions, where a slab cut crosses a region from side to side) close each other and
//! need no apex. Fanning each cell's chord polygons to its own centre would keep the cones
//! short, but then the sum misses the volume of the junction polyhedron, 39% of Fox's.
//! Edges a cell shares with no cell (an open mesh, a face without influences, a
//! non-manifold edge) are fanned to their own cut point; a cell whose such edges do not
//! form loops is not exactly closed ([`ClosedCells::exactly_closed`]).
//!
//! Why not the cone over the patch from an apex on the bone (the first version of this
//! check): the regions' cones do not fill the solid, so their volumes neither add up nor
//! see a twist that moves the surface along the cut: a 170° LBS twist of a capped tube lost
//! 15.5% of its volume while its two cone regions read 0.994 and 1.045.

use std::collections::{BTreeMap, HashMap};

use glam::{DVec3, Vec3};
use rayon::prelude::*;

/// Marks a face that belongs to no cell.
pub const NO_CELL: u32 = u32::MAX;

/// One cell: its faces and the triangles that close it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Cell {
    /// Indices of the mesh faces in the cell.
    pub faces: Vec<u32>,
    /// Caps to a computed point: `(u, v, point)` closes with the triangle `(v, u, point)`.
    caps: Vec<(u32, u32, u32)>,
    /// Caps with a mesh vertex as apex (the fans of cut chains): triangles `[a, b, c]`.
    fans: Vec<[u32; 3]>,
    /// The points this cell's caps use (their mean is the cell's volume origin).
    points: Vec<u32>,
    /// Per (open cut, welded vertex): edges out minus edges in (all 0: the cut is loops).
    balance: HashMap<(u32, u32), i32>,
    /// Whether the cell is closed in part by fans to a junction network's apex.
    coned: bool,
}

/// A partition of a mesh's faces into cells, with the caps that close them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ClosedCells {
    /// The cells, indexed by the cell ids the partition was built from.
    pub cells: Vec<Cell>,
    /// Cap points, each the mean of these (unwelded) vertices on the frame measured.
    points: Vec<Vec<u32>>,
}

/// One face's use of a welded edge: `(face, raw a, raw b, welded a, welded b)`.
type EdgeUse = (u32, u32, u32, u32, u32);

/// A directed cut edge as one cell's face runs it: `(raw a, raw b, welded a, welded b)`.
type CutEdge = (u32, u32, u32, u32);

impl ClosedCells {
    /// Closes the cells of `face_cell` (face -> cell index below `count`, or [`NO_CELL`]).
    /// Adjacency is decided on `welded` triangles, so UV seams do not cut a cell; cap points
    /// are taken on the unwelded vertices.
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
        let mut keyed: Vec<_> = edges.into_iter().collect();
        // Deterministic caps whatever the hash order.
        keyed.sort_unstable_by_key(|(k, _)| *k);
        // Shared cuts: (lower cell, higher cell) -> the edges as the lower cell runs them.
        let mut shared: BTreeMap<(u32, u32), Vec<CutEdge>> = BTreeMap::new();
        // Open cuts (edges a cell shares with no cell), per cell: their point.
        let mut open_point: HashMap<u32, u32> = HashMap::new();
        let mut points: Vec<Vec<u32>> = Vec::new();
        for (_, uses) in keyed {
            let cell_of = |u: &EdgeUse| face_cell[u.0 as usize];
            if uses.len() == 2 {
                let (c0, c1) = (cell_of(&uses[0]), cell_of(&uses[1]));
                if c0 == c1 {
                    continue; // interior edge
                }
                if c0 != NO_CELL && c1 != NO_CELL {
                    let lower = if c0 < c1 { &uses[0] } else { &uses[1] };
                    shared.entry((c0.min(c1), c0.max(c1))).or_default().push((lower.1, lower.2, lower.3, lower.4));
                    continue;
                }
            }
            // Open, next to a face without a cell, or used by three or more faces: the cell
            // closes it on its own.
            for u in &uses {
                let me = cell_of(u);
                if me == NO_CELL {
                    continue;
                }
                let next = points.len() as u32;
                let k = *open_point.entry(me).or_insert_with(|| {
                    points.push(Vec::new());
                    next
                });
                points[k as usize].extend([u.1, u.2]);
                let cell = &mut cells[me as usize];
                cell.caps.push((u.1, u.2, k));
                *cell.balance.entry((k, u.3)).or_default() += 1;
                *cell.balance.entry((k, u.4)).or_default() -= 1;
                if !cell.points.contains(&k) {
                    cell.points.push(k);
                }
            }
        }
        // Per cell: the chords its cut chains left open, `(raw from, raw to, welded from,
        // welded to)`.
        let mut chords: Vec<Vec<(u32, u32, u32, u32)>> = vec![Vec::new(); count];
        // Junction networks: welded junctions joined by chords (union-find).
        let mut network: HashMap<u32, u32> = HashMap::new();
        let mut junction_raw: BTreeMap<u32, u32> = BTreeMap::new();
        for ((lo, hi), cut) in shared {
            let (loops, chains) = trails(&cut);
            if !loops.is_empty() {
                let k = points.len() as u32;
                points.push(loops.iter().flat_map(|&e| [cut[e].0, cut[e].1]).collect());
                for &e in &loops {
                    let (a, b, _, _) = cut[e];
                    cells[lo as usize].caps.push((a, b, k));
                    cells[hi as usize].caps.push((b, a, k));
                }
                for c in [lo, hi] {
                    cells[c as usize].points.push(k);
                }
            }
            for chain in chains {
                let (first, last) = (cut[chain[0]], cut[*chain.last().unwrap_or(&chain[0])]);
                let (s, ws) = (first.0, first.2);
                for &e in &chain {
                    let (a, b, wa, wb) = cut[e];
                    if wa != ws && wb != ws {
                        // The lower cell's edge a -> b closes with (b, a, s); the higher
                        // cell runs b -> a and closes with (a, b, s).
                        cells[lo as usize].fans.push([b, a, s]);
                        cells[hi as usize].fans.push([a, b, s]);
                    }
                }
                chords[lo as usize].push((s, last.1, ws, last.3));
                chords[hi as usize].push((last.1, s, last.3, ws));
                junction_raw.entry(ws).or_insert(s);
                junction_raw.entry(last.3).or_insert(last.1);
                union(&mut network, ws, last.3);
            }
        }
        // One apex per junction network, the mean of its junctions, shared by every chord
        // polygon of the network: their fans cancel between neighbours too.
        let mut network_point: BTreeMap<u32, u32> = BTreeMap::new();
        for (&w, &raw) in &junction_raw {
            let root = find(&mut network, w);
            let next = points.len() as u32;
            let k = *network_point.entry(root).or_insert_with(|| {
                points.push(Vec::new());
                next
            });
            points[k as usize].push(raw);
        }
        for (cell, mut chords) in cells.iter_mut().zip(chords) {
            // A chord and its reverse in one cell (two chains between the same two
            // junctions, as where a slab cut crosses a region from side to side) close each
            // other: their fans to any apex cancel.
            chords.sort_unstable_by_key(|&(_, _, wa, wb)| (wa.min(wb), wa.max(wb), wa > wb));
            let mut kept: Vec<(u32, u32, u32, u32)> = Vec::with_capacity(chords.len());
            for c in chords {
                match kept.last() {
                    Some(&(_, _, wa, wb)) if (wa, wb) == (c.3, c.2) => {
                        kept.pop();
                    }
                    _ => kept.push(c),
                }
            }
            cell.coned = !kept.is_empty();
            for (a, b, wa, _) in kept {
                let k = network_point[&find(&mut network, wa)];
                cell.caps.push((a, b, k));
                if !cell.points.contains(&k) {
                    cell.points.push(k);
                }
            }
        }
        for p in &mut points {
            p.sort_unstable();
            p.dedup();
        }
        ClosedCells { cells, points }
    }

    /// Whether each cell is exactly closed by its caps, so that its volume does not depend
    /// on the origin: true unless the cell has open edges (an open mesh, a neighbour face
    /// without influences, a non-manifold edge) that do not form loops.
    pub fn exactly_closed(&self) -> Vec<bool> {
        self.cells.iter().map(|c| c.balance.values().all(|&b| b == 0)).collect()
    }

    /// Whether each cell is closed in part by cones to a junction network's apex: its
    /// volume then holds a share of the network's interior that moves with junctions
    /// elsewhere on the body, and is not a measure of the cell alone.
    pub fn coned(&self) -> Vec<bool> {
        self.cells.iter().map(|c| c.coned).collect()
    }

    /// Each cell's volume on `positions` (same vertex order as at construction).
    pub fn volumes(&self, positions: &[Vec3], indices: &[[u32; 3]]) -> Vec<f64> {
        let points = self.cap_points(positions);
        self.cells.par_iter().map(|c| cell_volume(c, positions, indices, &points)).collect()
    }

    /// Each cell's surface area, caps included.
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
                let fans: f64 = c.fans.iter().map(|t| tri(p(t[0]), p(t[1]), p(t[2]))).sum();
                faces + caps + fans
            })
            .collect()
    }

    fn cap_points(&self, positions: &[Vec3]) -> Vec<DVec3> {
        self.points
            .iter()
            .map(|vs| vs.iter().map(|&v| positions[v as usize].as_dvec3()).sum::<DVec3>() / vs.len().max(1) as f64)
            .collect()
    }
}

/// Splits a cut's directed edges (as one cell runs them) into closed loops and open chains
/// (junction to junction), deterministically: chains start at the lowest welded vertex
/// with more edges out than in and follow the lowest unused edge. Returns edge indices.
fn trails(cut: &[CutEdge]) -> (Vec<usize>, Vec<Vec<usize>>) {
    let mut out: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    let mut balance: BTreeMap<u32, i32> = BTreeMap::new();
    for (i, e) in cut.iter().enumerate() {
        out.entry(e.2).or_default().push(i);
        *balance.entry(e.2).or_default() += 1;
        *balance.entry(e.3).or_default() -= 1;
    }
    for es in out.values_mut() {
        es.reverse(); // pop() takes the lowest index
    }
    let mut chains = Vec::new();
    let starts: Vec<(u32, i32)> = balance.iter().filter(|(_, b)| **b > 0).map(|(&v, &b)| (v, b)).collect();
    for (start, times) in starts {
        for _ in 0..times {
            let mut chain = Vec::new();
            let mut at = start;
            while let Some(e) = out.get_mut(&at).and_then(|es| es.pop()) {
                chain.push(e);
                at = cut[e].3;
            }
            if !chain.is_empty() {
                chains.push(chain);
            }
        }
    }
    // What no chain took is balanced at every vertex: closed loops.
    let mut loops: Vec<usize> = out.into_values().flatten().collect();
    loops.sort_unstable();
    (loops, chains)
}

/// Union-find over welded vertex ids (absent ids are their own roots).
fn find(parent: &mut HashMap<u32, u32>, v: u32) -> u32 {
    let mut root = v;
    while let Some(&p) = parent.get(&root).filter(|&&p| p != root) {
        root = p;
    }
    // Path compression keeps the chains short.
    let mut at = v;
    while at != root {
        let next = parent.get(&at).copied().unwrap_or(root);
        parent.insert(at, root);
        at = next;
    }
    root
}

fn union(parent: &mut HashMap<u32, u32>, a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        // The lower id is the root: deterministic whatever the order of unions.
        parent.insert(ra.max(rb), ra.min(rb));
    }
}

fn cell_volume(c: &Cell, positions: &[Vec3], indices: &[[u32; 3]], points: &[DVec3]) -> f64 {
    // Any origin gives the same volume for a closed cell; one near the caps keeps the
    // products small.
    let origin = if c.points.is_empty() {
        c.faces.first().map_or(DVec3::ZERO, |&f| positions[indices[f as usize][0] as usize].as_dvec3())
    } else {
        c.points.iter().map(|&k| points[k as usize]).sum::<DVec3>() / c.points.len() as f64
    };
    cell_volume_about(c, positions, indices, points, origin)
}

fn cell_volume_about(c: &Cell, positions: &[Vec3], indices: &[[u32; 3]], points: &[DVec3], origin: DVec3) -> f64 {
    let p = |v: u32| positions[v as usize].as_dvec3();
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
    let fans: f64 = c.fans.iter().map(|t| tet(p(t[0]), p(t[1]), p(t[2]))).sum();
    (faces + caps + fans) / 6.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::deform::intersect::Welding;
    use crate::deform::testmesh::{Tube, tube};
    use crate::deform::volume::signed_volume;

    /// Each cell's volume is the same about any origin: its caps close it.
    fn assert_closed(cells: &ClosedCells, positions: &[Vec3], t: &[[u32; 3]]) {
        let points = cells.cap_points(positions);
        for (i, c) in cells.cells.iter().enumerate() {
            let v = cell_volume(c, positions, t, &points);
            for o in [DVec3::new(40.0, -7.0, 3.0), DVec3::new(-3.0, 25.0, -60.0)] {
                let w = cell_volume_about(c, positions, t, &points, o);
                assert!(
                    (v - w).abs() < 1e-9 * (1.0 + o.length()).powi(2),
                    "cell {i}: {v} about its caps, {w} about {o}"
                );
            }
        }
    }

    /// A capped tube along x, partitioned by `cell_of(face centroid, slab 0 to 4 along x)`
    /// into `count` cells.
    fn tube_cells(cell_of: impl Fn(Vec3, u32) -> u32, count: usize) -> (Vec<Vec3>, Vec<[u32; 3]>, ClosedCells) {
        let spec = Tube { rings: 21, segments: 16, ..Default::default() };
        let (p, t) = tube(&spec);
        let welded = Welding::new(&p).triangles(&t);
        let face_cell: Vec<u32> = t
            .iter()
            .map(|f| {
                let c = f.iter().map(|&v| p[v as usize]).sum::<Vec3>() / 3.0;
                cell_of(c, ((c.x / spec.length * 5.0) as u32).min(4))
            })
            .collect();
        let cells = ClosedCells::new(&t, &welded, &face_cell, count);
        (p, t, cells)
    }

    #[test]
    fn cells_of_a_closed_mesh_add_up_and_close() {
        // Five slabs along x by face centroid: cuts are ring loops (jagged where triangles
        // straddle), caps at the tube's ends stay in the end cells.
        let (p, t, cells) = tube_cells(|_, slab| slab, 5);
        let whole = signed_volume(&p, &t);
        let v = cells.volumes(&p, &t);
        assert!((v.iter().sum::<f64>() - whole).abs() < 1e-9 * whole.abs(), "{v:?} vs {whole}");
        // Each slab is a fifth of a prism.
        for x in &v {
            assert!((x / whole - 0.2).abs() < 0.03, "{v:?}");
        }
        // Deform (shear and squash): the sum still equals the whole, and every cell stays
        // closed.
        let q: Vec<Vec3> = p.iter().map(|a| Vec3::new(a.x, a.y * (1.0 + 0.3 * a.x), a.z + 0.2 * a.x * a.x)).collect();
        let vq = cells.volumes(&q, &t);
        assert!((vq.iter().sum::<f64>() - signed_volume(&q, &t)).abs() < 1e-6);
        assert_closed(&cells, &q, &t);
        assert!(cells.exactly_closed().iter().all(|c| *c));
        let areas = cells.areas(&p, &t);
        assert!(areas.iter().all(|a| *a > 0.0));
    }

    #[test]
    fn cells_meeting_at_junctions_close_and_add_up() {
        // Five slabs along x; slabs 1 to 4 split into halves by the sign of y. Three cells meet
        // where slab 0 meets slab 1's halves, four where two split slabs meet: every cut
        // between halves and between slabs is an open chain from junction to junction.
        let (p, t, cells) = tube_cells(|c, slab| if slab == 0 { 0 } else { 2 * slab - 1 + (c.y > 0.0) as u32 }, 9);
        assert!(cells.cells.iter().any(|c| !c.fans.is_empty()), "the cuts are chains");
        assert!(cells.exactly_closed().iter().all(|c| *c));
        let whole = signed_volume(&p, &t);
        let v = cells.volumes(&p, &t);
        assert!((v.iter().sum::<f64>() - whole).abs() < 1e-9 * whole.abs(), "{v:?} vs {whole}");
        assert!((v[0] / whole - 0.2).abs() < 0.03 && v[1..].iter().all(|x| (x / whole - 0.1).abs() < 0.02), "{v:?}");
        assert_closed(&cells, &p, &t);
        // Twist and bend: the junctions leave the plane they shared; every cell stays closed
        // and the sum stays the mesh's volume up to the junction polyhedron's.
        let q: Vec<Vec3> = p
            .iter()
            .map(|a| {
                let (s, c) = (0.8 * a.x).sin_cos();
                Vec3::new(a.x, a.y * c - a.z * s + 0.1 * a.x * a.x, a.y * s + a.z * c)
            })
            .collect();
        let (vq, wq) = (cells.volumes(&q, &t), signed_volume(&q, &t));
        assert_closed(&cells, &q, &t);
        let gap = (vq.iter().sum::<f64>() - wq).abs() / wq.abs();
        assert!(gap < 1e-4, "cells sum {} vs mesh {wq}: {gap:e}", vq.iter().sum::<f64>());
        eprintln!("junction gap on the twisted tube: {gap:e}");
    }
}
