//! Wall geometry: the analytic contact paths against parry3d's queries for
//! the same shapes, the mesh path (parry's trimesh) against the analytic
//! tube it tessellates, and bad head geometry as input errors.

use twin::dem::walls::{MeshRef, MeshSurface, WallHit};
use twin::dem::Shape;
use twin::lander::{LanderModel, OSIRIS_REX_URDF};
use twin::math::{Real, Vec3};
use twin::rng::Rng;

/// parry's contact of a sphere (p, r) with the shape: overlap, normal from
/// the wall into the grain, contact point on the wall. `solid = false`
/// projects onto the boundary, as a wall is touched. Containers (a bowl, a
/// cylinder with the grains inside) hold their grains inside parry's
/// solid; any other shape with the grain's centre inside it has been
/// penetrated past its surface.
fn parry_hit(s: &Shape, p: Vec3, r: Real) -> WallHit {
    let (iso, shape) = s.to_parry();
    let proj = shape.project_point(&iso, &nalgebra::Point3::from(p), false);
    let w = p - proj.point.coords;
    let dist = w.norm();
    let container = matches!(
        s,
        Shape::Sphere { inside: true, .. }
            | Shape::Cylinder { inside: true, .. }
            | Shape::Bowl { .. }
    );
    let (d, n) = if proj.is_inside && !container {
        (r + dist, -w / dist)
    } else {
        (r - dist, w / dist)
    };
    WallHit {
        d,
        n,
        point: proj.point.coords,
    }
}

fn assert_same(s: &Shape, p: Vec3, r: Real, what: &str) {
    let a = s
        .hit(p, r, Real::INFINITY)
        .unwrap_or_else(|| panic!("{what}: analytic path found no contact at {p:?}"));
    let b = parry_hit(s, p, r);
    let err = (a.d - b.d)
        .abs()
        .max((a.n - b.n).norm())
        .max((a.point - b.point).norm());
    assert!(
        err < 1e-12,
        "{what} at {p:?}: analytic {a:?} vs parry {b:?} (difference {err:e})"
    );
}

/// A random unit vector.
fn dir(rng: &mut Rng) -> Vec3 {
    loop {
        let v = Vec3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        if v.norm() > 0.1 && v.norm() < 1.0 {
            return v.normalize();
        }
    }
}

