//! Polygons (with holes) into triangles, for `<polylist>` and `<polygons>`.
//!
//! 1. **Plane**: the outer ring's Newell normal gives the best-fit plane; every ring is
//!    projected onto it in a frame where the outer ring runs counter-clockwise. A ring with a
//!    zero normal (all points on a line, or a figure eight whose lobes cancel) is fanned,
//!    keeping the triangles with an area, and its holes are dropped.
//! 2. **Convex fast path**: an outer ring without holes that turns the same way at every
//!    corner and winds once is fanned from its first corner, the case of nearly every polygon
//!    of a real file.
//! 3. **Holes** are oriented clockwise and bridged into the outer ring one by one, the hole
//!    with the rightmost vertex first: a ray from that vertex towards +x finds the nearest
//!    outer edge, and the bridge goes to the edge's endpoint, or to the reflex vertex inside
//!    the triangle (vertex, hit point, endpoint) with the smallest angle to the ray (Eberly,
//!    *Triangulation by Ear Clipping*; the same construction as earcut's, mirrored). A hole
//!    that no ray connects (it lies outside the outer ring) is dropped and counted.
//! 4. **Ear clipping** with bookkeeping: an ear's status only changes when a neighbour is
//!    clipped, so after the first scan only the two neighbours of each clipped ear are tested
//!    again, and a test only looks at the non-convex corners whose z-order code lies between
//!    those of its triangle's bounding box (earcut's index). That is O(n·r) for n corners and r
//!    reflex ones, O(n²), at worst, and close to O(n log n) for the usual small ears.
//!    Collinear corners are removed without a triangle.
//! 5. **Fallback**: when no ear is left although more than three corners are (self-intersecting
//!    or otherwise broken input), or when the work budget for one polygon is spent, the rest is
//!    fanned and [`Outcome::fell_back`] says so. The loop always ends.
//!
//! Output triangles index the input points and run counter-clockwise about the outer ring's
//! normal, that is, in the polygon's own orientation. Triangles with zero area in the plane are
//! dropped.

use std::collections::VecDeque;

/// Work (ear candidates, grid cells and corners visited) one polygon may spend before the
/// rest is fanned: a fraction of a second.
pub const WORK_BUDGET: u64 = 1 << 24;

/// What happened beyond the plain case.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Outcome {
    /// Ear clipping got stuck or ran out of budget, and the rest was fanned.
    pub fell_back: bool,
    /// Holes that could not be bridged (outside the outer ring, or fewer than 3 points).
    pub holes_dropped: usize,
}

/// Triangulates `points`, split into rings by `rings` (lengths; the first is the outer ring,
/// the others holes). Returns triangles indexing `points`.
pub fn triangulate(points: &[[f64; 3]], rings: &[usize]) -> (Vec<[u32; 3]>, Outcome) {
    let mut out = Vec::new();
    let outcome = Triangulator::default().run(points, rings, &mut out);
    (out, outcome)
}

/// A reusable triangulator: its scratch buffers survive between polygons, so triangulating a
/// million polygons allocates nothing per polygon.
#[derive(Default)]
pub struct Triangulator {
    /// Work its polygons may still spend together, when limited ([`Triangulator::shared`]).
    shared: Option<u64>,
    xy: Vec<[f64; 2]>,
    nodes: Vec<Node>,
    queue: VecDeque<u32>,
    /// The non-convex corners as (z-order code, node), sorted; entries of corners removed or
    /// turned convex since are skipped, and dropped when they are many.
    zorder: Vec<(u32, u32)>,
    stale: usize,
    z_min: [f64; 2],
    /// Code units per unit of length.
    z_scale: [f64; 2],
    holes: Vec<(u32, f64, f64)>,
}

/// A corner of the working ring (a doubly linked list; bridged corners appear twice).
#[derive(Clone, Copy, Debug)]
struct Node {
    /// Index into the input points.
    point: u32,
    prev: u32,
    next: u32,
    removed: bool,
    /// Listed in `Triangulator::zorder` (and not known to be convex).
    listed: bool,
}

