//! Closed triangle surfaces from STL files (CAD exports): reading, placing, checking, and the
//! two queries a fill needs, the signed distance of a point and its closest triangle.
//!
//! - Reading: `stl_io` (binary and ASCII, vertices shared by their exact coordinates).
//! - Placement: `x' = R (s x + t)`: the unit factor `s` first, then `translate`, then
//!   `rotate` about the origin (nalgebra's rotations).
//! - Checks: every edge must be shared by exactly two triangles that run along it in opposite
//!   directions (closed, consistently oriented, manifold), and no triangle may have zero area.
//!   A mesh whose triangles all face inward (negative enclosed volume) is turned outward.
//! - Queries: `parry3d-f64`'s triangle mesh with its bounding-volume hierarchy. The inside test
//!   is the angle-weighted pseudo-normal of the closest feature (face, edge or vertex;
//!   Bærentzen & Aanæs 2005), which for a closed, consistently oriented mesh gives the sign of
//!   the generalised winding number everywhere: no ray is cast, so no ray can slip through
//!   a seam or graze an edge.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};
use parry3d_f64::math::Vector;
use parry3d_f64::query::{PointQuery, PointQueryWithLocation};
use parry3d_f64::shape::{TriMesh, TriMeshFlags};

/// Bytes a triangle costs while loaded: the file's indexed copy (about 60), the placed
/// vertices and triangles (36), parry's hierarchy and pseudo-normals (about 250).
pub const BYTES_PER_TRIANGLE: f64 = 400.0;

/// Where a mesh goes: `x' = rotation (scale x + translate)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Placement {
    /// Metres per file unit (`units`: "m" 1, "mm" 0.001, or a number).
    pub scale: f64,
    pub translate: [f64; 3],
    pub rotation: Rotation3<f64>,
}

impl Default for Placement {
    fn default() -> Self {
        Placement {
            scale: 1.0,
            translate: [0.0; 3],
            rotation: Rotation3::identity(),
        }
    }
}

impl Placement {
    pub fn apply(&self, x: [f64; 3]) -> [f64; 3] {
        let v = Vector3::from(x) * self.scale + Vector3::from(self.translate);
        (self.rotation * v).into()
    }

    /// The rotation about a unit `axis` by `degrees`; `None` for a zero or non-finite axis.
    pub fn axis_angle(axis: [f64; 3], degrees: f64) -> Option<Rotation3<f64>> {
        let a = Vector3::from(axis);
        if !a.iter().all(|c| c.is_finite()) || a.norm() == 0.0 || !degrees.is_finite() {
            return None;
        }
        Some(Rotation3::from_axis_angle(
            &Unit::new_normalize(a),
            degrees.to_radians(),
        ))
    }

    /// A rotation from its matrix (rows), if it is one: orthonormal with determinant +1
    /// within 1e-6.
    pub fn matrix(rows: [[f64; 3]; 3]) -> Result<Rotation3<f64>, String> {
        let m = Matrix3::from_fn(|i, j| rows[i][j]);
        let off = (m.transpose() * m - Matrix3::identity()).abs().max();
        let det = m.determinant();
        let rotation = off <= 1e-6 && (det - 1.0).abs() <= 1e-6;
        if !rotation {
            return Err(format!(
                "is not a rotation matrix: |R^T R - I| = {:.3e} and det R = {:.6} (expected 0 \
                 and 1 within 1e-6; a mirror has det -1)",
                off, det
            ));
        }
        Ok(Rotation3::from_matrix_unchecked(m))
    }
}

/// A closed, outward-oriented triangle surface in its placed pose.
pub struct Mesh {
    /// The file it was read from (for messages and outputs).
    pub file: PathBuf,
    pub vertices: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
    /// Bounding box of the vertices.
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    /// Enclosed volume [m³] and surface area [m²].
    pub volume: f64,
    pub area: f64,
    tree: TriMesh,
}

