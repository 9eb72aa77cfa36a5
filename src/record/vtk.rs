//! VTK PolyData (`.vtp`, XML, ASCII) snapshots of grains for ParaView:
//! points with `id`, `radius`, `velocity`, `force` (use a Glyph filter
//! with scale array `radius` to see spheres). Written by the twin, no VTK library.

use crate::dem::{Particles, Shape};
use crate::math::Vec3;
use std::io::Write;
use std::path::Path;

/// Write the grains to `path`.
pub fn write_particles(path: &Path, p: &Particles, time_s: f64) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    let n = p.len();
    begin(&mut w, time_s, &p.pos, n, 0)?;
    writeln!(w, "<PointData Scalars=\"radius\" Vectors=\"velocity\">")?;
    writeln!(
        w,
        "<DataArray type=\"UInt32\" Name=\"id\" format=\"ascii\">"
    )?;
    for id in &p.id {
        writeln!(w, "{id}")?;
    }
    writeln!(w, "</DataArray>")?;
    writeln!(
        w,
        "<DataArray type=\"Float64\" Name=\"radius\" format=\"ascii\">"
    )?;
    for r in &p.radius {
        writeln!(w, "{r:?}")?;
    }
    writeln!(w, "</DataArray>")?;
    for (name, v) in [("velocity", &p.vel), ("force", &p.force)] {
        writeln!(w, "<DataArray type=\"Float64\" Name=\"{name}\" NumberOfComponents=\"3\" format=\"ascii\">")?;
        for x in v.iter() {
            writeln!(w, "{:?} {:?} {:?}", x.x, x.y, x.z)?;
        }
        writeln!(w, "</DataArray>")?;
    }
    writeln!(w, "</PointData>")?;
    cells(
        &mut w,
        "Verts",
        (0..n).map(|i| i.to_string()),
        (1..=n).map(|i| i.to_string()),
    )?;
    end(w)
}

/// Write wall shapes (a rigid body's primitives) as triangles: cylinders
/// and disks with 48 segments, spheres 24 x 12, boxes as 12 triangles;
/// planes as a 1 m square about their point; meshes as they are.
pub fn write_shapes(path: &Path, shapes: &[Shape], time_s: f64) -> std::io::Result<()> {
    let mut pts: Vec<Vec3> = Vec::new();
    let mut tris: Vec<[usize; 3]> = Vec::new();
    let seg = 48usize;
    let frame = |n: Vec3| {
        let a = if n.x.abs() < 0.9 {
            Vec3::x()
        } else {
            Vec3::y()
        };
        let u = n.cross(&a).normalize();
        (u, n.cross(&u))
    };
    for s in shapes {
        match *s {
            Shape::Mesh {
                center,
                rotation,
                ref surface,
            } => {
                let b = pts.len();
                pts.extend(surface.0.vertices().map(|v| center + rotation * v));
                tris.extend(
                    surface
                        .0
                        .mesh
                        .indices()
                        .iter()
                        .map(|t| [b + t[0] as usize, b + t[1] as usize, b + t[2] as usize]),
                );
            }
            Shape::Cylinder {
                center,
                axis,
                radius,
                half_length,
                ..
            }
            | Shape::Tube {
                center,
                axis,
                radius,
                half_length,
            } => {
                let (u, v) = frame(axis);
                let b = pts.len();
                for k in 0..seg {
                    let a = k as f64 / seg as f64 * std::f64::consts::TAU;
                    let r = (u * a.cos() + v * a.sin()) * radius;
                    pts.push(center + r - axis * half_length);
                    pts.push(center + r + axis * half_length);
                }
                for k in 0..seg {
                    let (i0, i1) = (b + 2 * k, b + 2 * ((k + 1) % seg));
                    tris.push([i0, i1, i0 + 1]);
                    tris.push([i1, i1 + 1, i0 + 1]);
                }
            }
            Shape::Disk {
                center,
                normal,
                radius,
            } => {
                let (u, v) = frame(normal);
                let b = pts.len();
                pts.push(center);
                for k in 0..seg {
                    let a = k as f64 / seg as f64 * std::f64::consts::TAU;
                    pts.push(center + (u * a.cos() + v * a.sin()) * radius);
                }
                for k in 0..seg {
                    tris.push([b, b + 1 + k, b + 1 + (k + 1) % seg]);
                }
            }
            Shape::Sphere { center, radius, .. } => {
                let (nu, nv) = (24usize, 12usize);
                let b = pts.len();
                for j in 0..=nv {
                    let th = j as f64 / nv as f64 * std::f64::consts::PI;
                    for i in 0..nu {
                        let ph = i as f64 / nu as f64 * std::f64::consts::TAU;
                        pts.push(
                            center
                                + Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos())
                                    * radius,
                        );
                    }
                }
                for j in 0..nv {
                    for i in 0..nu {
                        let a = b + j * nu + i;
                        let c = b + j * nu + (i + 1) % nu;
                        tris.push([a, c, a + nu]);
                        tris.push([c, c + nu, a + nu]);
                    }
                }
            }
            Shape::Box { center, half } => {
                let b = pts.len();
                for k in 0..8 {
                    let sx = if k & 1 == 0 { -1.0 } else { 1.0 };
                    let sy = if k & 2 == 0 { -1.0 } else { 1.0 };
                    let sz = if k & 4 == 0 { -1.0 } else { 1.0 };
                    pts.push(center + Vec3::new(sx * half.x, sy * half.y, sz * half.z));
                }
                for f in [
                    [0, 1, 3, 2],
                    [4, 6, 7, 5],
                    [0, 4, 5, 1],
                    [2, 3, 7, 6],
                    [0, 2, 6, 4],
                    [1, 5, 7, 3],
                ] {
                    tris.push([b + f[0], b + f[1], b + f[2]]);
                    tris.push([b + f[0], b + f[2], b + f[3]]);
                }
            }
            Shape::Plane { point, normal } => {
                let (u, v) = frame(normal);
                let b = pts.len();
                for (x, y) in [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)] {
                    pts.push(point + u * x + v * y);
                }
                tris.push([b, b + 1, b + 2]);
                tris.push([b, b + 2, b + 3]);
            }
        }
    }
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    begin(&mut w, time_s, &pts, 0, tris.len())?;
    cells(
        &mut w,
        "Polys",
        tris.iter().map(|t| format!("{} {} {}", t[0], t[1], t[2])),
        (1..=tris.len()).map(|k| (3 * k).to_string()),
    )?;
    end(w)
}