/// Every analytic shape agrees with parry's query for the same shape on
/// the surface it models, to 1e-12 m (and in the normal), over 2000 random
/// grain positions each, overlapping or within a skin of it, in general
/// orientations.
#[test]
fn analytic_walls_match_parry() {
    let mut rng = Rng::new(7);
    let r = 0.01;
    for _ in 0..2000 {
        let c = Vec3::new(
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
            rng.range(-1.0, 1.0),
        );
        let axis = dir(&mut rng);
        let gap = rng.range(-0.5 * r, 2.0 * r); // grain centre at r - d from the surface
                                                // plane
        let plane = Shape::Plane {
            point: c,
            normal: axis,
        };
        let t = dir(&mut rng);
        let along = t - axis * t.dot(&axis);
        assert_same(&plane, c + along * 0.3 + axis * (r + gap), r, "plane");
        // sphere, impactor (grain outside) and bowl (grain inside)
        let radius = rng.range(0.05, 0.5);
        let u = dir(&mut rng);
        let ball = Shape::Sphere {
            center: c,
            radius,
            inside: false,
        };
        assert_same(&ball, c + u * (radius + r + gap), r, "sphere");
        let bowl = Shape::Sphere {
            center: c,
            radius,
            inside: true,
        };
        assert_same(&bowl, c + u * (radius - r - gap), r, "bowl");
        // the half-sphere bowl: the ball's inside on the half away from its
        // opening, nothing on the opening's side
        let half_bowl = Shape::Bowl {
            center: c,
            axis,
            radius,
        };
        let below = if u.dot(&axis) > 0.0 { -u } else { u };
        assert_same(&half_bowl, c + below * (radius - r - gap), r, "half bowl");
        let above = -below;
        assert!(
            above.dot(&axis) <= 0.0
                || half_bowl
                    .hit(c + above * (radius - r - gap), r, Real::INFINITY)
                    .is_none(),
            "a half bowl touched a grain on its opening's side"
        );
        // cylinder: post (outside) and container (inside), on the lateral surface
        let half = rng.range(0.05, 0.5);
        let radial = {
            let v = dir(&mut rng);
            (v - axis * v.dot(&axis)).normalize()
        };
        let s = rng.range(-0.9, 0.9) * half;
        let post = Shape::Cylinder {
            center: c,
            axis,
            radius,
            half_length: half,
            inside: false,
        };
        assert_same(
            &post,
            c + axis * s + radial * (radius + r + gap),
            r,
            "cylinder outside",
        );
        // inside, nearer the lateral surface than the caps
        let s_in = rng.range(-0.5, 0.5) * (half - radius).max(0.0);
        let container = Shape::Cylinder {
            center: c,
            axis,
            radius,
            half_length: half.max(radius) * 2.0,
            inside: true,
        };
        assert_same(
            &container,
            c + axis * s_in + radial * (radius - r - gap),
            r,
            "cylinder inside",
        );
        // tube: lateral surface from outside, rim circle from below outside the radius
        let tube = Shape::Tube {
            center: c,
            axis,
            radius,
            half_length: half,
        };
        assert_same(
            &tube,
            c + axis * s + radial * (radius + r + gap),
            r,
            "tube outside",
        );
        let rim = c - axis * half + radial * radius;
        let away = (radial * rng.range(0.1, 1.0) - axis * rng.range(0.1, 1.0)).normalize();
        let p = rim + away * (r + gap);
        if (p - c).dot(&axis) < -half && ((p - c) - axis * (p - c).dot(&axis)).norm() > radius {
            assert_same(&tube, p, r, "tube rim");
        }
        // disk: either face and the rim
        let disk = Shape::Disk {
            center: c,
            normal: axis,
            radius,
        };
        let face = radial * rng.range(0.0, 0.9) * radius;
        let side = if rng.uniform() < 0.5 { 1.0 } else { -1.0 };
        assert_same(&disk, c + face + axis * side * (r + gap), r, "disk face");
        let q =
            c + radial * radius + (radial + axis * rng.range(-1.0, 1.0)).normalize() * (r + gap);
        if ((q - c) - axis * (q - c).dot(&axis)).norm() > radius {
            assert_same(&disk, q, r, "disk rim");
        }
        // box (axis-aligned), outside and with the centre inside
        let hb = Vec3::new(
            rng.range(0.05, 0.3),
            rng.range(0.05, 0.3),
            rng.range(0.05, 0.3),
        );
        let bx = Shape::Box {
            center: c,
            half: hb,
        };
        let k = rng.below(3);
        let mut p = c + Vec3::new(
            rng.range(-0.9, 0.9) * hb.x,
            rng.range(-0.9, 0.9) * hb.y,
            rng.range(-0.9, 0.9) * hb.z,
        );
        p[k] = c[k] + side * (hb[k] + r + gap);
        assert_same(&bx, p, r, "box outside");
        let corner = c + hb.component_mul(&Vec3::new(side, 1.0, -1.0));
        assert_same(
            &bx,
            corner
                + dir(&mut rng)
                    .abs()
                    .component_mul(&Vec3::new(side, 1.0, -1.0))
                    * (r + gap),
            r,
            "box corner",
        );
        let mut p = c;
        p[k] = c[k] + side * (hb[k] - 0.2 * r);
        assert_same(&bx, p, r, "box, centre inside");
    }
}

/// An open tube tessellated into 256 facets (as the head's meshes are)
/// gives the analytic tube's contact within the facets' sagitta
/// (R (1 - cos(pi/256)) = 1.1e-5 m at R = 0.15 m), from inside, outside and
/// at the rims, with the normal within a facet's tilt (pi/256 = 0.012 rad)
/// plus the sagitta seen from the grain's centre.
#[test]
fn a_tessellated_tube_through_parry_is_the_analytic_tube() {
    let (radius, half, n) = (0.15, 0.17, 256usize);
    let mut v = Vec::new();
    for (z, _) in [(-half, 0), (half, 1)] {
        for k in 0..n {
            let a = k as Real / n as Real * std::f64::consts::TAU;
            v.push(Vec3::new(radius * a.cos(), radius * a.sin(), z));
        }
    }
    let mut t = Vec::new();
    for k in 0..n as u32 {
        let k1 = (k + 1) % n as u32;
        t.push([k, k1, n as u32 + k]);
        t.push([k1, n as u32 + k1, n as u32 + k]);
    }
    let mesh = Shape::Mesh {
        center: Vec3::new(0.3, -0.2, 1.0),
        rotation: nalgebra::UnitQuaternion::from_euler_angles(0.3, -0.1, 0.5),
        surface: MeshRef(std::sync::Arc::new(MeshSurface::new(v, t).unwrap())),
    };
    let q = nalgebra::UnitQuaternion::from_euler_angles(0.3, -0.1, 0.5);
    let tube = Shape::Tube {
        center: Vec3::new(0.3, -0.2, 1.0),
        axis: q * Vec3::z(),
        radius,
        half_length: half,
    };
    let sagitta = radius * (1.0 - (std::f64::consts::PI / n as Real).cos());
    let mut rng = Rng::new(3);
    let r = 0.01;
    for _ in 0..3000 {
        let a = rng.range(0.0, std::f64::consts::TAU);
        let rho = radius + rng.range(-1.5, 1.5) * r;
        let z = rng.range(-half - 1.2 * r, half + 1.2 * r);
        let local = Vec3::new(rho * a.cos(), rho * a.sin(), z);
        let p = Vec3::new(0.3, -0.2, 1.0) + q * local;
        let (a_hit, m_hit) = (tube.hit(p, r, 0.0), mesh.hit(p, r, 0.0));
        match (a_hit, m_hit) {
            // overlaps up to half a radius (the engine stops far below):
            // the normal turns by a facet's tilt plus the sagitta seen from
            // the grain centre
            (Some(x), Some(y)) if x.d <= 0.5 * r => {
                assert!((x.d - y.d).abs() <= sagitta + 1e-15, "{x:?} {y:?}");
                let tilt = std::f64::consts::PI / n as Real + sagitta / (r - x.d.max(y.d));
                assert!((x.n - y.n).norm() <= tilt, "{x:?} {y:?}");
            }
            (Some(_), Some(_)) => {}
            // a grain that grazes one and not the other is within the sagitta
            (Some(x), None) | (None, Some(x)) => assert!(x.d <= sagitta + 1e-15, "{x:?}"),
            (None, None) => {}
        }
    }
}