impl std::fmt::Debug for Mesh {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Mesh({}, {} triangles)",
            self.file.display(),
            self.triangles.len()
        )
    }
}

/// A mesh shared between a case's regions and outputs (cases are cloned; meshes are not).
#[derive(Debug, Clone)]
pub struct SharedMesh(pub Arc<Mesh>);

impl PartialEq for SharedMesh {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
            || (self.0.vertices == other.0.vertices && self.0.triangles == other.0.triangles)
    }
}

impl std::ops::Deref for SharedMesh {
    type Target = Mesh;
    fn deref(&self) -> &Mesh {
        &self.0
    }
}

fn v3(p: [f64; 3]) -> Vector {
    Vector::new(p[0], p[1], p[2])
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// Short form of a point for messages.
pub fn point(p: [f64; 3]) -> String {
    format!(
        "({}, {}, {})",
        crate::Num(p[0]),
        crate::Num(p[1]),
        crate::Num(p[2])
    )
}

impl Mesh {
    /// Reads `file`, places it and checks it. `max_bytes` bounds what loading may allocate
    /// (from the file's size, before reading it). Errors name what is wrong; the caller puts
    /// the file and key in front.
    pub fn load(file: &Path, placement: &Placement, max_bytes: f64) -> Result<Mesh, String> {
        let len = std::fs::metadata(file).map_err(|e| e.to_string())?.len();
        // A binary triangle takes 50 bytes, an ASCII one about 250: at most len / 50.
        let most = len as f64 / 50.0;
        if most * BYTES_PER_TRIANGLE > max_bytes {
            return Err(format!(
                "the file has {} bytes, up to {} triangles needing about {} while loaded, past \
                 the limit of {} (limits.max_bytes)",
                len,
                crate::limits::count(most),
                crate::limits::bytes(most * BYTES_PER_TRIANGLE),
                crate::limits::bytes(max_bytes)
            ));
        }
        let mut reader = std::io::BufReader::new(
            std::fs::File::open(file).map_err(|e| format!("cannot open it: {e}"))?,
        );
        // A binary file states its triangle count: check it against the size, so a damaged
        // header is named rather than read as garbage.
        let mut head = [0u8; 84];
        use std::io::{Read, Seek};
        let n_head = reader.read(&mut head).map_err(|e| e.to_string())?;
        // An ASCII file starts with `solid` in any case, after a UTF-8 byte-order mark and
        // white space if there are any (a binary header may start with `solid` too: it is
        // ASCII only if its head is text).
        let text_head = head[..n_head]
            .strip_prefix(b"\xEF\xBB\xBF")
            .unwrap_or(&head[..n_head]);
        let start = text_head
            .iter()
            .position(|b| !b.is_ascii_whitespace())
            .unwrap_or(text_head.len());
        let ascii = text_head[start..]
            .get(..5)
            .is_some_and(|w| w.eq_ignore_ascii_case(b"solid"))
            && {
                // Text, not a binary count after an 80-byte header (the head may end inside
                // a character: what is before it counts).
                let h = &head[..n_head];
                let valid = match std::str::from_utf8(h) {
                    Ok(t) => Some(t),
                    Err(e) if e.error_len().is_none() => {
                        std::str::from_utf8(&h[..e.valid_up_to()]).ok()
                    }
                    Err(_) => None,
                };
                valid.is_some_and(|t| {
                    t.chars()
                        .all(|c| !c.is_control() || c.is_ascii_whitespace())
                })
            };
        if !ascii {
            if n_head < 84 {
                return Err(format!(
                    "is not an STL file: {len} bytes, shorter than a binary STL header (84)"
                ));
            }
            let count = u32::from_le_bytes([head[80], head[81], head[82], head[83]]) as u64;
            if 84 + 50 * count != len {
                return Err(format!(
                    "is not a valid binary STL: its header states {count} triangles ({} bytes) \
                     but the file has {len} bytes",
                    84 + 50 * count
                ));
            }
        }
        reader
            .seek(std::io::SeekFrom::Start(0))
            .map_err(|e| e.to_string())?;
        // stl_io reads the keywords in lower case, separated by spaces: an ASCII file is
        // handed over so (without its byte-order mark; its numbers keep their value).
        let read = if ascii {
            let mut text = Vec::new();
            reader.read_to_end(&mut text).map_err(|e| e.to_string())?;
            let body = text.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(&text);
            let body: Vec<u8> = body
                .iter()
                .map(|&b| match b {
                    b'\t' => b' ',
                    b => b.to_ascii_lowercase(),
                })
                .collect();
            drop(text);
            stl_io::read_stl(&mut std::io::Cursor::new(body))
        } else {
            stl_io::read_stl(&mut reader)
        };
        let raw = read.map_err(|e| {
            format!(
                "cannot be read as STL ({}): {e}",
                if ascii { "ASCII" } else { "binary" }
            )
        })?;
        if raw.faces.is_empty() {
            return Err("has no triangles".into());
        }
        if let Some(v) = raw
            .vertices
            .iter()
            .find(|v| v.0.iter().any(|c| !c.is_finite()))
        {
            return Err(format!("has a non-finite vertex {:?}", v.0));
        }
        // Vertices shared by value (stl_io shares them by bit pattern, which tells 0 from -0).
        let mut index = rustc_hash::FxHashMap::default();
        let mut remap = Vec::with_capacity(raw.vertices.len());
        let mut file_vertices: Vec<[f64; 3]> = Vec::new();
        for v in &raw.vertices {
            let key = v.0.map(|c| (c + 0.0).to_bits());
            let k = *index.entry(key).or_insert_with(|| {
                file_vertices.push(v.0.map(f64::from));
                file_vertices.len() as u32 - 1
            });
            remap.push(k);
        }
        let mut triangles: Vec<[u32; 3]> = raw
            .faces
            .iter()
            .map(|f| f.vertices.map(|i| remap[i]))
            .collect();
        drop(raw);
        // The export's own defects, judged in its own coordinates (a placement cannot make a
        // good mesh bad, nor hide a bad one).
        let (flo, fhi) = bounding_box(&file_vertices);
        check_triangles(&file_vertices, &triangles, norm(sub(fhi, flo)))?;
        check_edges(&file_vertices, &triangles)?;
        // Each connected shell faces outward on its own, and no two shells cross or nest.
        orient_shells(&file_vertices, &mut triangles)?;
        let vertices: Vec<[f64; 3]> = file_vertices.iter().map(|&v| placement.apply(v)).collect();
        if let Some(k) = vertices
            .iter()
            .position(|v| v.iter().any(|c| !c.is_finite()))
        {
            return Err(format!(
                "placing it (units, translate, rotate) takes the vertex at {} (in the file's \
                 units) to {}: expected finite coordinates in metres",
                point(file_vertices[k]),
                point(vertices[k])
            ));
        }
        let (lo, hi) = bounding_box(&vertices);
        let (mut volume, mut area) = (0.0, 0.0);
        for t in &triangles {
            let [a, b, c] = t.map(|i| vertices[i as usize]);
            let n = cross(sub(b, a), sub(c, a));
            area += 0.5 * norm(n);
            // Divergence theorem, about the box's corner (less cancellation than the origin).
            let a0 = sub(a, lo);
            volume += (a0[0] * n[0] + a0[1] * n[1] + a0[2] * n[2]) / 6.0;
        }
        if !(area.is_normal() && volume.abs().is_normal()) {
            // Far below any particle spacing (a factor meant for another unit): nothing the
            // lattice or the inside test can resolve.
            return Err(format!(
                "placed, it encloses {} m^3 within {} m^2, from {} to {}: expected a part of \
                 measurable size in metres (check `units`)",
                crate::Num(volume.abs()),
                crate::Num(area),
                point(lo),
                point(hi)
            ));
        }
        // Every shell faces outward (`orient_shells`): the volume is positive.
        volume = volume.abs();
        let tree = TriMesh::with_flags(
            vertices.iter().map(|&p| v3(p)).collect(),
            triangles.clone(),
            TriMeshFlags::ORIENTED,
        )
        .map_err(|e| format!("cannot be indexed: {e:?}"))?;
        Ok(Mesh {
            file: file.to_path_buf(),
            vertices,
            triangles,
            lo,
            hi,
            volume,
            area,
            tree,
        })
    }

    /// Signed distance of `p` to the surface: positive inside, negative outside.
    pub fn signed_distance(&self, p: [f64; 3]) -> f64 {
        let q = v3(p);
        let proj = self.tree.project_local_point(q, false);
        let d = (proj.point - q).length();
        if proj.is_inside {
            d
        } else {
            -d
        }
    }

    /// The triangle closest to `p` and the closest point on it.
    pub fn closest(&self, p: [f64; 3]) -> (usize, [f64; 3]) {
        let (proj, (tri, _)) = self.tree.project_local_point_and_get_location(v3(p), false);
        (tri as usize, [proj.point.x, proj.point.y, proj.point.z])
    }

    /// The point of triangle `t` closest to `p`.
    pub fn closest_on(&self, t: usize, p: [f64; 3]) -> [f64; 3] {
        let [a, b, c] = self.triangles[t].map(|i| v3(self.vertices[i as usize]));
        let proj = parry3d_f64::shape::Triangle::new(a, b, c).project_local_point(v3(p), true);
        [proj.point.x, proj.point.y, proj.point.z]
    }

    /// Area, centre and unit outward normal of triangle `t`.
    pub fn triangle(&self, t: usize) -> (f64, [f64; 3], [f64; 3]) {
        let [a, b, c] = self.triangles[t].map(|i| self.vertices[i as usize]);
        let n = cross(sub(b, a), sub(c, a));
        let len = norm(n);
        let centre = std::array::from_fn(|k| (a[k] + b[k] + c[k]) / 3.0);
        (0.5 * len, centre, n.map(|x| x / len))
    }

    pub fn bytes(&self) -> usize {
        // Placed copy plus parry's (its vertices, indices, hierarchy, pseudo-normals).
        self.vertices.capacity() * 24 + self.triangles.capacity() * 12 + self.triangles.len() * 250
    }
}

/// The corners of the box around `vertices`.
fn bounding_box(vertices: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    vertices.iter().fold(
        ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
        |(lo, hi), p| {
            (
                std::array::from_fn(|a| lo[a].min(p[a])),
                std::array::from_fn(|a| hi[a].max(p[a])),
            )
        },
    )
}

/// Signed volume enclosed by `triangles` (positive when they face outward).
fn signed_volume(vertices: &[[f64; 3]], triangles: &[[u32; 3]], about: [f64; 3]) -> f64 {
    triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| vertices[i as usize]);
            let n = cross(sub(b, a), sub(c, a));
            let a0 = sub(a, about);
            (a0[0] * n[0] + a0[1] * n[1] + a0[2] * n[2]) / 6.0
        })
        .sum()
}

