//! The lander from URDF: bus, arm, TAGSAM head and the constant-force spring.
//!
//! Owns: the arm's spring and stops ([`arm`], the one implementation both
//! touchdown models use), URDF text to plain [`LanderModel`] data (urdf-rs for kinematics and
//! inertia, roxmltree for the model-level `<gazebo><plugin>` block that
//! carries the spring law and the force-law contact parameters), and the
//! checks urdf-rs does not make (missing links, non-tree graphs, non-positive
//! masses, inertia not positive-definite, joints without limits, missing
//! spring parameters). Every error names the element.
//! `<mesh>` collision elements (STL or OBJ, through stl_io and tobj) are
//! read as triangle meshes: from the embedded table of the shipped meshes
//! (`urdf/meshes/`, so the embedded lander and a bag's URDF need no files),
//! else relative to the URDF's folder; a missing, unreadable or degenerate
//! mesh is an error naming the file, the link and the element.
//! May use: `math`, `dem` (walls from the collision elements). No file I/O beyond
//! [`LanderModel::from_file`] and the meshes it names.

pub mod arm;

use crate::math::{Mat3, Pose, Quat, Real, Vec3};
use arm::SpringParams;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Name of the plugin element that carries the spring law.
pub const SPRING_PLUGIN: &str = "tag_constant_force_spring";

/// The embedded default lander (`urdf/osiris_rex.urdf`): the study's open
/// head of six surfaces.
pub const OSIRIS_REX_URDF: &str = include_str!("../../urdf/osiris_rex.urdf");

/// The head as the twin had it before: one closed cylinder
/// (`urdf/osiris_rex_closed.urdf`).
pub const OSIRIS_REX_CLOSED_URDF: &str = include_str!("../../urdf/osiris_rex_closed.urdf");

/// The shipped meshes, by the path a URDF names them with.
pub const EMBEDDED_MESHES: &[(&str, &[u8])] = &[
    (
        "meshes/outer_wall.obj",
        include_bytes!("../../urdf/meshes/outer_wall.obj"),
    ),
    (
        "meshes/inner_wall.obj",
        include_bytes!("../../urdf/meshes/inner_wall.obj"),
    ),
    (
        "meshes/deflector_cone.obj",
        include_bytes!("../../urdf/meshes/deflector_cone.obj"),
    ),
    (
        "meshes/roof.obj",
        include_bytes!("../../urdf/meshes/roof.obj"),
    ),
    (
        "meshes/inner_roof.obj",
        include_bytes!("../../urdf/meshes/inner_roof.obj"),
    ),
    (
        "meshes/cone_tip.obj",
        include_bytes!("../../urdf/meshes/cone_tip.obj"),
    ),
];

/// A URDF problem, naming the file and the element.
#[derive(Debug, thiserror::Error)]
pub enum LanderError {
    #[error("{file}: cannot read: {err}")]
    Io { file: String, err: std::io::Error },
    #[error("{file}: not valid URDF: {msg}")]
    Parse { file: String, msg: String },
    #[error("{file}: {element}: {msg}")]
    Invalid {
        file: String,
        element: String,
        msg: String,
    },
}

/// The lander as the models need it, SI units, z up.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LanderModel {
    /// robot name from the URDF
    pub name: String,
    /// mass of everything rigidly attached to the bus (bus and arm), kg
    pub bus_mass: Real,
    /// inertia of the bus about its centre of mass, kg m^2 (row-major)
    pub bus_inertia: [[Real; 3]; 3],
    /// mass of the head and what hangs below the spring joint, kg
    pub head_mass: Real,
    /// inertia of the head about its centre of mass, kg m^2 (row-major)
    pub head_inertia: [[Real; 3]; 3],
    /// name of the head link
    pub head_link: String,
    /// radius of the head's widest collision primitive, m
    pub head_radius: Real,
    /// height of the bus centre of mass above the head's lowest point at zero compression, m
    pub bus_com_above_head_bottom: Real,
    /// the arm spring
    #[serde(skip)]
    pub spring: SpringParams,
    /// name of the prismatic spring joint
    pub spring_joint: String,
    /// effective contact area of the force laws, m^2
    pub contact_area: Real,
    /// effective head volume, m^3
    pub head_volume: Real,
    /// head centre of mass minus bus centre of mass at zero compression, m (bus frame)
    pub head_com_from_bus: [Real; 3],
    /// the head's collision primitives, placed about the head's centre of mass
    pub head_primitives: Vec<Primitive>,
}

