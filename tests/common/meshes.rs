//! Closed triangle meshes for the STL tests, written as binary or ASCII STL.

use std::collections::HashMap;
use std::path::Path;

pub type Mesh = (Vec<[f64; 3]>, Vec<[u32; 3]>);

/// A box `lo..hi` with each face cut into `m x m` squares of two triangles, outward.
pub fn cuboid(lo: [f64; 3], hi: [f64; 3], m: usize) -> Mesh {
    let mut v: Vec<[f64; 3]> = Vec::new();
    let mut f = Vec::new();
    let mut index: HashMap<[i64; 3], u32> = HashMap::new();
    let mut vertex = |g: [usize; 3], v: &mut Vec<[f64; 3]>| -> u32 {
        let key = g.map(|x| x as i64);
        *index.entry(key).or_insert_with(|| {
            v.push(std::array::from_fn(|a| {
                lo[a] + (hi[a] - lo[a]) * g[a] as f64 / m as f64
            }));
            v.len() as u32 - 1
        })
    };
    // For each axis and side, the face's grid; corners ordered so the normal points out.
    for axis in 0..3 {
        let (u, w) = ((axis + 1) % 3, (axis + 2) % 3);
        for side in [0, m] {
            for i in 0..m {
                for j in 0..m {
                    let g = |di: usize, dj: usize| {
                        let mut c = [0; 3];
                        c[axis] = side;
                        c[u] = i + di;
                        c[w] = j + dj;
                        c
                    };
                    let q = [g(0, 0), g(1, 0), g(1, 1), g(0, 1)].map(|c| vertex(c, &mut v));
                    // (u, w, axis) is right-handed: u x w = +axis.
                    if side == m {
                        f.push([q[0], q[1], q[2]]);
                        f.push([q[0], q[2], q[3]]);
                    } else {
                        f.push([q[0], q[2], q[1]]);
                        f.push([q[0], q[3], q[2]]);
                    }
                }
            }
        }
    }
    (v, f)
}

/// An icosphere: the icosahedron refined `level` times, vertices on the sphere (20 4^level
/// triangles).
pub fn icosphere(centre: [f64; 3], r: f64, level: u32) -> Mesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let unit = |p: [f64; 3]| {
        let l = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        p.map(|x| x / l)
    };
    let mut v: Vec<[f64; 3]> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .map(unit)
    .to_vec();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut m = |a: u32, b: u32, v: &mut Vec<[f64; 3]>| -> u32 {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let (p, q) = (v[a as usize], v[b as usize]);
                v.push(unit(std::array::from_fn(|k| p[k] + q[k])));
                v.len() as u32 - 1
            })
        };
        f = f
            .into_iter()
            .flat_map(|[a, b, c]| {
                let (ab, bc, ca) = (m(a, b, &mut v), m(b, c, &mut v), m(c, a, &mut v));
                [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
            })
            .collect();
    }
    let v = v
        .into_iter()
        .map(|p| std::array::from_fn(|k| centre[k] + r * p[k]))
        .collect();
    (v, f)
}

fn normal(a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> [f32; 3] {
    let (u, w) = (
        [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
        [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
    );
    let n = [
        u[1] * w[2] - u[2] * w[1],
        u[2] * w[0] - u[0] * w[2],
        u[0] * w[1] - u[1] * w[0],
    ];
    let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt().max(1e-300);
    n.map(|x| (x / l) as f32)
}

pub fn write_binary(path: &Path, (v, f): &Mesh) {
    let tris: Vec<stl_io::Triangle> = f
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| v[i as usize]);
            stl_io::Triangle {
                normal: stl_io::Normal::new(normal(a, b, c)),
                vertices: [a, b, c].map(|p| stl_io::Vertex::new(p.map(|x| x as f32))),
            }
        })
        .collect();
    let mut file = std::fs::File::create(path).unwrap();
    stl_io::write_stl(&mut file, tris.iter()).unwrap();
}

pub fn write_ascii(path: &Path, (v, f): &Mesh) {
    use std::fmt::Write;
    let mut s = String::from("solid test\n");
    for t in f {
        let [a, b, c] = t.map(|i| v[i as usize]);
        let n = normal(a, b, c);
        writeln!(s, "facet normal {} {} {}\n outer loop", n[0], n[1], n[2]).unwrap();
        for p in [a, b, c] {
            writeln!(s, "  vertex {:e} {:e} {:e}", p[0], p[1], p[2]).unwrap();
        }
        writeln!(s, " endloop\nendfacet").unwrap();
    }
    s.push_str("endsolid test\n");
    std::fs::write(path, s).unwrap();
}