/// Twice the signed area of (a, b, c): positive when counter-clockwise.
#[inline]
fn cross(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

/// Is p inside or on counter-clockwise triangle (a, b, c)?
#[inline]
fn in_triangle(a: [f64; 2], b: [f64; 2], c: [f64; 2], p: [f64; 2]) -> bool {
    cross(a, b, p) >= 0.0 && cross(b, c, p) >= 0.0 && cross(c, a, p) >= 0.0
}

/// Newell's normal of a ring (its length is twice the area).
fn newell(ring: &[[f64; 3]]) -> [f64; 3] {
    let mut n = [0.0; 3];
    let Some(&last) = ring.last() else { return n };
    let mut prev = last;
    for &p in ring {
        n[0] += (prev[1] - p[1]) * (prev[2] + p[2]);
        n[1] += (prev[2] - p[2]) * (prev[0] + p[0]);
        n[2] += (prev[0] - p[0]) * (prev[1] + p[1]);
        prev = p;
    }
    n
}

impl Triangulator {
    /// A triangulator whose polygons share `budget` units of work (each also keeps to
    /// [`WORK_BUDGET`]); [`Triangulator::allow`] adds more. Giving each polygon an allowance
    /// in proportion to its corners keeps a file of many hostile polygons linear in its size.
    pub fn shared(budget: u64) -> Triangulator {
        Triangulator {
            shared: Some(budget),
            ..Triangulator::default()
        }
    }

    /// Adds to the shared budget (no effect on an unlimited triangulator).
    pub fn allow(&mut self, work: u64) {
        if let Some(b) = &mut self.shared {
            *b = b.saturating_add(work);
        }
    }

    /// As [`triangulate`], appending to `out` and reusing this triangulator's buffers.
    pub fn run(
        &mut self,
        points: &[[f64; 3]],
        rings: &[usize],
        out: &mut Vec<[u32; 3]>,
    ) -> Outcome {
        let mut outcome = Outcome::default();
        let outer_len = rings
            .first()
            .copied()
            .unwrap_or(points.len())
            .min(points.len());
        let Some(outer) = points.get(..outer_len) else {
            return outcome;
        };
        if outer_len < 3 {
            outcome.holes_dropped = rings.len().saturating_sub(1);
            return outcome;
        }

        // 1. Plane.
        let n = newell(outer);
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if !(len > 0.0 && len.is_finite()) {
            fan_3d(outer, out);
            outcome.holes_dropped = rings.len().saturating_sub(1);
            return outcome;
        }
        let n = [n[0] / len, n[1] / len, n[2] / len];
        // u ⟂ n along the axis n is least aligned with; v = n × u, so (u, v, n) is right-handed
        // and the outer ring runs counter-clockwise in (u, v).
        let axis = if n[0].abs() <= n[1].abs() && n[0].abs() <= n[2].abs() {
            [1.0, 0.0, 0.0]
        } else if n[1].abs() <= n[2].abs() {
            [0.0, 1.0, 0.0]
        } else {
            [0.0, 0.0, 1.0]
        };
        let u = normalize(cross3(axis, n));
        let v = cross3(n, u);
        let origin = outer[0];
        self.xy.clear();
        self.xy.extend(points.iter().map(|p| {
            let d = [p[0] - origin[0], p[1] - origin[1], p[2] - origin[2]];
            [dot(d, u), dot(d, v)]
        }));
        let extent = self
            .xy
            .iter()
            .fold(0.0f64, |m, p| m.max(p[0].abs()).max(p[1].abs()));
        // Twice the area below which a corner counts as straight: rounding noise, not geometry
        // (a million-corner circle still has corners above it).
        let eps = extent * extent * 1e-15;

        // 2. Convex fast path.
        if rings.len() <= 1 && is_convex(&self.xy[..outer_len], eps) {
            fan_nonzero(&self.xy, 0, outer_len, eps, out);
            return outcome;
        }

        // The outer ring as a linked list.
        self.nodes.clear();
        push_ring(&mut self.nodes, 0, outer_len, false);
        let mut start = 0u32;

        // 3. Holes, rightmost first.
        self.holes.clear();
        let mut first = outer_len;
        for &hole_len in rings.iter().skip(1) {
            let end = (first + hole_len).min(points.len());
            if end - first < 3 {
                outcome.holes_dropped += 1;
                first = end;
                continue;
            }
            let ring = &self.xy[first..end];
            let area: f64 = (0..ring.len())
                .map(|i| cross([0.0, 0.0], ring[i], ring[(i + 1) % ring.len()]))
                .sum();
            if area.abs() <= eps {
                outcome.holes_dropped += 1;
                first = end;
                continue;
            }
            let base = self.nodes.len() as u32;
            // Holes run clockwise.
            push_ring(&mut self.nodes, first, end - first, area > 0.0);
            let mut right = base;
            for id in base..self.nodes.len() as u32 {
                let p = self.xy[self.nodes[id as usize].point as usize];
                let r = self.xy[self.nodes[right as usize].point as usize];
                if p[0] > r[0] || (p[0] == r[0] && p[1] > r[1]) {
                    right = id;
                }
            }
            let r = self.xy[self.nodes[right as usize].point as usize];
            self.holes.push((right, r[0], r[1]));
            first = end;
        }
        self.holes
            .sort_by(|a, b| b.1.total_cmp(&a.1).then(b.2.total_cmp(&a.2)));
        for h in 0..self.holes.len() {
            let hole = self.holes[h].0;
            match self.find_bridge(hole, start) {
                Some(bridge) => {
                    self.split(bridge, hole);
                    start = bridge;
                }
                None => outcome.holes_dropped += 1,
            }
        }

        // 4. Ear clipping.
        if self.clip_ears(start, eps, out) {
            outcome.fell_back = true;
        }
        outcome
    }

    #[inline]
    fn xy_of(&self, id: u32) -> [f64; 2] {
        self.xy[self.nodes[id as usize].point as usize]
    }

    #[inline]
    fn corner_cross(&self, id: u32) -> f64 {
        let n = self.nodes[id as usize];
        cross(self.xy_of(n.prev), self.xy_of(id), self.xy_of(n.next))
    }

    /// The outer vertex that the hole vertex `hole` (the hole's rightmost) can see, for a bridge.
    fn find_bridge(&self, hole: u32, start: u32) -> Option<u32> {
        let h = self.xy_of(hole);
        let (hx, hy) = (h[0], h[1]);
        let mut qx = f64::INFINITY;
        let mut best: Option<u32> = None;
        // The nearest edge to the right crossed by the ray y = hy, going up (outer rings run
        // counter-clockwise, so their right side goes up; bridged holes run clockwise, so their
        // left side does).
        let mut p = start;
        loop {
            let next = self.nodes[p as usize].next;
            let (a, b) = (self.xy_of(p), self.xy_of(next));
            if a[1] <= hy && hy <= b[1] && a[1] != b[1] {
                let x = a[0] + (hy - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
                if x >= hx && x < qx {
                    qx = x;
                    let m = if a[0] > b[0] { p } else { next };
                    if x == hx {
                        // The hole touches the edge.
                        return Some(m);
                    }
                    best = Some(m);
                }
            }
            p = next;
            if p == start {
                break;
            }
        }
        let mut m = best?;
        // A reflex vertex inside (hole vertex, hit point, endpoint) would block the bridge: take
        // the one with the smallest angle to the ray instead.
        let stop = m;
        let mp = self.xy_of(m);
        let (mx, my) = (mp[0], mp[1]);
        let mut tan_min = f64::INFINITY;
        let mut p = m;
        loop {
            let pp = self.xy_of(p);
            if hx <= pp[0] && pp[0] <= mx && hx != pp[0] {
                let (a, c) = if hy > my {
                    ([hx, hy], [qx, hy])
                } else {
                    ([qx, hy], [hx, hy])
                };
                if in_triangle(a, [mx, my], c, pp) {
                    let tan = (hy - pp[1]).abs() / (pp[0] - hx);
                    let better = tan < tan_min
                        || (tan == tan_min
                            && (pp[0] < self.xy_of(m)[0]
                                || (pp[0] == self.xy_of(m)[0]
                                    && self.sector_contains_sector(m, p))));
                    if self.locally_inside(p, hole) && better {
                        m = p;
                        tan_min = tan;
                    }
                }
            }
            p = self.nodes[p as usize].next;
            if p == stop {
                break;
            }
        }
        Some(m)
    }

    /// Does the diagonal from `a` to `b` leave `a` into the polygon's interior?
    fn locally_inside(&self, a: u32, b: u32) -> bool {
        let na = self.nodes[a as usize];
        let (pa, pb) = (self.xy_of(a), self.xy_of(b));
        let (prev, next) = (self.xy_of(na.prev), self.xy_of(na.next));
        if cross(prev, pa, next) > 0.0 {
            // convex corner at a
            cross(pa, pb, next) <= 0.0 && cross(pa, prev, pb) <= 0.0
        } else {
            cross(pa, pb, prev) > 0.0 || cross(pa, next, pb) > 0.0
        }
    }

    /// Is the sector of `m` contained in the sector of `p` (two corners at the same point)?
    fn sector_contains_sector(&self, m: u32, p: u32) -> bool {
        let (nm, np) = (self.nodes[m as usize], self.nodes[p as usize]);
        let mp = self.xy_of(m);
        cross(self.xy_of(nm.prev), mp, self.xy_of(np.prev)) > 0.0
            && cross(self.xy_of(np.next), mp, self.xy_of(nm.next)) > 0.0
    }

    /// Links hole vertex `b` into the ring at `a`: … a → b … (hole) … b' → a' …
    fn split(&mut self, a: u32, b: u32) {
        let a2 = self.nodes.len() as u32;
        let b2 = a2 + 1;
        let (na, nb) = (self.nodes[a as usize], self.nodes[b as usize]);
        let (an, bp) = (na.next, nb.prev);
        self.nodes.push(Node {
            prev: b2,
            next: an,
            ..na
        });
        self.nodes.push(Node {
            prev: bp,
            next: a2,
            ..nb
        });
        self.nodes[a as usize].next = b;
        self.nodes[b as usize].prev = a;
        self.nodes[an as usize].prev = a2;
        self.nodes[bp as usize].next = b2;
    }

    fn unlink(&mut self, id: u32) {
        let n = self.nodes[id as usize];
        self.nodes[n.prev as usize].next = n.next;
        self.nodes[n.next as usize].prev = n.prev;
        self.nodes[id as usize].removed = true;
    }

    /// The z-order (Morton) code of a point: 16 bits per axis over the ring's bounds, so that
    /// points in a box have codes between those of the box's corners.
    #[inline]
    fn z_of(&self, p: [f64; 2]) -> u32 {
        let q = |v: f64, lo: f64, scale: f64| ((v - lo) * scale).clamp(0.0, 65535.0) as u32;
        let spread = |mut v: u32| {
            v = (v | (v << 8)) & 0x00ff_00ff;
            v = (v | (v << 4)) & 0x0f0f_0f0f;
            v = (v | (v << 2)) & 0x3333_3333;
            (v | (v << 1)) & 0x5555_5555
        };
        spread(q(p[0], self.z_min[0], self.z_scale[0]))
            | (spread(q(p[1], self.z_min[1], self.z_scale[1])) << 1)
    }

    /// Lists `id` as non-convex if it is and is not listed yet (rare after the first build:
    /// only a removed spike can make a neighbour reflex).
    fn note_reflex(&mut self, id: u32, eps: f64, work: &mut u64) {
        if !self.nodes[id as usize].listed && self.corner_cross(id) <= eps {
            self.nodes[id as usize].listed = true;
            let z = self.z_of(self.xy_of(id));
            let at = self.zorder.partition_point(|&(q, _)| q < z);
            *work += (self.zorder.len() / 64) as u64;
            self.zorder.insert(at, (z, id));
        }
    }

    /// Builds the z-ordered list of the non-convex corners of the ring of `remaining` corners
    /// at `start`.
    fn build_index(&mut self, start: u32, remaining: usize, eps: f64) {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        let mut p = start;
        for _ in 0..remaining {
            let q = self.xy_of(p);
            lo = [lo[0].min(q[0]), lo[1].min(q[1])];
            hi = [hi[0].max(q[0]), hi[1].max(q[1])];
            p = self.nodes[p as usize].next;
        }
        let scale = |extent: f64| if extent > 0.0 { 65535.0 / extent } else { 0.0 };
        self.z_min = lo;
        self.z_scale = [scale(hi[0] - lo[0]), scale(hi[1] - lo[1])];
        self.zorder.clear();
        self.stale = 0;
        let mut p = start;
        for _ in 0..remaining {
            let listed = self.corner_cross(p) <= eps;
            self.nodes[p as usize].listed = listed;
            if listed {
                self.zorder.push((self.z_of(self.xy_of(p)), p));
            }
            p = self.nodes[p as usize].next;
        }
        self.zorder.sort_unstable();
    }

    /// Drops the entries of corners that are gone or convex (keeping the order).
    fn compact_index(&mut self) {
        let nodes = &self.nodes;
        self.zorder
            .retain(|&(_, id)| !nodes[id as usize].removed && nodes[id as usize].listed);
        self.stale = 0;
    }

    /// Is the convex corner `e` an ear: no non-convex corner inside its triangle?
    fn is_ear(&mut self, e: u32, eps: f64, work: &mut u64) -> bool {
        let n = self.nodes[e as usize];
        let (a, b, c) = (self.xy_of(n.prev), self.xy_of(e), self.xy_of(n.next));
        let min_x = a[0].min(b[0]).min(c[0]);
        let max_x = a[0].max(b[0]).max(c[0]);
        let min_y = a[1].min(b[1]).min(c[1]);
        let max_y = a[1].max(b[1]).max(c[1]);
        let (z0, z1) = (self.z_of([min_x, min_y]), self.z_of([max_x, max_y]));
        let mut i = self.zorder.partition_point(|&(z, _)| z < z0);
        while let Some(&(z, r)) = self.zorder.get(i) {
            if z > z1 {
                break;
            }
            i += 1;
            *work += 1;
            let node = self.nodes[r as usize];
            if node.removed || !node.listed {
                continue;
            }
            // A corner that has turned convex never blocks an ear; it is listed again if it
            // turns reflex.
            if self.corner_cross(r) > eps {
                self.nodes[r as usize].listed = false;
                self.stale += 1;
                continue;
            }
            if r == n.prev || r == n.next {
                continue;
            }
            let p = self.xy_of(r);
            if p[0] < min_x || p[0] > max_x || p[1] < min_y || p[1] > max_y {
                continue;
            }
            if p == a || p == b || p == c {
                continue;
            }
            if in_triangle(a, b, c, p) {
                return false;
            }
        }
        true
    }

    /// Clips ears off the ring at `start`; returns true if it had to fan the rest.
    fn clip_ears(&mut self, start: u32, eps: f64, out: &mut Vec<[u32; 3]>) -> bool {
        let mut remaining = 0usize;
        let mut p = start;
        loop {
            remaining += 1;
            p = self.nodes[p as usize].next;
            if p == start || remaining > self.nodes.len() {
                break;
            }
        }
        self.build_index(start, remaining, eps);
        self.queue.clear();
        let mut p = start;
        for _ in 0..remaining {
            self.queue.push_back(p);
            p = self.nodes[p as usize].next;
        }
        let budget = WORK_BUDGET.min(self.shared.unwrap_or(u64::MAX));
        let mut work = 0u64;
        let fell_back = self.clip_loop(start, remaining, eps, budget, &mut work, out);
        if let Some(b) = &mut self.shared {
            *b = b.saturating_sub(work);
        }
        fell_back
    }

    /// The loop of [`Triangulator::clip_ears`], spending at most about `budget`.
    fn clip_loop(
        &mut self,
        start: u32,
        mut remaining: usize,
        eps: f64,
        budget: u64,
        work: &mut u64,
        out: &mut Vec<[u32; 3]>,
    ) -> bool {
        let mut clipped_since_scan = true;
        let mut current = start;
        while remaining > 3 {
            // Drop stale entries once they are half the index.
            if self.stale > 64 && self.stale * 2 > self.zorder.len() {
                *work += self.zorder.len() as u64;
                self.compact_index();
            }
            if *work > budget {
                self.fan_rest(current, eps, out);
                return true;
            }
            *work += 1;
            let Some(e) = self.queue.pop_front() else {
                if !clipped_since_scan {
                    self.fan_rest(current, eps, out);
                    return true;
                }
                // Rescan the whole ring once more (only self-intersecting input gets here).
                clipped_since_scan = false;
                let mut p = current;
                for _ in 0..remaining {
                    self.queue.push_back(p);
                    p = self.nodes[p as usize].next;
                }
                continue;
            };
            if self.nodes[e as usize].removed {
                continue;
            }
            let n = self.nodes[e as usize];
            let cr = self.corner_cross(e);
            if cr.abs() <= eps {
                // Collinear (or a zero-width spike): remove without a triangle.
            } else if cr < 0.0 || !self.is_ear(e, eps, work) {
                continue;
            } else {
                out.push([
                    self.nodes[n.prev as usize].point,
                    n.point,
                    self.nodes[n.next as usize].point,
                ]);
            }
            self.unlink(e);
            remaining -= 1;
            clipped_since_scan = true;
            current = n.next;
            for q in [n.prev, n.next] {
                self.note_reflex(q, eps, work);
                self.queue.push_back(q);
            }
        }
        if remaining == 3 {
            let n = self.nodes[current as usize];
            if self.corner_cross(current).abs() > eps {
                out.push([
                    self.nodes[n.prev as usize].point,
                    n.point,
                    self.nodes[n.next as usize].point,
                ]);
            }
        }
        false
    }

    /// Fans the remaining ring from `start`.
    fn fan_rest(&self, start: u32, eps: f64, out: &mut Vec<[u32; 3]>) {
        let first = self.nodes[start as usize].point;
        let mut b = self.nodes[start as usize].next;
        loop {
            let c = self.nodes[b as usize].next;
            if c == start || b == start {
                break;
            }
            let (pb, pc) = (self.nodes[b as usize].point, self.nodes[c as usize].point);
            let area = cross(
                self.xy[first as usize],
                self.xy[pb as usize],
                self.xy[pc as usize],
            );
            if area.abs() > eps {
                out.push([first, pb, pc]);
            }
            b = c;
        }
    }
}

/// Appends ring `first..first + len` as a closed linked list (reversed if asked).
fn push_ring(nodes: &mut Vec<Node>, first: usize, len: usize, reverse: bool) {
    let base = nodes.len() as u32;
    let len32 = len as u32;
    for k in 0..len32 {
        let point = if reverse {
            first as u32 + len32 - 1 - k
        } else {
            first as u32 + k
        };
        nodes.push(Node {
            point,
            prev: base + (k + len32 - 1) % len32,
            next: base + (k + 1) % len32,
            removed: false,
            listed: false,
        });
    }
}

/// Turns the same way (counter-clockwise or straight) at every corner, and winds once: the
/// direction of travel crosses ±90° exactly twice.
fn is_convex(ring: &[[f64; 2]], eps: f64) -> bool {
    let n = ring.len();
    let mut sign_changes = 0;
    let mut last_dx = 0.0f64;
    for i in 0..n {
        let (a, b, c) = (ring[i], ring[(i + 1) % n], ring[(i + 2) % n]);
        if cross(a, b, c) < -eps {
            return false;
        }
        let dx = b[0] - a[0];
        if dx != 0.0 {
            if last_dx != 0.0 && (dx > 0.0) != (last_dx > 0.0) {
                sign_changes += 1;
            }
            last_dx = dx;
        }
    }
    // close the cycle: compare the last direction with the first non-zero one
    if let Some(first_dx) = (0..n)
        .map(|i| ring[(i + 1) % n][0] - ring[i][0])
        .find(|&d| d != 0.0)
    {
        if (first_dx > 0.0) != (last_dx > 0.0) {
            sign_changes += 1;
        }
    }
    sign_changes <= 2
}

/// Fan from corner `first` of ring `first..first + len`, without zero-area triangles.
fn fan_nonzero(xy: &[[f64; 2]], first: usize, len: usize, eps: f64, out: &mut Vec<[u32; 3]>) {
    for i in first + 1..first + len - 1 {
        if cross(xy[first], xy[i], xy[i + 1]).abs() > eps {
            out.push([first as u32, i as u32, i as u32 + 1]);
        }
    }
}

/// Fan of a ring without a plane (a line, or a figure eight whose lobes cancel), keeping the
/// triangles that have an area in 3D.
fn fan_3d(ring: &[[f64; 3]], out: &mut Vec<[u32; 3]>) {
    let Some(&a) = ring.first() else { return };
    for i in 1..ring.len().saturating_sub(1) {
        let (b, c) = (ring[i], ring[i + 1]);
        let n = cross3(
            [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
            [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
        );
        if dot(n, n) > 0.0 {
            out.push([0, i as u32, i as u32 + 1]);
        }
    }
}

fn cross3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn normalize(a: [f64; 3]) -> [f64; 3] {
    let l = dot(a, a).sqrt();
    [a[0] / l, a[1] / l, a[2] / l]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(ps: &[[f64; 2]]) -> Vec<[f64; 3]> {
        ps.iter().map(|p| [p[0], p[1], 0.0]).collect()
    }

    /// Total area of the triangles (in the xy plane) and whether all run counter-clockwise.
    fn area(points: &[[f64; 3]], tris: &[[u32; 3]]) -> (f64, bool) {
        let mut total = 0.0;
        let mut ccw = true;
        for t in tris {
            let [a, b, c] = t.map(|i| [points[i as usize][0], points[i as usize][1]]);
            let a2 = cross(a, b, c) / 2.0;
            ccw &= a2 > 0.0;
            total += a2.abs();
        }
        (total, ccw)
    }

    fn polygon_area(ring: &[[f64; 3]]) -> f64 {
        let n = newell(ring);
        dot(n, n).sqrt() / 2.0
    }

    #[test]
    fn convex_polygons_are_fanned() {
        let hexagon: Vec<[f64; 3]> = (0..6)
            .map(|i| {
                let a = i as f64 * std::f64::consts::PI / 3.0;
                [a.cos(), a.sin(), 0.0]
            })
            .collect();
        let (tris, outcome) = triangulate(&hexagon, &[6]);
        assert_eq!(tris, vec![[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]]);
        assert_eq!(outcome, Outcome::default());
    }

    #[test]
    fn concave_polygon_is_ear_clipped() {
        // An L shape (6 corners, one reflex) and an arrow with the reflex corner first.
        let l = flat(&[[0., 0.], [2., 0.], [2., 1.], [1., 1.], [1., 2.], [0., 2.]]);
        let (tris, outcome) = triangulate(&l, &[6]);
        assert_eq!(tris.len(), 4);
        assert!(!outcome.fell_back);
        let (a, ccw) = area(&l, &tris);
        assert!((a - 3.0).abs() < 1e-12 && ccw);
        let arrow = flat(&[[1., 1.], [0., 3.], [0., 0.], [3., 0.]]);
        let (tris, _) = triangulate(&arrow, &[4]);
        assert_eq!(tris.len(), 2);
        let (a, ccw) = area(&arrow, &tris);
        assert!((a - polygon_area(&arrow)).abs() < 1e-12 && ccw);
    }

    #[test]
    fn clockwise_polygons_keep_their_orientation() {
        // A concave polygon given clockwise in xy: its triangles run clockwise too.
        let mut l = flat(&[[0., 0.], [2., 0.], [2., 1.], [1., 1.], [1., 2.], [0., 2.]]);
        l.reverse();
        let (tris, _) = triangulate(&l, &[6]);
        assert_eq!(tris.len(), 4);
        for t in &tris {
            let [a, b, c] = t.map(|i| [l[i as usize][0], l[i as usize][1]]);
            assert!(cross(a, b, c) < 0.0);
        }
    }

    #[test]
    fn star_is_not_taken_for_convex() {
        // A regular 10-corner star: every other corner reflex.
        let star: Vec<[f64; 3]> = (0..10)
            .map(|i| {
                let a = i as f64 * std::f64::consts::PI / 5.0;
                let r = if i % 2 == 0 { 2.0 } else { 1.0 };
                [r * a.cos(), r * a.sin(), 0.0]
            })
            .collect();
        let (tris, outcome) = triangulate(&star, &[10]);
        assert_eq!(tris.len(), 8);
        assert!(!outcome.fell_back);
        let (a, ccw) = area(&star, &tris);
        assert!((a - polygon_area(&star)).abs() < 1e-9 && ccw);
        // A pentagram (self-intersecting, all turns the same way) is not "convex" either, and
        // ends in bounded time.
        let pentagram: Vec<[f64; 3]> = (0..5)
            .map(|i| {
                let a = (i * 2) as f64 * 2.0 * std::f64::consts::PI / 5.0;
                [a.cos(), a.sin(), 0.0]
            })
            .collect();
        assert!(!is_convex(
            &pentagram.iter().map(|p| [p[0], p[1]]).collect::<Vec<_>>(),
            0.0
        ));
        let (tris, _) = triangulate(&pentagram, &[5]);
        assert!(tris.len() <= 3);
    }

    #[test]
    fn square_with_square_hole() {
        // 4 outer + 4 hole corners, one bridge: 4 + 4 triangles; area 16 − 4.
        let mut points = flat(&[[0., 0.], [4., 0.], [4., 4.], [0., 4.]]);
        // the hole given counter-clockwise too (it is reoriented)
        points.extend(flat(&[[1., 1.], [3., 1.], [3., 3.], [1., 3.]]));
        let (tris, outcome) = triangulate(&points, &[4, 4]);
        assert_eq!(outcome, Outcome::default());
        assert_eq!(tris.len(), 8);
        let (a, ccw) = area(&points, &tris);
        assert!((a - 12.0).abs() < 1e-12, "area {a}");
        assert!(ccw);
    }

    #[test]
    fn two_holes_and_a_tilted_plane() {
        // A 6×2 rectangle with two unit-square holes, tilted out of every axis plane.
        let flat_pts = [
            [0., 0.],
            [6., 0.],
            [6., 2.],
            [0., 2.],
            [1., 0.5],
            [2., 0.5],
            [2., 1.5],
            [1., 1.5],
            [4., 1.5],
            [5., 1.5],
            [5., 0.5],
            [4., 0.5],
        ];
        let (s, c) = (0.6f64, 0.8f64);
        let points: Vec<[f64; 3]> = flat_pts
            .iter()
            .map(|p| [p[0] * c, p[1], p[0] * s + 7.0])
            .map(|p| [p[0], p[1] * c - p[2] * s, p[1] * s + p[2] * c])
            .collect();
        let (tris, outcome) = triangulate(&points, &[4, 4, 4]);
        assert_eq!(outcome, Outcome::default());
        // 12 corners and 2 bridges (each adds 2 corners): 16 − 2 triangles.
        assert_eq!(tris.len(), 14);
        let total: f64 = tris
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| points[i as usize]);
                let n = cross3(
                    [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
                    [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
                );
                dot(n, n).sqrt() / 2.0
            })
            .sum();
        assert!((total - 10.0).abs() < 1e-9, "area {total}");
    }

    #[test]
    fn hole_outside_is_dropped() {
        let mut points = flat(&[[0., 0.], [1., 0.], [1., 1.], [0., 1.]]);
        points.extend(flat(&[[5., 5.], [6., 5.], [6., 6.]]));
        let (tris, outcome) = triangulate(&points, &[4, 3]);
        assert_eq!(outcome.holes_dropped, 1);
        assert_eq!(tris.len(), 2);
    }

    #[test]
    fn collinear_and_repeated_corners_make_no_triangles() {
        // A square with a midpoint on one edge and a repeated corner: still area 1.
        let ring = flat(&[[0., 0.], [0.5, 0.], [1., 0.], [1., 1.], [1., 1.], [0., 1.]]);
        let (tris, _) = triangulate(&ring, &[6]);
        let (a, _) = area(&ring, &tris);
        assert!((a - 1.0).abs() < 1e-12);
        assert!(tris.len() <= 3);
        for t in &tris {
            let [a, b, c] = t.map(|i| [ring[i as usize][0], ring[i as usize][1]]);
            assert!(cross(a, b, c).abs() > 0.0);
        }
        // All on a line: nothing with area.
        let line = flat(&[[0., 0.], [1., 0.], [2., 0.], [3., 0.]]);
        let (tris, _) = triangulate(&line, &[4]);
        for t in &tris {
            let [a, b, c] = t.map(|i| [line[i as usize][0], line[i as usize][1]]);
            assert_eq!(cross(a, b, c), 0.0);
        }
    }

    #[test]
    fn self_intersecting_input_ends() {
        // A bow tie and a scribble: bounded time and some output, never a hang.
        let bowtie = flat(&[[0., 0.], [1., 1.], [1., 0.], [0., 1.]]);
        let (tris, _) = triangulate(&bowtie, &[4]);
        assert!(tris.len() <= 2);
        let scribble: Vec<[f64; 3]> = (0..200)
            .map(|i| {
                let t = i as f64 * 2.399;
                [
                    t.cos() * (1.0 + (i % 7) as f64),
                    t.sin() * (1.0 + (i % 5) as f64),
                    0.0,
                ]
            })
            .collect();
        let (tris, _) = triangulate(&scribble, &[200]);
        assert!(tris.len() <= 198);
    }

    #[test]
    fn large_serrated_circle_is_clipped_not_fanned() {
        // 20 000 corners, every other one reflex, all in a thin ring: the z-order index keeps
        // each ear test local.
        let n = 20_000;
        let ring: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                let a = i as f64 / n as f64 * std::f64::consts::TAU;
                let r = if i % 2 == 0 { 1.001 } else { 1.0 };
                [r * a.cos(), r * a.sin(), 0.0]
            })
            .collect();
        let mut t = Triangulator::shared(WORK_BUDGET);
        let mut tris = Vec::new();
        let outcome = t.run(&ring, &[n], &mut tris);
        assert!(!outcome.fell_back);
        assert_eq!(tris.len(), n - 2);
        let (a, ccw) = area(&ring, &tris);
        assert!((a - polygon_area(&ring)).abs() < 1e-9 && ccw);
        // It spent well under its allowance of 64 per corner.
        assert!(t.shared.unwrap() > WORK_BUDGET - 64 * n as u64 / 2);
    }

    #[test]
    fn spent_budget_means_fanning() {
        let l = flat(&[[0., 0.], [2., 0.], [2., 1.], [1., 1.], [1., 2.], [0., 2.]]);
        let mut t = Triangulator::shared(0);
        let mut tris = Vec::new();
        assert!(t.run(&l, &[6], &mut tris).fell_back);
        assert_eq!(tris.len(), 4);
        // Convex polygons need no budget.
        tris.clear();
        assert!(
            !t.run(
                &flat(&[[0., 0.], [1., 0.], [1., 1.], [0., 1.], [-0.5, 0.5]]),
                &[5],
                &mut tris
            )
            .fell_back
        );
        assert_eq!(tris.len(), 3);
        // A hostile polygon (random points) with a small budget ends quickly, fanned.
        let mut seed = 7u64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let random: Vec<[f64; 3]> = (0..5000).map(|_| [rnd(), rnd(), 0.0]).collect();
        let mut t = Triangulator::shared(100_000);
        tris.clear();
        assert!(t.run(&random, &[5000], &mut tris).fell_back);
        assert!(tris.len() <= 4998);
        for tri in &tris {
            assert!(tri.iter().all(|&i| i < 5000));
        }
    }

    #[test]
    fn large_concave_polygon() {
        // A comb with 2000 teeth (8000 corners, half of them reflex).
        let teeth = 2000;
        let mut ring = vec![];
        for i in 0..teeth {
            let x = i as f64 * 2.0;
            ring.push([x, 0.0]);
            ring.push([x + 1.0, 0.0]);
            ring.push([x + 1.0, -5.0]);
            ring.push([x + 2.0, -5.0]);
        }
        ring.push([teeth as f64 * 2.0, 1.0]);
        ring.push([0.0, 1.0]);
        // reverse the teeth so that the ring runs counter-clockwise: build then check
        let mut points = flat(&ring);
        if newell(&points)[2] < 0.0 {
            points.reverse();
        }
        let n = points.len();
        let (tris, outcome) = triangulate(&points, &[n]);
        assert!(!outcome.fell_back);
        let (a, ccw) = area(&points, &tris);
        assert!((a - polygon_area(&points)).abs() < 1e-6, "{a}");
        assert!(ccw);
        assert!(tris.len() <= n - 2);
    }
}