/// A collision primitive of the head, about the head's centre of mass at
/// zero compression, axes of the bus frame.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Primitive {
    /// the `<collision name>` (or `#k`)
    pub name: String,
    pub shape: PrimitiveShape,
    /// centre, m
    pub center: [Real; 3],
    /// the primitive's local z axis (a cylinder's axis), unit
    pub axis: [Real; 3],
}

/// URDF collision geometry the DEM can collide grains with.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PrimitiveShape {
    /// a triangle mesh (URDF `<mesh>`, scale applied); its vertices are
    /// about the head's centre of mass, axes of the bus frame (not about
    /// the primitive's `center`)
    Mesh {
        file: String,
        #[serde(skip)]
        vertices: Vec<[Real; 3]>,
        #[serde(skip)]
        triangles: Vec<[u32; 3]>,
    },
    Cylinder {
        radius: Real,
        length: Real,
    },
    Sphere {
        radius: Real,
    },
    /// full edge lengths (stays axis-aligned in the DEM)
    Box {
        size: [Real; 3],
    },
}

impl LanderModel {
    /// Total mass, kg.
    pub fn total_mass(&self) -> Real {
        self.bus_mass + self.head_mass
    }

    /// Effective impactor density before the spring engages (whole spacecraft
    /// over head volume), kg/m^3.
    pub fn locked_density(&self) -> Real {
        self.total_mass() / self.head_volume
    }

    /// Effective impactor density once the spring engages (head alone), kg/m^3.
    pub fn head_density(&self) -> Real {
        self.head_mass / self.head_volume
    }

    /// Load from a file.
    pub fn from_file(path: &Path) -> Result<Self, LanderError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|err| LanderError::Io {
            file: file.clone(),
            err,
        })?;
        Self::from_urdf_in(&text, &file, path.parent())
    }

    /// Parse and validate URDF text; `file` names it in errors. Meshes come
    /// from the embedded table only.
    pub fn from_urdf(text: &str, file: &str) -> Result<Self, LanderError> {
        Self::from_urdf_in(text, file, None)
    }

    /// Parse and validate URDF text; meshes not in the embedded table are
    /// read relative to `dir`.
    pub fn from_urdf_in(text: &str, file: &str, dir: Option<&Path>) -> Result<Self, LanderError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| LanderError::Parse {
            file: file.into(),
            msg: e.to_string(),
        })?;
        let inv = |element: String, msg: String| invalid(file, element, msg);
        validate_graph(&robot).map_err(|(el, msg)| inv(el, msg))?;
        for l in &robot.links {
            check_inertial(l).map_err(|m| inv(format!("link `{}` <inertial>", l.name), m))?;
        }
        let plugin = read_plugin(text).map_err(|(el, msg)| inv(el, msg))?;
        let joint = spring_joint(&robot, &plugin, file)?;
        let jel = format!("joint `{}`", joint.name);
        let hi = joint.limit.upper;
        let axis = Vec3::from(joint.axis.xyz.0);
        let (spring, contact_area, head_volume) = spring_params(&plugin, hi, file)?;

        // Kinematics at zero compression: world pose of every link frame.
        let poses = link_poses(&robot);
        let head_links = subtree(&robot, &joint.child.link);
        let root = root_link(&robot);
        let mass_of = |names: &BTreeSet<String>| -> Real {
            robot
                .links
                .iter()
                .filter(|l| names.contains(&l.name))
                .map(|l| l.inertial.mass.value)
                .sum()
        };
        let all: BTreeSet<String> = robot.links.iter().map(|l| l.name.clone()).collect();
        let bus_links: BTreeSet<String> = all.difference(&head_links).cloned().collect();
        let bus_mass = mass_of(&bus_links);
        let head_mass = mass_of(&head_links);
        if head_mass <= 0.0 {
            return Err(inv(
                format!("link `{}`", joint.child.link),
                "the head has no mass".into(),
            ));
        }
        let root_link = robot
            .links
            .iter()
            .find(|l| l.name == root)
            .expect("root exists");
        let bus_com =
            poses[&root] * nalgebra::Point3::from(Vec3::from(root_link.inertial.origin.xyz.0));
        // spring axis in the world must be vertical: compression moves the head up
        let world_axis = poses[&joint.parent.link].rotation * (joint.origin_rotation() * axis);
        if (world_axis.normalize() - Vec3::z()).norm() > 1e-6 {
            return Err(inv(
                jel,
                format!("the spring axis must point up (+z) in the bus frame (got {world_axis:?})"),
            ));
        }
        let head = robot
            .links
            .iter()
            .find(|l| l.name == joint.child.link)
            .expect("validated");
        let (bottom, radius, prims) = head_geometry(&robot, &head_links, &poses, dir, file)?;
        if !bottom.is_finite() {
            return Err(inv(
                format!("link `{}`", head.name),
                "the head needs <collision> geometry".into(),
            ));
        }
        let bus_inertia = inertia_of(root_link);
        let head_com =
            poses[&head.name] * nalgebra::Point3::from(Vec3::from(head.inertial.origin.xyz.0));
        let head_primitives = about_com(prims, head_com.coords);
        Ok(LanderModel {
            name: robot.name.clone(),
            bus_mass,
            bus_inertia,
            head_mass,
            head_inertia: inertia_of(head),
            head_link: head.name.clone(),
            head_radius: radius,
            bus_com_above_head_bottom: bus_com.z - bottom,
            spring,
            spring_joint: joint.name.clone(),
            contact_area,
            head_volume,
            head_com_from_bus: (head_com - bus_com).into(),
            head_primitives,
        })
    }
}

