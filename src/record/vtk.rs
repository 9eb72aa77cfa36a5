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

/// Write wall shapes (a rigid body's primitives) as the triangles of
/// [`tessellate`](crate::dem::walls::tessellate).
pub fn write_shapes(path: &Path, shapes: &[Shape], time_s: f64) -> std::io::Result<()> {
    let (pts, tris) = crate::dem::walls::tessellate(shapes);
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
