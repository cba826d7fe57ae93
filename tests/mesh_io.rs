//! Mesh input: reading STL, OFF and OBJ, triangulating polygons, checking
//! that the triangles bound a solid, and the errors for malformed input.

use std::path::PathBuf;

use glam::{DMat3, DVec2, DVec3};
use raycsg::error::{Error, SourcePos};
use raycsg::mesh::read::{parse_obj, parse_off, parse_stl, read_mesh_file};
use raycsg::mesh::topology::{Check, check, require_solid};
use raycsg::mesh::triangulate::{Triangles, triangulate};
use raycsg::mesh::{Face, PolygonSoup};

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/meshes").join(name)
}

/// The position and message of a located error.
fn located<T: std::fmt::Debug>(r: Result<T, Error>) -> (SourcePos, String) {
    match r {
        Err(Error::At { pos, message, .. }) => (pos, message),
        other => panic!("expected a located error, got {other:?}"),
    }
}

fn pos(line: u32, col: u32) -> SourcePos {
    SourcePos::new(line, col)
}

/// Triangulates and checks, returning both.
fn solid(soup: &PolygonSoup, source: &str) -> (Triangles, Check) {
    let t = triangulate(soup, source).unwrap();
    let c = check(&t);
    (t, c)
}

/// Σ a·(b×c)/6: the enclosed volume, positive for outward-facing triangles.
fn signed_volume(t: &Triangles) -> f64 {
    t.tris
        .iter()
        .map(|&[a, b, c]| corners(t, [a, b, c]).map_or(0.0, |[a, b, c]| a.dot(b.cross(c))))
        .sum::<f64>()
        / 6.0
}

fn corners(t: &Triangles, tri: [u32; 3]) -> Option<[DVec3; 3]> {
    Some([t.vertices[tri[0] as usize], t.vertices[tri[1] as usize], t.vertices[tri[2] as usize]])
}

/// The twelve triangles of the unit cube, outward, over corners `i` at
/// `(i & 1, i >> 1 & 1, i >> 2 & 1)`.
const CUBE_QUADS: [[u32; 4]; 6] =
    [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];

fn cube_corner(i: u32) -> [f32; 3] {
    [(i & 1) as f32, (i >> 1 & 1) as f32, (i >> 2 & 1) as f32]
}

/// A binary STL of the given triangles (corners as f32) with an 80-byte header.
fn binary_stl(header: &[u8], tris: &[[[f32; 3]; 3]]) -> Vec<u8> {
    let mut b = header.to_vec();
    b.resize(80, b' ');
    b.extend_from_slice(&(tris.len() as u32).to_le_bytes());
    for t in tris {
        b.extend_from_slice(&[0u8; 12]);
        for c in t.iter().flatten() {
            b.extend_from_slice(&c.to_le_bytes());
        }
        b.extend_from_slice(&[0, 0]);
    }
    b
}

fn cube_triangles() -> Vec<[[f32; 3]; 3]> {
    CUBE_QUADS
        .iter()
        .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
        .map(|t| t.map(cube_corner))
        .collect()
}

/// An OFF text of a unit cube with the given quads.
fn cube_off(quads: &[[u32; 4]]) -> String {
    let mut s = format!("OFF\n8 {} 0\n", quads.len());
    for i in 0..8 {
        let [x, y, z] = cube_corner(i);
        s += &format!("{x} {y} {z}\n");
    }
    for q in quads {
        s += &format!("4 {} {} {} {}\n", q[0], q[1], q[2], q[3]);
    }
    s
}

// ---- STL ----

#[test]
fn ascii_and_binary_stl_cubes_weld_to_the_same_soup() {
    let ascii = read_mesh_file(&fixture("cube_ascii.stl")).unwrap();
    let binary = read_mesh_file(&fixture("cube_binary_solid_header.stl")).unwrap();
    assert_eq!(ascii.vertices.len(), 8);
    assert_eq!(ascii.faces.len(), 12);
    assert_eq!(ascii.vertices, binary.vertices);
    let indices = |s: &PolygonSoup| s.faces.iter().map(|f| f.indices.clone()).collect::<Vec<_>>();
    assert_eq!(indices(&ascii), indices(&binary));
    // ASCII faces sit at their `facet` keyword; binary ones have no lines.
    assert_eq!(ascii.faces[1].pos, pos(9, 3));
    assert_eq!(binary.faces[1].pos, SourcePos::default());

    let (t, c) = solid(&ascii, "cube_ascii.stl");
    assert!(c.is_clean(), "{c:?}");
    assert_eq!(t.tris.len(), 12);
    assert_eq!(signed_volume(&t), 1.0);
}

#[test]
fn binary_stl_whose_header_starts_with_solid_is_read_as_binary() {
    let bytes = std::fs::read(fixture("cube_binary_solid_header.stl")).unwrap();
    assert!(bytes.starts_with(b"solid"));
    let soup = parse_stl(&bytes, "b.stl").unwrap();
    assert_eq!((soup.vertices.len(), soup.faces.len()), (8, 12));
}