/// A [`LanderError::Invalid`] of `file`, naming `element`.
fn invalid(file: &str, element: String, msg: String) -> LanderError {
    LanderError::Invalid {
        file: file.into(),
        element,
        msg,
    }
}

/// The spring joint the plugin names, checked: it exists, is prismatic, and
/// its stroke runs from lower="0" to a finite upper limit, m.
fn spring_joint<'r>(
    robot: &'r urdf_rs::Robot,
    plugin: &BTreeMap<String, String>,
    file: &str,
) -> Result<&'r urdf_rs::Joint, LanderError> {
    let inv = |element: String, msg: String| invalid(file, element, msg);
    let joint_name = plugin.get("joint").cloned().ok_or_else(|| {
        inv(
            format!("<plugin name=\"{SPRING_PLUGIN}\">"),
            "missing <joint> (the prismatic spring joint)".into(),
        )
    })?;
    let joint = robot
        .joints
        .iter()
        .find(|j| j.name == joint_name)
        .ok_or_else(|| {
            inv(
                format!("<plugin name=\"{SPRING_PLUGIN}\"> <joint>"),
                format!("no joint named `{joint_name}`"),
            )
        })?;
    let jel = format!("joint `{}`", joint.name);
    if joint.joint_type != urdf_rs::JointType::Prismatic {
        return Err(inv(jel, "the spring joint must be prismatic".into()));
    }
    let (lo, hi) = (joint.limit.lower, joint.limit.upper);
    if !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return Err(inv(
            jel,
            format!(
                "prismatic joint needs <limit lower upper> with lower < upper (got {lo} .. {hi})"
            ),
        ));
    }
    if lo != 0.0 {
        return Err(inv(
            jel,
            format!("the spring stroke must start at lower=\"0\" (got {lo})"),
        ));
    }
    Ok(joint)
}