/// Splits a closed mesh into its connected shells (triangles joined through shared
/// vertices), turns each shell that faces inward, and refuses shells that cross each other
/// or lie inside one another: the fill's inside test is that of one closed, outward
/// surface, and for two solids that overlap or nest it would fill neither their union nor
/// their difference. Messages name the shell (its number, triangle count and box, in the
/// file's units).
fn orient_shells(vertices: &[[f64; 3]], triangles: &mut [[u32; 3]]) -> Result<(), String> {
    // Union-find over the vertices.
    let mut parent: Vec<u32> = (0..vertices.len() as u32).collect();
    fn root(parent: &mut [u32], mut v: u32) -> u32 {
        while parent[v as usize] != v {
            parent[v as usize] = parent[parent[v as usize] as usize];
            v = parent[v as usize];
        }
        v
    }
    for t in triangles.iter() {
        for k in 1..3 {
            let (a, b) = (root(&mut parent, t[0]), root(&mut parent, t[k]));
            if a != b {
                parent[a.max(b) as usize] = a.min(b);
            }
        }
    }
    let mut shell_of: rustc_hash::FxHashMap<u32, usize> = Default::default();
    let mut shells: Vec<Vec<usize>> = Vec::new();
    for (i, t) in triangles.iter().enumerate() {
        let r = root(&mut parent, t[0]);
        let k = *shell_of.entry(r).or_insert_with(|| {
            shells.push(Vec::new());
            shells.len() - 1
        });
        shells[k].push(i);
    }
    let n = shells.len();
    let tris = |k: usize, triangles: &[[u32; 3]]| -> Vec<[u32; 3]> {
        shells[k].iter().map(|&i| triangles[i]).collect()
    };
    let boxes: Vec<([f64; 3], [f64; 3])> = (0..n)
        .map(|k| {
            let pts: Vec<[f64; 3]> = tris(k, triangles)
                .iter()
                .flatten()
                .map(|&v| vertices[v as usize])
                .collect();
            bounding_box(&pts)
        })
        .collect();
    let name = |k: usize| {
        if n == 1 {
            "the surface".to_string()
        } else {
            format!(
                "shell {} of {n} ({} triangles, from {} to {} in the file's units)",
                k + 1,
                shells[k].len(),
                point(boxes[k].0),
                point(boxes[k].1)
            )
        }
    };
    for k in 0..n {
        let v = signed_volume(vertices, &tris(k, triangles), boxes[k].0);
        if !v.is_normal() {
            return Err(format!(
                "{} encloses no volume ({} in the file's units): a closed surface of zero \
                 thickness",
                name(k),
                crate::Num(v)
            ));
        }
        if v < 0.0 {
            // An inward-facing shell (an export's flipped body): turned on its own.
            for &i in &shells[k] {
                triangles[i].swap(1, 2);
            }
        }
    }
    if n == 1 {
        return Ok(());
    }
    // Shells whose boxes overlap may cross or nest: test those pairs with parry's queries
    // (the surfaces' intersection, then a point of one inside the other).
    let overlap = |a: usize, b: usize| {
        (0..3).all(|x| boxes[a].0[x] <= boxes[b].1[x] && boxes[b].0[x] <= boxes[a].1[x])
    };
    let mut meshes: Vec<Option<TriMesh>> = (0..n).map(|_| None).collect();
    let mut mesh_of = |k: usize, triangles: &[[u32; 3]]| -> Result<TriMesh, String> {
        if let Some(m) = &meshes[k] {
            return Ok(m.clone());
        }
        let mut local: rustc_hash::FxHashMap<u32, u32> = Default::default();
        let mut pts = Vec::new();
        let idx: Vec<[u32; 3]> = tris(k, triangles)
            .iter()
            .map(|t| {
                t.map(|v| {
                    *local.entry(v).or_insert_with(|| {
                        pts.push(v3(vertices[v as usize]));
                        pts.len() as u32 - 1
                    })
                })
            })
            .collect();
        let m = TriMesh::with_flags(pts, idx, TriMeshFlags::ORIENTED)
            .map_err(|e| format!("{} cannot be indexed: {e:?}", name(k)))?;
        meshes[k] = Some(m.clone());
        Ok(m)
    };
    for a in 0..n {
        for b in a + 1..n {
            if !overlap(a, b) {
                continue;
            }
            let (ma, mb) = (mesh_of(a, triangles)?, mesh_of(b, triangles)?);
            let id = parry3d_f64::math::Pose::identity();
            let crossing = parry3d_f64::query::intersection_test(&id, &ma, &id, &mb)
                .map_err(|e| format!("cannot compare {} with {}: {e:?}", name(a), name(b)))?
                .intersecting;
            if crossing {
                return Err(format!(
                    "{} and {} cross each other: the solids overlap, and their fill would be \
                     neither their union nor their difference (merge them into one closed \
                     surface in the export)",
                    name(a),
                    name(b)
                ));
            }
            let inside = |m: &TriMesh, p: [f64; 3]| m.project_local_point(v3(p), false).is_inside;
            let pa = vertices[triangles[shells[a][0]][0] as usize];
            let pb = vertices[triangles[shells[b][0]][0] as usize];
            let (inner, outer) = if inside(&mb, pa) {
                (a, b)
            } else if inside(&ma, pb) {
                (b, a)
            } else {
                continue;
            };
            return Err(format!(
                "{} lies inside {}: a body nested in another (a cavity, or a part inside a \
                 part) is not one solid: give the inner body its own region (regions later in \
                 the case take their points from earlier ones)",
                name(inner),
                name(outer)
            ));
        }
    }
    Ok(())
}