#[test]
fn binary_stl_welds_signed_zeros() {
    let mut tris = cube_triangles();
    for c in tris.iter_mut().flatten().flatten() {
        if *c == 0.0 {
            *c = -0.0;
        }
    }
    // One corner written with +0.0 must land on the same vertex as the others.
    tris[0][0] = [0.0, 0.0, 0.0];
    let soup = parse_stl(&binary_stl(b"binary cube", &tris), "z.stl").unwrap();
    assert_eq!(soup.vertices.len(), 8);
    let (_, c) = solid(&soup, "z.stl");
    assert!(c.is_clean(), "{c:?}");
}

#[test]
fn empty_binary_stl_reads_but_is_not_a_solid() {
    let soup = parse_stl(&binary_stl(b"nothing", &[]), "n.stl").unwrap();
    assert!(soup.faces.is_empty());
    let (t, c) = solid(&soup, "n.stl");
    let (at, m) = located(require_solid(&t, &c, false, &soup, "n.stl"));
    assert_eq!(at, SourcePos::default());
    assert!(m.contains("without triangles"), "{m}");
}

#[test]
fn truncated_binary_stl_names_the_byte_offset() {
    let full = binary_stl(b"binary cube", &cube_triangles());
    let (at, m) = located(parse_stl(&full[..84 + 50 * 5 + 10], "t.stl"));
    assert_eq!(at, SourcePos::default());
    assert!(m.contains("truncated"), "{m}");
    assert!(
        m.contains("ends at byte offset 344, inside triangle 5 (which starts at byte offset 334)"),
        "{m}"
    );

    // The same with a header that begins with "solid": still reported as binary.
    let full = binary_stl(b"solid cube", &cube_triangles());
    let (_, m) = located(parse_stl(&full[..500], "t.stl"));
    assert!(m.contains("binary STL truncated") && m.contains("byte offset 500"), "{m}");

    let mut long = binary_stl(b"binary", &cube_triangles());
    long.extend_from_slice(b"xyz");
    let (_, m) = located(parse_stl(&long, "t.stl"));
    assert!(m.contains("3 bytes of trailing data"), "{m}");
}

#[test]
fn binary_stl_rejects_non_finite_coordinates() {
    let mut tris = cube_triangles();
    tris[2][1][2] = f32::NAN;
    let (_, m) = located(parse_stl(&binary_stl(b"bad", &tris), "nan.stl"));
    // Triangle 2 starts at 84 + 100; corner 1 at 12 + 12 more.
    assert!(m.contains("corner 1 of triangle 2 at byte offset 208"), "{m}");
    assert!(m.contains("expected finite coordinates"), "{m}");
}

#[test]
fn ascii_stl_with_polygon_facets_and_two_solids() {
    let text = "solid a\n facet normal 0 0 0\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n   \
                vertex 1 1 0\n   vertex 0 1 0\n  endloop\n endfacet\nendsolid a\nsolid b\nendsolid b\n";
    let soup = parse_stl(text.as_bytes(), "p.stl").unwrap();
    assert_eq!(soup.faces.len(), 1);
    assert_eq!(soup.faces[0].indices, vec![0, 1, 2, 3]);
    assert_eq!(triangulate(&soup, "p.stl").unwrap().tris.len(), 2);
}

const STL_HEAD: &str = "solid x\nfacet normal 0 0 1\n outer loop\n  vertex 0 0 0\n";