/// The spring law and the force-law contact parameters of the plugin block:
/// (spring, contact area m^2, head volume m^3). `hi` is the spring joint's
/// upper limit, the stroke, m.
fn spring_params(
    plugin: &BTreeMap<String, String>,
    hi: Real,
    file: &str,
) -> Result<(SpringParams, Real, Real), LanderError> {
    let inv = |element: String, msg: String| invalid(file, element, msg);
    let num = |key: &str| -> Result<Real, LanderError> {
        let el = format!("<plugin name=\"{SPRING_PLUGIN}\"> <{key}>");
        let s = plugin
            .get(key)
            .ok_or_else(|| inv(el.clone(), "missing".into()))?;
        let v: Real = s
            .trim()
            .parse()
            .map_err(|_| inv(el.clone(), format!("not a number: `{s}`")))?;
        if !(v.is_finite() && v > 0.0) {
            return Err(inv(el, format!("must be a positive number (got {v})")));
        }
        Ok(v)
    };
    match plugin.get("c_unit").map(|s| s.trim()) {
        Some("m") => {}
        other => {
            return Err(inv(
                format!("<plugin name=\"{SPRING_PLUGIN}\"> <c_unit>"),
                format!(
                "must be `m` (the compression law is meaningless without its unit; got {other:?})"
            ),
            ))
        }
    }
    let spring = SpringParams {
        threshold_n: num("threshold_n")?,
        base_n: num("base_n")?,
        gain_n: num("gain_n")?,
        growth: num("growth")?,
        expansion_n: num("expansion_n")?,
        stroke_m: hi,
    };
    if spring.expansion_n >= spring.compression_force(hi) {
        return Err(inv(
            format!("<plugin name=\"{SPRING_PLUGIN}\"> <expansion_n>"),
            format!(
                "expansion force {} N must be below the compression force over the whole stroke (F({hi}) = {:.3} N)",
                spring.expansion_n,
                spring.compression_force(hi)
            ),
        ));
    }
    let contact_area = num("contact_area_m2")?;
    let head_volume = num("head_volume_m3")?;
    Ok((spring, contact_area, head_volume))
}

/// A head collision element at zero compression, in the bus frame: name,
/// shape, centre (m) and axis (the element's z).
type PlacedShape = (String, PrimitiveShape, Vec3, Vec3);

/// The collision elements of the head's links, placed at zero compression
/// (`poses`: the world pose of every link frame), with the lowest z any of
/// them reaches and the largest horizontal radius of one about its own
/// centre, m. Meshes not in the embedded table are read relative to `dir`.
fn head_geometry(
    robot: &urdf_rs::Robot,
    head_links: &BTreeSet<String>,
    poses: &BTreeMap<String, Pose>,
    dir: Option<&Path>,
    file: &str,
) -> Result<(Real, Real, Vec<PlacedShape>), LanderError> {
    let inv = |element: String, msg: String| invalid(file, element, msg);
    let mut bottom = Real::INFINITY;
    let mut radius: Real = 0.0;
    let mut prims = Vec::new();
    for name in head_links {
        let l = robot
            .links
            .iter()
            .find(|l| &l.name == name)
            .expect("validated");
        for (i, c) in l.collision.iter().enumerate() {
            let el = format!(
                "link `{}` <collision> #{} {}",
                l.name,
                i + 1,
                c.name.clone().unwrap_or_default()
            );
            let pose = poses[&l.name] * pose_of(&c.origin);
            let mesh = match &c.geometry {
                urdf_rs::Geometry::Mesh { filename, scale } => Some(
                    read_mesh(filename, scale.map(|s| s.0), dir, &pose)
                        .map_err(|m| inv(el.clone(), m))?,
                ),
                _ => None,
            };
            let (low, r) = match &mesh {
                Some((v, _)) => mesh_extent(v, &pose),
                None => lowest_point(&c.geometry, &pose).map_err(|m| inv(el.clone(), m))?,
            };
            bottom = bottom.min(low);
            radius = radius.max(r);
            let shape = match &c.geometry {
                urdf_rs::Geometry::Cylinder { radius, length }
                | urdf_rs::Geometry::Capsule { radius, length } => PrimitiveShape::Cylinder {
                    radius: *radius,
                    length: *length,
                },
                urdf_rs::Geometry::Sphere { radius } => PrimitiveShape::Sphere { radius: *radius },
                urdf_rs::Geometry::Box { size } => PrimitiveShape::Box { size: size.0 },
                urdf_rs::Geometry::Mesh { filename, .. } => {
                    let (vertices, triangles) = mesh.expect("read above");
                    PrimitiveShape::Mesh {
                        file: filename.clone(),
                        vertices,
                        triangles,
                    }
                }
            };
            prims.push((
                c.name.clone().unwrap_or_else(|| format!("#{}", i + 1)),
                shape,
                pose.translation.vector,
                pose.rotation * Vec3::z(),
            ));
        }
    }
    Ok((bottom, radius, prims))
}