fn load(text: &str, dir: Option<&std::path::Path>) -> Result<LanderModel, String> {
    LanderModel::from_urdf_in(text, "test.urdf", dir).map_err(|e| e.to_string())
}

/// A missing, unreadable or degenerate mesh is an error that names the
/// file, the link, the element and the mesh.
#[test]
fn bad_meshes_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let with = |name: &str| OSIRIS_REX_URDF.replace("meshes/cone_tip.obj", name);
    let e = load(&with("meshes/nowhere.obj"), Some(dir.path())).unwrap_err();
    assert!(
        e.contains("test.urdf")
            && e.contains("link `tagsam_head`")
            && e.contains("cone_tip")
            && e.contains("meshes/nowhere.obj")
            && e.contains("cannot read"),
        "{e}"
    );
    std::fs::write(dir.path().join("junk.stl"), b"not an stl file").unwrap();
    let e = load(&with("junk.stl"), Some(dir.path())).unwrap_err();
    assert!(e.contains("junk.stl") && e.contains("STL"), "{e}");
    // three collinear points: no area
    std::fs::write(
        dir.path().join("flat.obj"),
        "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n",
    )
    .unwrap();
    let e = load(&with("flat.obj"), Some(dir.path())).unwrap_err();
    assert!(e.contains("flat.obj") && e.contains("degenerate"), "{e}");
    let e = load(&with("cone_tip.ply"), Some(dir.path())).unwrap_err();
    assert!(e.contains("unknown format"), "{e}");
}

/// The study's head: six surfaces, open below; its volume (the hull of the
/// surfaces) is the 0.30 x 0.34 m housing less the facets' chords.
#[test]
fn the_open_head_is_six_surfaces_enclosing_the_housing() {
    let m = load(OSIRIS_REX_URDF, None).unwrap();
    let names: Vec<&str> = m.head_primitives.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "outer_wall",
            "inner_wall",
            "deflector_cone",
            "roof",
            "inner_roof",
            "cone_tip"
        ]
    );
    let parts = twin::touchdown::head_parts(&m).unwrap();
    assert_eq!(parts.len(), 6);
    assert!(parts.iter().all(|(_, s)| matches!(s, Shape::Mesh { .. })));
    let shapes: Vec<Shape> = parts.into_iter().map(|(_, s)| s).collect();
    let (_, vol) = twin::touchdown::head_hull(&shapes).unwrap();
    let n = 256.0;
    let polygon = 0.5 * n * 0.15 * 0.15 * (std::f64::consts::TAU / n).sin();
    assert!((vol / (polygon * 0.34) - 1.0).abs() < 1e-9, "{vol}");
    // the head's lowest point and radius, as the closed head's
    assert!((m.bus_com_above_head_bottom - 1.84).abs() < 1e-12);
    assert!((m.head_radius - 0.15).abs() < 1e-12);
}

/// A head whose surfaces enclose no volume (one flat disk) cannot count
/// the grains inside it: the hull is refused.
#[test]
fn a_flat_head_has_no_volume() {
    let m = load(OSIRIS_REX_URDF, None).unwrap();
    let parts = twin::touchdown::head_parts(&m).unwrap();
    let roof: Vec<Shape> = parts
        .into_iter()
        .filter(|(k, _)| m.head_primitives[*k].name == "roof")
        .map(|(_, s)| s)
        .collect();
    assert_eq!(roof.len(), 1);
    assert!(twin::touchdown::head_hull(&roof).is_none());
}