#[test]
fn malformed_ascii_stl_is_located() {
    let cases: &[(String, SourcePos, &str)] = &[
        (format!("{STL_HEAD}  vertex 1 0 nan\n"), pos(5, 14), "expected a finite coordinate"),
        (format!("{STL_HEAD}  vertex 1 0 -inf\n"), pos(5, 14), "expected a finite coordinate"),
        (format!("{STL_HEAD}  vertex 1 0 1e301\n"), pos(5, 14), "found `1e301`"),
        (format!("{STL_HEAD}  vertex 1 0 x\n"), pos(5, 14), "expected a number, found `x`"),
        (format!("{STL_HEAD}  vertex 1 0 0\n endloop\n"), pos(6, 2), "expected at least 3 vertices"),
        (
            format!("{STL_HEAD}  vertex 1 0 0\n  vertex 0 1 0\n endloop\nendsolid x\n"),
            pos(8, 1),
            "expected `endfacet`, found `endsolid`",
        ),
        (format!("{STL_HEAD}  vertex 1 0"), pos(5, 13), "expected a coordinate, found end of file"),
        ("solid x\nfacet normal 0 0 1\n inner loop\n".into(), pos(3, 2), "expected `outer`, found `inner`"),
        ("solid x\nfacet 0 0 1\n".into(), pos(2, 7), "expected `normal`, found `0`"),
        (
            "solid x\nfacet normal 0 0\nouter loop\n".into(),
            pos(3, 1),
            "expected a normal component (a number), found `outer`",
        ),
        ("solid x\nfacet normal nan nan nan\n".into(), pos(3, 1), "expected `outer`, found end of file"),
        ("hello world\n".into(), pos(1, 1), "expected `solid`, found `hello`"),
        ("solid x\nendsolid x\nfoo\n".into(), pos(3, 1), "expected `solid`, found `foo`"),
        ("solid x\n\n  foo\n".into(), pos(3, 3), "expected `facet` or `endsolid`, found `foo`"),
        ("solid x\n".into(), pos(2, 1), "expected `facet` or `endsolid`, found end of file"),
        (format!("{STL_HEAD}  vert 1 0 0\n"), pos(5, 3), "expected `vertex` or `endloop`, found `vert`"),
    ];
    for (text, at, phrase) in cases {
        let (p, m) = located(parse_stl(text.as_bytes(), "bad.stl"));
        assert_eq!((p, m.contains(phrase)), (*at, true), "{text:?}: {m}");
    }
    // Bytes that are not UTF-8 become replacement characters, one column each.
    let (p, m) = located(parse_stl(b"solid x\n\xe9 facet", "u.stl"));
    assert_eq!(p, pos(2, 1));
    assert!(m.contains("found `\u{fffd}`"), "{m}");
    // A byte-order mark is not part of the text.
    let (p, m) = located(parse_stl("\u{feff}solid x\n  bad".as_bytes(), "u.stl"));
    assert_eq!(p, pos(2, 3));
    assert!(m.contains("found `bad`"), "{m}");
    assert!(parse_obj("\u{feff}v 0 0 0\n", "b.obj").is_ok());
    assert!(parse_off("\u{feff}OFF\n0 0 0\n", "b.off").is_ok());
}

// ---- OFF ----

#[test]
fn off_cube_with_quads_gives_twelve_outward_triangles() {
    let soup = read_mesh_file(&fixture("cube.off")).unwrap();
    assert_eq!((soup.vertices.len(), soup.faces.len()), (8, 6));
    assert_eq!(soup.faces[0].pos, pos(12, 1));
    let (t, c) = solid(&soup, "cube.off");
    assert_eq!(t.tris.len(), 12);
    assert_eq!(t.face_of, vec![0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5]);
    assert!(c.is_clean(), "{c:?}");
    assert!(require_solid(&t, &c, false, &soup, "cube.off").is_ok());
    assert_eq!(signed_volume(&t), 1.0);
}

#[test]
fn off_variants_comments_and_counts_on_the_header_line() {
    let text = "COFF 3 1 3 # counts on the header line\n0 0 0 255 0 0 255\n# a comment line\n\
                1 0 0  0 255 0 255\n0 1 0 0 0 255 255\n3 0 1 2 10 20 30\n";
    let soup = parse_off(text, "c.off").unwrap();
    assert_eq!(soup.vertices[1], DVec3::X);
    assert_eq!(soup.faces, vec![Face { indices: vec![0, 1, 2], pos: pos(6, 1) }]);
    assert!(parse_off("NOFF\n0 0\n", "n.off").unwrap().faces.is_empty());
}

#[test]
fn malformed_off_is_located() {
    let tri = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n";
    let cases: &[(String, SourcePos, &str)] = &[
        ("OF\n".into(), pos(1, 1), "expected the `OFF` header, found `OF`"),
        ("  4OFF\n".into(), pos(1, 3), "not supported"),
        ("# only a comment\n".into(), pos(2, 1), "expected the `OFF` header, found end of file"),
        ("OFF\n".into(), pos(2, 1), "expected the counts"),
        ("OFF\n3\n".into(), pos(2, 1), "found only `3`"),
        ("OFF\n3 x 0\n".into(), pos(2, 3), "expected a face count"),
        ("OFF\n-3 1 0\n".into(), pos(2, 1), "expected a vertex count"),
        ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1\n".into(), pos(5, 4), "expected 3 coordinates for vertex 2, found 2"),
        ("OFF\n3 1 0\n0 0 0\n1 0 0\n".into(), pos(5, 1), "expected vertex 2 of 3, found end of file"),
        ("OFF\n3 1 0\n0 0 0\n1 inf 0\n0 1 0\n".into(), pos(4, 3), "expected a finite coordinate"),
        ("OFF\n3 1 0\n0 0 0\n1 1e-3x 0\n0 1 0\n".into(), pos(4, 3), "expected a number, found `1e-3x`"),
        (tri.into(), pos(6, 1), "expected face 0 of 1, found end of file"),
        (format!("{tri}3 0 1 3\n"), pos(6, 7), "vertex index 3 out of range: the file has 3 vertices"),
        (format!("{tri}3 0 -1 2\n"), pos(6, 5), "expected a vertex index"),
        (format!("{tri}2 0 1\n"), pos(6, 1), "expected a face of at least 3 vertices, found `2`"),
        (format!("{tri}4 0 1 2\n"), pos(6, 8), "expected 4 vertex indices for face 0, found 3"),
        (format!("{tri}   # comment\n  3 0 1 9 # x\n"), pos(7, 9), "vertex index 9 out of range"),
    ];
    for (text, at, phrase) in cases {
        let (p, m) = located(parse_off(text, "bad.off"));
        assert_eq!((p, m.contains(phrase)), (*at, true), "{text:?}: {m}");
    }
}