/// The placed shapes as the model's primitives: centres and mesh vertices
/// taken about the head's centre of mass `com` (bus frame, m).
fn about_com(prims: Vec<PlacedShape>, com: Vec3) -> Vec<Primitive> {
    prims
        .into_iter()
        .map(
            |(name, mut shape, c, a): (String, PrimitiveShape, Vec3, Vec3)| {
                if let PrimitiveShape::Mesh { vertices, .. } = &mut shape {
                    for v in vertices.iter_mut() {
                        *v = (Vec3::from(*v) - com).into();
                    }
                }
                Primitive {
                    name,
                    shape,
                    center: (c - com).into(),
                    axis: a.into(),
                }
            },
        )
        .collect()
}

trait OriginRotation {
    fn origin_rotation(&self) -> Quat;
}
impl OriginRotation for urdf_rs::Joint {
    fn origin_rotation(&self) -> Quat {
        let r = self.origin.rpy.0;
        Quat::from_euler_angles(r[0], r[1], r[2])
    }
}

fn pose_of(p: &urdf_rs::Pose) -> Pose {
    let r = p.rpy.0;
    Pose::from_parts(
        Vec3::from(p.xyz.0).into(),
        Quat::from_euler_angles(r[0], r[1], r[2]),
    )
}

fn inertia_of(l: &urdf_rs::Link) -> [[Real; 3]; 3] {
    let i = &l.inertial.inertia;
    [
        [i.ixx, i.ixy, i.ixz],
        [i.ixy, i.iyy, i.iyz],
        [i.ixz, i.iyz, i.izz],
    ]
}

fn check_inertial(l: &urdf_rs::Link) -> Result<(), String> {
    let m = l.inertial.mass.value;
    if !m.is_finite() || m < 0.0 {
        return Err(format!("mass must be > 0 (got {m})"));
    }
    let i = inertia_of(l);
    let mat = Mat3::from_fn(|r, c| i[r][c]);
    if m == 0.0 {
        if mat.iter().any(|v| *v != 0.0) {
            return Err("a massless link cannot have inertia".into());
        }
        return Ok(());
    }
    // Sylvester's criterion: leading principal minors positive.
    let m1 = mat[(0, 0)];
    let m2 = mat.fixed_view::<2, 2>(0, 0).determinant();
    let m3 = mat.determinant();
    if !(m1 > 0.0 && m2 > 0.0 && m3 > 0.0) {
        return Err(format!(
            "inertia must be positive-definite (leading minors {m1}, {m2}, {m3})"
        ));
    }
    Ok(())
}