/// Refuses zero-area triangles (area below 1e-12 of the mesh's size squared: repeated or
/// collinear corners), with their count and where the first is.
fn check_triangles(vertices: &[[f64; 3]], triangles: &[[u32; 3]], size: f64) -> Result<(), String> {
    let floor = 1e-12 * size * size;
    let mut bad = triangles.iter().filter(|t| {
        let [a, b, c] = t.map(|i| vertices[i as usize]);
        t[0] == t[1]
            || t[1] == t[2]
            || t[0] == t[2]
            || 0.5 * norm(cross(sub(b, a), sub(c, a))) <= floor
    });
    if let Some(first) = bad.next() {
        let count = 1 + bad.count();
        return Err(format!(
            "has {count} degenerate (zero-area) triangle{} of {}, the first at {} (in the \
             file's units): repair the export (most CAD tools can remove them)",
            if count == 1 { "" } else { "s" },
            triangles.len(),
            point(vertices[first[0] as usize])
        ));
    }
    Ok(())
}

/// Refuses a surface that is not closed, not manifold, or not consistently oriented: every
/// edge must be run once in each direction by its two triangles.
fn check_edges(vertices: &[[f64; 3]], triangles: &[[u32; 3]]) -> Result<(), String> {
    // Directed edge -> how often it is run.
    let mut runs: rustc_hash::FxHashMap<(u32, u32), u32> = Default::default();
    runs.reserve(3 * triangles.len());
    for t in triangles {
        for k in 0..3 {
            *runs.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
        }
    }
    let (mut open, mut flipped, mut shared) = (Vec::new(), Vec::new(), Vec::new());
    for (&(a, b), &n) in &runs {
        let back = runs.get(&(b, a)).copied().unwrap_or(0);
        if n + back > 2 {
            if a < b || back == 0 {
                shared.push((a, b));
            }
        } else if back == 0 && n == 1 {
            open.push((a, b));
        } else if n == 2 {
            flipped.push((a, b));
        }
    }
    let at = |e: &[(u32, u32)]| {
        let &(a, b) = e.iter().min().expect("non-empty");
        format!(
            "{} to {} (in the file's units)",
            point(vertices[a as usize]),
            point(vertices[b as usize])
        )
    };
    if !shared.is_empty() {
        return Err(format!(
            "is not manifold: {} edge{} shared by more than two triangles, one from {}",
            shared.len(),
            if shared.len() == 1 { " is" } else { "s are" },
            at(&shared)
        ));
    }
    if !open.is_empty() {
        return Err(format!(
            "is not closed: {} open edge{} (each bounds one triangle only), one from {}: the \
             inside of an open surface is undefined",
            open.len(),
            if open.len() == 1 { "" } else { "s" },
            at(&open)
        ));
    }
    if !flipped.is_empty() {
        return Err(format!(
            "has inconsistent orientation: {} edge{} run the same way by both triangles that \
             share {}, one from {}: some triangles face inward and others outward (flip them \
             in the export or a mesh tool)",
            flipped.len(),
            if flipped.len() == 1 { " is" } else { "s are" },
            if flipped.len() == 1 { "it" } else { "them" },
            at(&flipped)
        ));
    }
    Ok(())
}