// ---- OBJ ----

#[test]
fn obj_cube_with_all_index_forms_gives_twelve_outward_triangles() {
    let soup = read_mesh_file(&fixture("cube.obj")).unwrap();
    assert_eq!((soup.vertices.len(), soup.faces.len()), (8, 6));
    let off = read_mesh_file(&fixture("cube.off")).unwrap();
    let indices = |s: &PolygonSoup| s.faces.iter().map(|f| f.indices.clone()).collect::<Vec<_>>();
    assert_eq!(indices(&soup), indices(&off));
    assert_eq!(soup.vertices, off.vertices);
    let (t, c) = solid(&soup, "cube.obj");
    assert_eq!(t.tris.len(), 12);
    assert!(c.is_clean(), "{c:?}");
    assert_eq!(signed_volume(&t), 1.0);
}

#[test]
fn obj_weights_colours_and_forward_references() {
    let text = "f 1 2 3\nv 2 4 6 2\nv 1 0 0 0.5 0.5 0.5\nv 0 1 0 1.0\n";
    let soup = parse_obj(text, "w.obj").unwrap();
    assert_eq!(soup.vertices, vec![DVec3::new(1.0, 2.0, 3.0), DVec3::X, DVec3::Y]);
    assert_eq!(soup.faces[0].pos, pos(1, 1));
}

#[test]
fn malformed_obj_is_located() {
    let tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
    let cases: &[(String, SourcePos, &str)] = &[
        (format!("{tri}f 1 2 0\n"), pos(4, 7), "expected a nonzero vertex index"),
        (format!("{tri}f 1 2 4\n"), pos(4, 7), "vertex index 4 out of range: the file has 3 vertices"),
        (format!("{tri}f 1 -4 2\n"), pos(4, 5), "relative vertex index -4 out of range"),
        (format!("{tri}  f 1 2 # 3\n"), pos(4, 3), "expected a face of at least 3 vertex indices, found 2"),
        (format!("{tri}f 1 a 2\n"), pos(4, 5), "expected a vertex index"),
        (format!("{tri}f 1 2/1/1/1 3\n"), pos(4, 5), "found `2/1/1/1`"),
        (format!("{tri}f 1 /1 3\n"), pos(4, 5), "found `/1`"),
        (format!("{tri}f 1 99999999999999999999 3\n"), pos(4, 5), "expected a vertex index"),
        ("v 0 0\n".into(), pos(1, 6), "expected 3 coordinates after `v`, found 2"),
        ("v 0 0 0 0\n".into(), pos(1, 9), "expected a positive weight `w`, found `0`"),
        ("v 0 0 0 -1\n".into(), pos(1, 9), "expected a positive weight"),
        ("v 1e300 0 0 1e-300\n".into(), pos(1, 13), "keeps the point within"),
        ("o thing\n\nv 1e400 0 0\n".into(), pos(3, 3), "expected a finite coordinate"),
        ("v\u{2003}0 0 ü\n".into(), pos(1, 7), "expected a number, found `ü`"),
        ("v 0 0 0\nv\t1 NaN 0\n".into(), pos(2, 5), "expected a finite coordinate"),
    ];
    for (text, at, phrase) in cases {
        let (p, m) = located(parse_obj(text, "bad.obj"));
        assert_eq!((p, m.contains(phrase)), (*at, true), "{text:?}: {m}");
    }
}

// ---- files ----