fn validate_graph(r: &urdf_rs::Robot) -> Result<(), (String, String)> {
    let mut names = BTreeSet::new();
    for l in &r.links {
        if !names.insert(l.name.clone()) {
            return Err((format!("link `{}`", l.name), "defined twice".into()));
        }
    }
    let mut child_of = BTreeMap::new();
    for j in &r.joints {
        let el = format!("joint `{}`", j.name);
        if !names.contains(&j.parent.link) {
            return Err((
                el,
                format!("parent link `{}` does not exist", j.parent.link),
            ));
        }
        if !names.contains(&j.child.link) {
            return Err((el, format!("child link `{}` does not exist", j.child.link)));
        }
        if let Some(prev) = child_of.insert(j.child.link.clone(), j.name.clone()) {
            return Err((
                el,
                format!(
                    "link `{}` is already the child of joint `{prev}` (not a tree)",
                    j.child.link
                ),
            ));
        }
        use urdf_rs::JointType::*;
        if matches!(j.joint_type, Prismatic | Revolute) {
            let (lo, hi) = (j.limit.lower, j.limit.upper);
            if !(lo.is_finite() && hi.is_finite() && hi > lo) {
                return Err((el, format!("{:?} joint needs <limit lower upper> with lower < upper (got {lo} .. {hi})", j.joint_type)));
            }
        }
        let ax = Vec3::from(j.axis.xyz.0);
        if !(ax.norm() > 0.0) {
            return Err((el, "axis must be non-zero".into()));
        }
    }
    let roots: Vec<&String> = names
        .iter()
        .filter(|n| !child_of.contains_key(*n))
        .collect();
    if roots.len() != 1 {
        return Err((
            "<robot>".into(),
            format!("must have exactly one root link (found {:?})", roots),
        ));
    }
    // every link reachable from the root (no cycles)
    let reach = subtree(r, roots[0]);
    if reach.len() != names.len() {
        let lost: Vec<_> = names.difference(&reach).collect();
        return Err((
            "<robot>".into(),
            format!("links not connected to the root: {lost:?}"),
        ));
    }
    Ok(())
}

fn root_link(r: &urdf_rs::Robot) -> String {
    let children: BTreeSet<&String> = r.joints.iter().map(|j| &j.child.link).collect();
    r.links
        .iter()
        .find(|l| !children.contains(&l.name))
        .map(|l| l.name.clone())
        .expect("validated: one root")
}

fn subtree(r: &urdf_rs::Robot, top: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut stack = vec![top.to_string()];
    while let Some(n) = stack.pop() {
        if out.insert(n.clone()) {
            for j in r.joints.iter().filter(|j| j.parent.link == n) {
                stack.push(j.child.link.clone());
            }
        }
    }
    out
}

/// World pose of every link frame with all joints at zero.
fn link_poses(r: &urdf_rs::Robot) -> BTreeMap<String, Pose> {
    let mut poses = BTreeMap::new();
    let root = root_link(r);
    poses.insert(root.clone(), Pose::identity());
    let mut stack = vec![root];
    while let Some(n) = stack.pop() {
        let p = poses[&n];
        for j in r.joints.iter().filter(|j| j.parent.link == n) {
            poses.insert(j.child.link.clone(), p * pose_of(&j.origin));
            stack.push(j.child.link.clone());
        }
    }
    poses
}

/// Lowest z of a primitive at `pose`, and its horizontal radius.
fn lowest_point(g: &urdf_rs::Geometry, pose: &Pose) -> Result<(Real, Real), String> {
    let c = pose.translation.vector;
    let rot = pose.rotation.to_rotation_matrix();
    let m = rot.matrix();
    match g {
        urdf_rs::Geometry::Sphere { radius } => Ok((c.z - radius, *radius)),
        urdf_rs::Geometry::Box { size } => {
            let h = Vec3::from(size.0) * 0.5;
            let dz: Real = (0..3).map(|k| m[(2, k)].abs() * h[k]).sum();
            Ok((c.z - dz, h.x.hypot(h.y)))
        }
        urdf_rs::Geometry::Cylinder { radius, length }
        | urdf_rs::Geometry::Capsule { radius, length } => {
            if *radius <= 0.0 || *length <= 0.0 {
                return Err(format!(
                    "cylinder radius and length must be > 0 (got {radius}, {length})"
                ));
            }
            let az = m[(2, 2)].abs();
            let cap = if matches!(g, urdf_rs::Geometry::Capsule { .. }) {
                *radius
            } else {
                radius * (1.0 - az * az).sqrt()
            };
            Ok((c.z - az * length / 2.0 - cap, *radius))
        }
        urdf_rs::Geometry::Mesh { .. } => unreachable!("meshes are measured from their vertices"),
    }
}

/// A mesh's vertices and its triangles (indices into them).
type MeshData = (Vec<[Real; 3]>, Vec<[u32; 3]>);

