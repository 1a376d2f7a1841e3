//! The shape of the 8-wide tree that both its builder (`wide_bvh`) and the SAH-optimal
//! collapse that plans it (`wide_collapse`) need: the node width, the leaf pack size and the
//! SAH costs of a node and a pack test. In a file of their own so that the collapse does not
//! import the tree it plans (no module cycle).

/// Children per node.
pub(crate) const WIDTH: usize = 8;
/// Triangles per leaf pack.
pub(crate) const PACK: usize = 4;
/// SAH cost of entering an inner child's box (one 8-box node test) ...
pub(crate) const C_NODE: f32 = 1.0;
/// ... and of testing one 4-triangle pack: about half a node test (one SSE Möller-Trumbore
/// over 3 cache lines, against 6 AVX FMAs, the hit-child sort and the stack over 4), inside
/// the flat optimum of the SAH-optimal collapse (`wide_collapse`) below 0.5. Measured with
/// `tests/peers/embree`'s rays on the 81,920-triangle icosphere, one thread, paired runs
/// (A B A B ..., median of 7; single best-of-5 runs drifted by 10 % on this VM), rate over
/// the greedy collapse this replaced, incoherent / camera rays: 0.3: +8.9 % / +6.2 %, 0.5:
/// +7.4 % / +4.7 %, 1.0: +4.6 % / +3.3 %, 2.0: +4.3 % / +3.3 %; 0.1 and 0.2 were within 3 %
/// of 0.5, and the Mitsuba reference frame the same within 1 %.
pub(crate) const C_PACK: f32 = 0.5;