type Out = std::io::BufWriter<std::fs::File>;

/// The file's head: XML declaration, the time, the piece's counts, the points.
fn begin(
    w: &mut Out,
    time_s: f64,
    pts: &[Vec3],
    verts: usize,
    polys: usize,
) -> std::io::Result<()> {
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(
        w,
        "<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n<PolyData>"
    )?;
    writeln!(w, "<FieldData><DataArray type=\"Float64\" Name=\"TIME\" NumberOfTuples=\"1\" format=\"ascii\">{time_s:?}</DataArray></FieldData>")?;
    writeln!(w, "<Piece NumberOfPoints=\"{}\" NumberOfVerts=\"{verts}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"{polys}\">", pts.len())?;
    writeln!(
        w,
        "<Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">"
    )?;
    for x in pts {
        writeln!(w, "{:?} {:?} {:?}", x.x, x.y, x.z)?;
    }
    writeln!(w, "</DataArray></Points>")
}

/// A cell block (`Verts`, `Polys`): connectivity lines, then offsets.
fn cells(
    w: &mut Out,
    tag: &str,
    connectivity: impl Iterator<Item = String>,
    offsets: impl Iterator<Item = String>,
) -> std::io::Result<()> {
    writeln!(
        w,
        "<{tag}><DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">"
    )?;
    for c in connectivity {
        writeln!(w, "{c}")?;
    }
    writeln!(
        w,
        "</DataArray><DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">"
    )?;
    for o in offsets {
        writeln!(w, "{o}")?;
    }
    writeln!(w, "</DataArray></{tag}>")
}

fn end(mut w: Out) -> std::io::Result<()> {
    writeln!(w, "</Piece>\n</PolyData>\n</VTKFile>")?;
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_are_closed_triangle_lists() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("h.vtp");
        let shapes = [
            Shape::Cylinder {
                center: Vec3::zeros(),
                axis: Vec3::z(),
                radius: 0.15,
                half_length: 0.17,
                inside: false,
            },
            Shape::Disk {
                center: Vec3::zeros(),
                normal: Vec3::z(),
                radius: 0.15,
            },
        ];
        write_shapes(&f, &shapes, 1.0).unwrap();
        let text = std::fs::read_to_string(&f).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap();
        let piece = doc.descendants().find(|n| n.has_tag_name("Piece")).unwrap();
        // 48 segments: the tube has 96 points and 96 triangles, the disk 49 and 48
        assert_eq!(piece.attribute("NumberOfPoints"), Some("145"));
        assert_eq!(piece.attribute("NumberOfPolys"), Some("144"));
    }

    #[test]
    fn writes_well_formed_polydata() {
        let mut p = Particles::default();
        p.push_sphere(Vec3::new(0.1, 0.2, 0.3), 0.01, 2800.0);
        p.push_sphere(Vec3::new(0.4, 0.5, 0.6), 0.02, 2800.0);
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("g.vtp");
        write_particles(&f, &p, 0.5).unwrap();
        let text = std::fs::read_to_string(&f).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap();
        let piece = doc.descendants().find(|n| n.has_tag_name("Piece")).unwrap();
        assert_eq!(piece.attribute("NumberOfPoints"), Some("2"));
        let radius = doc
            .descendants()
            .find(|n| n.attribute("Name") == Some("radius"))
            .unwrap();
        let vals: Vec<f64> = radius
            .text()
            .unwrap()
            .split_whitespace()
            .map(|s| s.parse().unwrap())
            .collect();
        assert_eq!(vals, [0.01, 0.02]);
    }
}