/// Read a `<mesh>`: its vertices placed by `pose` (scale applied first,
/// world axes of the zero-compression pose) and its triangles. Errors say
/// what is wrong with the file.
fn read_mesh(
    filename: &str,
    scale: Option<[Real; 3]>,
    dir: Option<&Path>,
    pose: &Pose,
) -> Result<MeshData, String> {
    let rel = filename
        .strip_prefix("package://twin/urdf/")
        .or_else(|| filename.strip_prefix("file://"))
        .unwrap_or(filename);
    let lower = rel.to_ascii_lowercase();
    if !(lower.ends_with(".stl") || lower.ends_with(".obj")) {
        return Err(format!(
            "mesh `{filename}`: unknown format (the twin reads .stl and .obj)"
        ));
    }
    let bytes: Vec<u8> = match EMBEDDED_MESHES.iter().find(|(k, _)| *k == rel) {
        Some((_, b)) => b.to_vec(),
        None => {
            let path = match dir {
                Some(d) => d.join(rel),
                None => PathBuf::from(rel),
            };
            std::fs::read(&path)
                .map_err(|e| format!("mesh `{filename}`: cannot read {}: {e}", path.display()))?
        }
    };
    let (verts, tris): (Vec<[Real; 3]>, Vec<[u32; 3]>) = if lower.ends_with(".stl") {
        let m = stl_io::read_stl(&mut std::io::Cursor::new(&bytes))
            .map_err(|e| format!("mesh `{filename}`: not a readable STL file: {e}"))?;
        (
            m.vertices
                .iter()
                .map(|v| [v[0] as Real, v[1] as Real, v[2] as Real])
                .collect(),
            m.faces
                .iter()
                .map(|f| f.vertices.map(|k| k as u32))
                .collect(),
        )
    } else if lower.ends_with(".obj") {
        let opts = tobj::LoadOptions {
            triangulate: true,
            single_index: true,
            ..Default::default()
        };
        let (models, _) = tobj::load_obj_buf(
            &mut std::io::BufReader::new(std::io::Cursor::new(&bytes)),
            &opts,
            |_| Err(tobj::LoadError::GenericFailure),
        )
        .map_err(|e| format!("mesh `{filename}`: not a readable OBJ file: {e}"))?;
        let mut verts = Vec::new();
        let mut tris = Vec::new();
        for m in &models {
            let base = verts.len() as u32;
            verts.extend(
                m.mesh
                    .positions
                    .chunks_exact(3)
                    .map(|p| [p[0] as Real, p[1] as Real, p[2] as Real]),
            );
            tris.extend(
                m.mesh
                    .indices
                    .chunks_exact(3)
                    .map(|t| [base + t[0], base + t[1], base + t[2]]),
            );
        }
        (verts, tris)
    } else {
        unreachable!("checked above")
    };
    let s = Vec3::from(scale.unwrap_or([1.0; 3]));
    let verts: Vec<[Real; 3]> = verts
        .iter()
        .map(|v| {
            let p = nalgebra::Point3::from(Vec3::from(*v).component_mul(&s));
            (pose * p).coords.into()
        })
        .collect();
    let placed: Vec<Vec3> = verts.iter().map(|v| Vec3::from(*v)).collect();
    crate::dem::walls::MeshSurface::check(&placed, &tris)
        .map_err(|m| format!("mesh `{filename}`: {m}"))?;
    Ok((verts, tris))
}

/// Lowest z of placed mesh vertices, and their largest horizontal distance
/// from the primitive's origin.
fn mesh_extent(v: &[[Real; 3]], pose: &Pose) -> (Real, Real) {
    let c = pose.translation.vector;
    v.iter().fold((Real::INFINITY, 0.0), |(lo, r), p| {
        (lo.min(p[2]), Real::max(r, (p[0] - c.x).hypot(p[1] - c.y)))
    })
}

