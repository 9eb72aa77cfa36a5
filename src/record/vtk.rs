//! VTK PolyData (`.vtp`, XML, ASCII) snapshots of grains for ParaView:
//! points with `id`, `radius`, `velocity`, `force` (use a Glyph filter
//! with scale array `radius` to see spheres). Written by the twin, no VTK library.

use crate::dem::Particles;
use std::io::Write;
use std::path::Path;

/// Write the grains to `path`.
pub fn write_particles(path: &Path, p: &Particles, time_s: f64) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    let n = p.len();
    writeln!(w, "<?xml version=\"1.0\"?>")?;
    writeln!(
        w,
        "<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">"
    )?;
    writeln!(w, "<PolyData>")?;
    writeln!(w, "<FieldData><DataArray type=\"Float64\" Name=\"TIME\" NumberOfTuples=\"1\" format=\"ascii\">{time_s:?}</DataArray></FieldData>")?;
    writeln!(w, "<Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">")?;
    writeln!(
        w,
        "<Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">"
    )?;
    for x in &p.pos {
        writeln!(w, "{:?} {:?} {:?}", x.x, x.y, x.z)?;
    }
    writeln!(w, "</DataArray></Points>")?;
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
    writeln!(
        w,
        "<Verts><DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">"
    )?;
    for i in 0..n {
        writeln!(w, "{i}")?;
    }
    writeln!(
        w,
        "</DataArray><DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">"
    )?;
    for i in 1..=n {
        writeln!(w, "{i}")?;
    }
    writeln!(w, "</DataArray></Verts>")?;
    writeln!(w, "</Piece>\n</PolyData>\n</VTKFile>")?;
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec3;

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