#[test]
fn mesh_files_are_chosen_by_extension_in_any_case() {
    let dir = std::env::temp_dir().join(format!("raycsg-mesh-io-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let upper = dir.join("CUBE.OFF");
    std::fs::copy(fixture("cube.off"), &upper).unwrap();
    let read = read_mesh_file(&upper);
    let wrong = dir.join("cube.ply");
    std::fs::write(&wrong, "ply\n").unwrap();
    let unknown = read_mesh_file(&wrong);
    let _ = std::fs::remove_dir_all(&dir);

    assert_eq!(read.unwrap().faces.len(), 6);
    match unknown {
        Err(Error::Usage(m)) => assert!(m.contains("cube.ply") && m.contains(".stl, .off, .obj"), "{m}"),
        other => panic!("expected a usage error, got {other:?}"),
    }
    match read_mesh_file(&fixture("no_such_mesh.stl")) {
        Err(Error::Io { path, .. }) => assert!(path.ends_with("no_such_mesh.stl")),
        other => panic!("expected an I/O error, got {other:?}"),
    }
    // An error's text starts with the file and position.
    let e = parse_obj("f 1 2 3\n", "x.obj").unwrap_err();
    assert_eq!(e.to_string(), "x.obj:1:3: vertex index 1 out of range: the file has 0 vertices");
}

// ---- triangulation ----

/// A polygon given in the plane, placed in 3-D by `world_from_plane` and an offset.
struct Planar {
    flat: Vec<DVec2>,
    world_from_plane: DMat3,
    offset: DVec3,
}

impl Planar {
    fn soup(&self) -> PolygonSoup {
        PolygonSoup {
            vertices: self.flat.iter().map(|p| self.world_from_plane * p.extend(0.0) + self.offset).collect(),
            faces: vec![Face { indices: (0..self.flat.len() as u32).collect(), pos: pos(1, 1) }],
        }
    }

    fn shoelace(&self) -> f64 {
        let n = self.flat.len();
        (0..n).map(|k| self.flat[k].perp_dot(self.flat[(k + 1) % n])).sum::<f64>() / 2.0
    }

    /// Crossing-number test in the plane.
    fn contains(&self, p: DVec2) -> bool {
        let n = self.flat.len();
        let mut inside = false;
        for k in 0..n {
            let (a, b) = (self.flat[k], self.flat[(k + 1) % n]);
            if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x) {
                inside = !inside;
            }
        }
        inside
    }

    /// Triangulates and checks: n − 2 triangles, each wound like the
    /// polygon, centroids inside, areas summing to the polygon's.
    fn assert_triangulates(&self, name: &str) {
        let t = triangulate(&self.soup(), name).unwrap();
        let n = self.flat.len();
        assert_eq!(t.tris.len(), n - 2, "{name}");
        let area = self.shoelace();
        let normal = self.world_from_plane * DVec3::Z * area.signum();
        let scale = self.flat.iter().map(|p| p.length()).fold(0.0, f64::max);
        let mut sum = 0.0;
        for &tri in &t.tris {
            let [a, b, c] = corners(&t, tri).unwrap();
            let cross = (b - a).cross(c - a);
            assert!(cross.dot(normal) > 0.0, "{name}: triangle {tri:?} is wound against the polygon");
            sum += cross.length() / 2.0;
            let centroid = tri.iter().map(|&i| self.flat[i as usize]).sum::<DVec2>() / 3.0;
            assert!(self.contains(centroid), "{name}: triangle {tri:?} lies outside");
        }
        assert!((sum - area.abs()).abs() <= 1e-9 * scale * scale, "{name}: area {sum} != {area}");
    }
}

fn tilted() -> DMat3 {
    DMat3::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 1.1)
}

fn pts(p: &[(f64, f64)]) -> Vec<DVec2> {
    p.iter().map(|&(x, y)| DVec2::new(x, y)).collect()
}

#[test]
fn l_shaped_hexagon() {
    let flat = pts(&[(0.0, 0.0), (2.0, 0.0), (2.0, 1.0), (1.0, 1.0), (1.0, 2.0), (0.0, 2.0)]);
    let flat_xy = Planar { flat: flat.clone(), world_from_plane: DMat3::IDENTITY, offset: DVec3::ZERO };
    flat_xy.assert_triangulates("L in z = 0");
    let l = Planar { flat, world_from_plane: tilted(), offset: DVec3::new(1e3, -2e3, 5e2) };
    l.assert_triangulates("tilted L");
    // Written the other way round, the triangles turn the other way too.
    let reversed = Planar { flat: l.flat.iter().rev().copied().collect(), ..l };
    reversed.assert_triangulates("reversed L");
}

#[test]
fn comb_and_star() {
    // A comb: a spine along y = 0 with three teeth pointing up.
    let comb = pts(&[
        (0.0, 0.0),
        (5.0, 0.0),
        (5.0, 3.0),
        (4.0, 3.0),
        (4.0, 1.0),
        (3.0, 1.0),
        (3.0, 3.0),
        (2.0, 3.0),
        (2.0, 1.0),
        (1.0, 1.0),
        (1.0, 3.0),
        (0.0, 3.0),
    ]);
    Planar { flat: comb, world_from_plane: tilted(), offset: DVec3::ZERO }.assert_triangulates("comb");
    let star: Vec<DVec2> = (0..10)
        .map(|k| {
            let r = if k % 2 == 0 { 2.0 } else { 0.7 };
            DVec2::from_angle(std::f64::consts::TAU * f64::from(k) / 10.0) * r
        })
        .collect();
    Planar { flat: star, world_from_plane: DMat3::from_rotation_x(0.3), offset: DVec3::splat(-7.0) }
        .assert_triangulates("star");
}