/// The children of `<gazebo><plugin name="tag_constant_force_spring">` as text.
fn read_plugin(text: &str) -> Result<BTreeMap<String, String>, (String, String)> {
    let doc = roxmltree::Document::parse(text)
        .map_err(|e| ("<robot>".to_string(), format!("XML: {e}")))?;
    let robot = doc.root_element();
    let plugin = robot
        .children()
        .filter(|n| n.has_tag_name("gazebo"))
        .flat_map(|g| g.children())
        .find(|n| n.has_tag_name("plugin") && n.attribute("name") == Some(SPRING_PLUGIN))
        .ok_or_else(|| {
            (
                format!("<gazebo><plugin name=\"{SPRING_PLUGIN}\">"),
                "missing: the spring law and contact parameters must be in a model-level plugin block".to_string(),
            )
        })?;
    Ok(plugin
        .children()
        .filter(|n| n.is_element())
        .map(|n| {
            (
                n.tag_name().name().to_string(),
                n.text().unwrap_or("").to_string(),
            )
        })
        .collect())
}

/// Resolve a URDF path given relative to a scenario file.
pub fn resolve_relative(scenario_dir: &Path, urdf: &str) -> PathBuf {
    let p = Path::new(urdf);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        scenario_dir.join(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str) -> Result<LanderModel, LanderError> {
        LanderModel::from_urdf(text, "test.urdf")
    }

    #[test]
    fn osiris_rex_loads_with_the_study_numbers() {
        let l = load(OSIRIS_REX_URDF).unwrap();
        assert_eq!(l.bus_mass, 1292.0);
        assert_eq!(l.head_mass, 8.0);
        assert!((l.bus_inertia[0][0] - 1292.0 / 6.0).abs() < 1e-3);
        assert_eq!(l.spring, SpringParams::FLIGHT);
        assert_eq!(l.contact_area, 0.13);
        // 1300 kg / 0.0241 m^3 = 53.9 g/cm^3 (the study's 54)
        assert!((l.locked_density() / 1000.0 - 53.94).abs() < 0.01);
        assert!((l.head_radius - 0.15).abs() < 1e-12);
        // bus CoM 0.5 m above the bus bottom, 1 m arm, 0.34 m head
        assert!(
            (l.bus_com_above_head_bottom - 1.84).abs() < 1e-9,
            "{}",
            l.bus_com_above_head_bottom
        );
    }

    #[test]
    fn negative_mass_is_rejected_by_name() {
        let bad = OSIRIS_REX_URDF.replace("<mass value=\"8.0\"/>", "<mass value=\"-8.0\"/>");
        let e = load(&bad).unwrap_err().to_string();
        assert!(
            e.contains("link `tagsam_head`") && e.contains("mass must be > 0"),
            "{e}"
        );
    }

    #[test]
    fn missing_child_and_limits_are_rejected() {
        let bad =
            OSIRIS_REX_URDF.replace("<child link=\"tagsam_head\"/>", "<child link=\"nowhere\"/>");
        let e = load(&bad).unwrap_err().to_string();
        assert!(
            e.contains("joint `tagsam_compression`")
                && e.contains("child link `nowhere` does not exist"),
            "{e}"
        );
        let bad = OSIRIS_REX_URDF.replace(
            "<limit lower=\"0.0\" upper=\"0.30\" effort=\"200.0\" velocity=\"1.0\"/>",
            "",
        );
        let e = load(&bad).unwrap_err().to_string();
        assert!(
            e.contains("joint `tagsam_compression`") && e.contains("limit"),
            "{e}"
        );
    }

    #[test]
    fn plugin_keys_are_required_and_checked() {
        let bad = OSIRIS_REX_URDF.replace("<expansion_n>48.0</expansion_n>", "");
        let e = load(&bad).unwrap_err().to_string();
        assert!(e.contains("<expansion_n>") && e.contains("missing"), "{e}");
        let bad = OSIRIS_REX_URDF.replace("<c_unit>m</c_unit>", "<c_unit>cm</c_unit>");
        assert!(load(&bad).unwrap_err().to_string().contains("<c_unit>"));
        let bad = OSIRIS_REX_URDF.replace("name=\"tag_constant_force_spring\"", "name=\"other\"");
        assert!(load(&bad).unwrap_err().to_string().contains("plugin"));
        let bad = OSIRIS_REX_URDF.replace("ixx=\"0.122067\"", "ixx=\"-1\"");
        assert!(load(&bad)
            .unwrap_err()
            .to_string()
            .contains("positive-definite"));
    }
}