#[test]
fn collinear_vertices_on_a_polygon_edge() {
    // A square with extra vertices along two sides: still n − 2 triangles.
    let flat = pts(&[(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (3.0, 0.0), (3.0, 3.0), (0.0, 3.0), (0.0, 1.5)]);
    Planar { flat, world_from_plane: tilted(), offset: DVec3::ZERO }.assert_triangulates("square with stops");
}

#[test]
fn random_star_shaped_polygons() {
    // Star-shaped about the origin (angles increasing, radii random): simple.
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut rand = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for case in 0..200 {
        let n = 4 + (rand() * 30.0) as usize;
        let mut angles: Vec<f64> = (0..n).map(|_| rand() * std::f64::consts::TAU).collect();
        angles.sort_by(f64::total_cmp);
        angles.dedup_by(|a, b| *a - *b < 1e-3);
        // Every gap between neighbours below a half turn keeps each edge in
        // its own wedge around the origin, so the polygon is simple.
        let wrap = std::f64::consts::TAU - (angles[angles.len() - 1] - angles[0]);
        let widest = angles.windows(2).map(|w| w[1] - w[0]).fold(wrap, f64::max);
        if angles.len() < 4 || wrap < 1e-3 || widest > 3.0 {
            continue;
        }
        let flat = angles.iter().map(|&a| DVec2::from_angle(a) * (0.2 + rand() * 3.0)).collect();
        let axis = DVec3::new(rand() - 0.5, rand() - 0.5, rand() + 0.1).normalize();
        let p = Planar {
            flat,
            world_from_plane: DMat3::from_axis_angle(axis, rand() * 3.0),
            offset: DVec3::new(rand(), rand(), rand()) * 100.0,
        };
        p.assert_triangulates(&format!("random polygon {case}"));
    }
}

#[test]
fn bad_polygons_are_located_and_named() {
    let head = "OFF\n4 1 0\n0 0 0\n2 2 0\n2 0 0\n0 1 0\n";
    let crossing = parse_off(&format!("{head}4 0 1 2 3\n"), "x.off").unwrap();
    let (p, m) = located(triangulate(&crossing, "x.off"));
    assert_eq!(p, pos(7, 1));
    assert!(m.starts_with("face 0: intersects itself"), "{m}");

    let line = parse_off("OFF\n4 1 0\n0 0 0\n1 1 1\n2 2 2\n3 3 3\n4 0 1 2 3\n", "l.off").unwrap();
    let (p, m) = located(triangulate(&line, "l.off"));
    assert_eq!(p, pos(7, 1));
    assert!(m.contains("face 0: has zero area"), "{m}");

    // Two different points that the face's plane cannot tell apart.
    let folded = "OFF\n5 1 0\n0 0 0\n1 0 0\n1 1 0\n1 1 1e-300\n0 1 0\n5 0 1 2 3 4\n";
    let (p, m) = located(triangulate(&parse_off(folded, "f.off").unwrap(), "f.off"));
    assert_eq!(p, pos(8, 1));
    assert!(m.contains("vertices 2 and 3 coincide"), "{m}");
}

#[test]
fn repeated_points_are_welded_and_degenerate_faces_dropped() {
    // A tetrahedron written with every face's corners repeated as new vertices
    // (as OpenSCAD's polyhedron or a careless exporter may do), plus a face
    // that collapses to an edge.
    let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let faces = [[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]];
    let mut soup = PolygonSoup::default();
    for (k, f) in faces.iter().enumerate() {
        let base = soup.vertices.len() as u32;
        soup.vertices.extend(f.iter().map(|&i| DVec3::from_array(p[i])));
        soup.faces.push(Face { indices: vec![base, base + 1, base + 2], pos: pos(k as u32 + 1, 1) });
    }
    soup.faces.push(Face { indices: vec![0, 1, 1, 0], pos: pos(9, 1) });
    let (t, c) = solid(&soup, "tet");
    assert_eq!(t.vertices.len(), 4);
    assert_eq!(t.tris.len(), 4);
    assert!(c.is_clean(), "{c:?}");
    assert!((signed_volume(&t) - 1.0 / 6.0).abs() < 1e-15);
}

// ---- topology ----

#[test]
fn open_box_names_its_four_open_edges() {
    // The top face (z = 1) is missing.
    let quads: Vec<[u32; 4]> = CUBE_QUADS.iter().copied().filter(|q| q != &[4, 5, 7, 6]).collect();
    let text = cube_off(&quads);
    let soup = parse_off(&text, "open.off").unwrap();
    let (t, c) = solid(&soup, "open.off");
    let mut edges: Vec<(u32, u32)> = c.open.iter().map(|f| (f.a.min(f.b), f.a.max(f.b))).collect();
    edges.sort_unstable();
    assert_eq!(edges, vec![(4, 5), (4, 6), (5, 7), (6, 7)]);
    assert!(c.misoriented.is_empty() && c.non_manifold.is_empty());
    assert!(c.open.iter().all(|f| f.faces.len() == 1));

    let (p, m) = located(require_solid(&t, &c, true, &soup, "open.off"));
    // The first open edge is first used by face 1 (0 1 5 4), on line 12.
    assert_eq!(c.open[0].faces, vec![1]);
    assert_eq!(p, pos(12, 1));
    assert!(m.contains("found 4 faulty edges"), "{m}");
    for f in &c.open {
        assert!(m.contains(&format!("open edge {}-{} ", f.a, f.b)), "{m}");
    }
    assert!(m.contains("from (1, 0, 1) to (0, 0, 1)") || m.contains("from (0, 0, 1) to (1, 0, 1)"), "{m}");
    assert!(m.contains("face 1 at open.off:12:1"), "{m}");
    assert!(!m.contains("\n  and "), "{m}");
}

#[test]
fn flipped_faces_are_misoriented() {
    // Bottom and top written the wrong way round: their eight edges disagree.
    let mut quads = CUBE_QUADS;
    quads[0].reverse();
    quads[1].reverse();
    let soup = parse_off(&cube_off(&quads), "flip.off").unwrap();
    let (t, c) = solid(&soup, "flip.off");
    assert_eq!(c.misoriented.len(), 8);
    assert!(c.open.is_empty() && c.non_manifold.is_empty());
    assert!(
        c.misoriented.iter().all(|f| f.faces.len() == 2 && (f.faces.contains(&0) || f.faces.contains(&1)))
    );
    let (p, m) = located(require_solid(&t, &c, true, &soup, "flip.off"));
    assert_eq!(p, pos(11, 1));
    assert!(m.contains("found 8 faulty edges") && m.contains("misoriented"), "{m}");
    assert!(!m.contains("\n  and "), "{m}");
}

#[test]
fn many_faults_are_cut_short() {
    // Three separate triangles: nine open edges, eight listed.
    let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 0 0\nv 6 0 0\nv 5 1 0\nv 0 5 0\nv 1 5 0\nv 0 6 0\n\
                f 1 2 3\nf 4 5 6\nf 7 8 9\n";
    let soup = parse_obj(text, "tri.obj").unwrap();
    let (t, c) = solid(&soup, "tri.obj");
    assert_eq!(c.open.len(), 9);
    let (p, m) = located(require_solid(&t, &c, false, &soup, "tri.obj"));
    assert_eq!(p, pos(10, 1));
    assert_eq!(m.matches("\n  open edge ").count(), 8, "{m}");
    assert!(m.contains("and 1 more"), "{m}");
}

#[test]
fn binary_stl_faults_name_faces_by_number() {
    let mut tris = cube_triangles();
    tris.pop();
    let soup = parse_stl(&binary_stl(b"open", &tris), "open.stl").unwrap();
    let (t, c) = solid(&soup, "open.stl");
    assert_eq!(c.open.len(), 3);
    let (p, m) = located(require_solid(&t, &c, false, &soup, "open.stl"));
    assert_eq!(p, SourcePos::default());
    assert!(m.contains("used by face 10") && !m.contains("open.stl:"), "{m}");
}

#[test]
fn two_cubes_sharing_an_edge_are_non_manifold() {
    // [0,1]³ and [1,2]×[1,2]×[0,1] share the edge x = y = 1. Each cube is
    // written with its own copy of the shared corners.
    let mut text = String::from("OFF\n16 12 0\n");
    for shift in [0.0, 1.0] {
        for i in 0..8 {
            let [x, y, z] = cube_corner(i);
            text += &format!("{} {} {z}\n", x + shift, y + shift);
        }
    }
    for base in [0, 8] {
        for q in CUBE_QUADS {
            text += &format!("4 {} {} {} {}\n", q[0] + base, q[1] + base, q[2] + base, q[3] + base);
        }
    }
    let soup = parse_off(&text, "two.off").unwrap();
    let (t, c) = solid(&soup, "two.off");
    assert_eq!(t.vertices.len(), 14);
    assert!(c.open.is_empty() && c.misoriented.is_empty(), "{c:?}");
    assert_eq!(c.non_manifold.len(), 1);
    let f = &c.non_manifold[0];
    let ends = [t.vertices[f.a as usize], t.vertices[f.b as usize]];
    assert!(ends.contains(&DVec3::new(1.0, 1.0, 0.0)) && ends.contains(&DVec3::new(1.0, 1.0, 1.0)));
    assert_eq!(f.faces.len(), 4);

    let (p, m) = located(require_solid(&t, &c, false, &soup, "two.off"));
    assert_eq!(p, soup.faces[f.faces[0] as usize].pos);
    assert!(m.contains("non-manifold") && m.contains("found 1 faulty edge:"), "{m}");
    assert!(require_solid(&t, &c, true, &soup, "two.off").is_ok());
    assert_eq!(signed_volume(&t), 2.0);
}

// ---- robustness ----

/// Runs every stage on `bytes` as each format; only errors may come out.
fn run_all(bytes: &[u8]) {
    let text = String::from_utf8_lossy(bytes);
    for soup in [parse_stl(bytes, "f.stl"), parse_off(&text, "f.off"), parse_obj(&text, "f.obj")]
        .into_iter()
        .flatten()
    {
        if let Ok(t) = triangulate(&soup, "f") {
            let c = check(&t);
            let _ = require_solid(&t, &c, false, &soup, "f");
        }
    }
}

#[test]
fn no_input_panics() {
    let files = ["cube.obj", "cube.off", "cube_ascii.stl", "cube_binary_solid_header.stl"];
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    const BYTES: &[u8] = b" \n-0123456789./#efvsolidOFFnaninf\xff\0";
    let mut runs = 0;
    for name in files {
        let bytes = std::fs::read(fixture(name)).unwrap();
        for cut in 0..=bytes.len() {
            run_all(&bytes[..cut]);
            runs += 1;
        }
        for _ in 0..300 {
            let mut b = bytes.clone();
            for _ in 0..1 + next() % 4 {
                let at = (next() % b.len() as u64) as usize;
                b[at] = BYTES[(next() % BYTES.len() as u64) as usize];
            }
            run_all(&b);
            runs += 1;
        }
    }
    // Huge claimed counts must not allocate or loop.
    run_all(b"OFF\n4294967295 4294967295 0\n0 0 0\n");
    let mut huge = binary_stl(b"huge", &cube_triangles());
    huge[80..84].copy_from_slice(&u32::MAX.to_le_bytes());
    run_all(&huge);
    assert!(runs > 2000);
}

#[test]
fn random_grid_polygons_never_panic_and_cover_their_area_when_accepted() {
    // Vertices on a 4×4 grid: collinear runs, touching edges, crossings and
    // repeated points are all common.
    let mut seed = 0x1234_5678_9abc_def1u64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    let (mut accepted, mut rejected) = (0, 0);
    for case in 0..3000 {
        let n = 4 + (next() % 9) as usize;
        let flat: Vec<DVec2> = (0..n).map(|_| DVec2::new((next() % 4) as f64, (next() % 4) as f64)).collect();
        let p = Planar { flat, world_from_plane: tilted(), offset: DVec3::new(3.0, -1.0, 2.0) };
        let soup = p.soup();
        match triangulate(&soup, "grid") {
            Ok(t) => {
                accepted += 1;
                let normal = tilted() * DVec3::Z;
                let signed: f64 = t
                    .tris
                    .iter()
                    .map(|&tri| {
                        let [a, b, c] = corners(&t, tri).unwrap();
                        (b - a).cross(c - a).dot(normal) / 2.0
                    })
                    .sum();
                // Welding may merge repeated grid points, so compare with the
                // polygon's own signed area, which repeats do not change.
                let area = p.shoelace();
                assert!(
                    (signed.abs() - area.abs()).abs() < 1e-9,
                    "case {case}: {signed} vs {area}: {:?}",
                    p.flat
                );
                assert!(
                    area.abs() < 1e-9 || signed * area > 0.0,
                    "case {case}: orientation {signed} {area} {:?} {:?}",
                    p.flat,
                    t.tris
                );
            }
            Err(Error::At { pos, message, .. }) => {
                rejected += 1;
                assert_eq!(pos, SourcePos::new(1, 1));
                assert!(message.starts_with("face 0: "), "{message}");
            }
            Err(e) => panic!("case {case}: unexpected error {e}"),
        }
    }
    assert!(accepted > 100 && rejected > 100, "{accepted} accepted, {rejected} rejected");
}

#[test]
fn large_polygons_are_fast() {
    // A 20 000-gon circle and a comb with 2 000 teeth.
    let circle: Vec<DVec2> =
        (0..20_000).map(|k| DVec2::from_angle(std::f64::consts::TAU * f64::from(k) / 20_000.0)).collect();
    let mut comb = vec![DVec2::new(0.0, 0.0), DVec2::new(4000.0, 0.0)];
    for k in (0..2000).rev() {
        let x = f64::from(2 * k);
        comb.extend([
            DVec2::new(x + 2.0, 3.0),
            DVec2::new(x + 1.0, 3.0),
            DVec2::new(x + 1.0, 1.0),
            DVec2::new(x, 1.0),
        ]);
    }
    comb.pop();
    comb.push(DVec2::new(0.0, 3.0));
    let start = std::time::Instant::now();
    for (name, flat) in [("circle", circle), ("comb", comb)] {
        Planar { flat, world_from_plane: tilted(), offset: DVec3::ZERO }.assert_triangulates(name);
    }
    assert!(start.elapsed().as_secs_f64() < 20.0, "{:?}", start.elapsed());
}
