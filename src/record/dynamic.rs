//! Decoding CDR messages by the `ros2msg` schema a bag carries, not by a
//! compiled-in layout: a bag from another tool (or another version of a
//! message) is read by what it says it holds, fields are found by name, and a
//! schema that lacks a needed field is reported as such.
//!
//! Schema text: the top-level definition, then each dependency after a line
//! of `=` and `MSG: pkg/Type` (the rosbag2 / mcap-ros2-support convention).
//! Supported: all fixed-size primitives, `string` (and `string<=N`), nested
//! messages, fixed arrays `T[N]`, sequences `T[]` and `T[<=N]`; constants and
//! default values are skipped. CDR (XCDR1) little- or big-endian, with the
//! 4-byte encapsulation header; primitives aligned to their size (at most 8)
//! from the start of the payload.

use std::collections::HashMap;

/// A decoded value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Float(f64),
    Int(i64),
    UInt(u64),
    Bool(bool),
    Str(String),
    Msg(Vec<(String, Value)>),
    Array(Vec<Value>),
}

impl Value {
    /// The field at a dotted path (`header.stamp.sec`).
    pub fn get(&self, path: &str) -> Option<&Value> {
        let mut v = self;
        for k in path.split('.') {
            match v {
                Value::Msg(fields) => v = &fields.iter().find(|(n, _)| n == k)?.1,
                _ => return None,
            }
        }
        Some(v)
    }
    /// Any numeric value as f64.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Value::Float(x) => Some(*x),
            Value::Int(x) => Some(*x as f64),
            Value::UInt(x) => Some(*x as f64),
            _ => None,
        }
    }
    pub fn as_bool(&self) -> Option<bool> {
        match self {
            Value::Bool(b) => Some(*b),
            Value::Int(x) => Some(*x != 0),
            Value::UInt(x) => Some(*x != 0),
            _ => None,
        }
    }
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Prim {
    Bool,
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
    Str,
}

impl Prim {
    fn parse(t: &str) -> Option<Prim> {
        let t = t.split("<=").next().unwrap_or(t);
        Some(match t {
            "bool" => Prim::Bool,
            "int8" => Prim::I8,
            "uint8" | "byte" | "char" => Prim::U8,
            "int16" => Prim::I16,
            "uint16" => Prim::U16,
            "int32" => Prim::I32,
            "uint32" => Prim::U32,
            "int64" => Prim::I64,
            "uint64" => Prim::U64,
            "float32" => Prim::F32,
            "float64" => Prim::F64,
            "string" => Prim::Str,
            _ => return None,
        })
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Ty {
    Prim(Prim),
    Msg(String),
}

#[derive(Debug, Clone, PartialEq)]
enum Arr {
    One,
    Fixed(usize),
    Seq,
}

#[derive(Debug, Clone, PartialEq)]
struct Field {
    name: String,
    ty: Ty,
    arr: Arr,
}

/// A parsed schema: the top-level definition and its dependencies.
#[derive(Debug, Clone)]
pub struct Schema {
    name: String,
    defs: HashMap<String, Vec<Field>>,
}

/// A schema or decoding problem.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DynError {
    #[error("schema {0}: {1}")]
    Schema(String, String),
    #[error("CDR: {0}")]
    Cdr(String),
}

/// `pkg/Type` or `pkg/msg/Type` to `pkg/msg/Type`; a bare `Type` is in `pkg`.
fn full_name(t: &str, pkg: &str) -> String {
    match t.split('/').collect::<Vec<_>>()[..] {
        [ty] => format!("{pkg}/msg/{ty}"),
        [p, ty] => format!("{p}/msg/{ty}"),
        [p, _, ty] => format!("{p}/msg/{ty}"),
        _ => t.to_string(),
    }
}

/// The message types (`pkg/msg/Type`) the fields of one definition refer to,
/// in field order (used to assemble schema texts).
pub(crate) fn message_dependencies(name: &str, text: &str) -> Result<Vec<String>, DynError> {
    Ok(parse_def(name, text)?
        .into_iter()
        .filter_map(|f| match f.ty {
            Ty::Msg(m) => Some(m),
            Ty::Prim(_) => None,
        })
        .collect())
}

fn parse_def(name: &str, text: &str) -> Result<Vec<Field>, DynError> {
    let pkg = name.split('/').next().unwrap_or("").to_string();
    let bad = |m: String| DynError::Schema(name.to_string(), m);
    let mut out = vec![];
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut parts = line.split_whitespace();
        let ty = parts.next().unwrap_or("");
        let fname = parts
            .next()
            .ok_or_else(|| bad(format!("line {}: `{line}` has no field name", i + 1)))?;
        if fname.contains('=') || parts.clone().next().is_some_and(|p| p.starts_with('=')) {
            continue; // a constant
        }
        let (base, arr) = match ty.find('[') {
            Some(k) => {
                let inner = ty[k + 1..].trim_end_matches(']');
                let arr =
                    if inner.is_empty() || inner.starts_with("<=") {
                        Arr::Seq
                    } else {
                        Arr::Fixed(inner.parse().map_err(|_| {
                            bad(format!("line {}: bad array size in `{ty}`", i + 1))
                        })?)
                    };
                (&ty[..k], arr)
            }
            None => (ty, Arr::One),
        };
        let t = match Prim::parse(base) {
            Some(p) => Ty::Prim(p),
            None if base == "wstring" => {
                return Err(bad(format!("line {}: wstring is not supported", i + 1)))
            }
            None => Ty::Msg(full_name(base, &pkg)),
        };
        out.push(Field {
            name: fname.to_string(),
            ty: t,
            arr,
        });
    }
    Ok(out)
}

impl Schema {
    /// Parse the ros2msg text of message type `name` (`pkg/msg/Type`).
    pub fn parse(name: &str, text: &str) -> Result<Schema, DynError> {
        let name = full_name(name, "");
        let sep = format!("\n{}\n", "=".repeat(80));
        let text = format!("\n{text}");
        let mut sections = text.split(&sep);
        let mut defs = HashMap::new();
        defs.insert(
            name.clone(),
            parse_def(&name, sections.next().unwrap_or(""))?,
        );
        for sec in sections {
            let sec = sec.trim_start_matches('\n');
            let (head, body) = sec.split_once('\n').unwrap_or((sec, ""));
            let dep = head
                .strip_prefix("MSG:")
                .ok_or_else(|| {
                    DynError::Schema(name.clone(), format!("section `{head}` has no `MSG:` line"))
                })?
                .trim();
            let dep = full_name(dep, "");
            let fields = parse_def(&dep, body)?;
            defs.insert(dep, fields);
        }
        // every nested type must be defined
        for fields in defs.values() {
            for f in fields {
                if let Ty::Msg(t) = &f.ty {
                    if !defs.contains_key(t) {
                        return Err(DynError::Schema(
                            name.clone(),
                            format!(
                                "field `{}` has type {t}, which the schema does not define",
                                f.name
                            ),
                        ));
                    }
                }
            }
        }
        Ok(Schema { name, defs })
    }

    /// Decode one CDR message (with its encapsulation header).
    pub fn decode(&self, data: &[u8]) -> Result<Value, DynError> {
        if data.len() < 4 {
            return Err(DynError::Cdr(
                "shorter than the 4-byte encapsulation header".into(),
            ));
        }
        let le = match [data[0], data[1]] {
            [0, 1] => true,
            [0, 0] => false,
            e => {
                return Err(DynError::Cdr(format!(
                    "encapsulation {e:02x?} is not plain CDR"
                )))
            }
        };
        let mut c = Cursor {
            b: &data[4..],
            pos: 0,
            le,
        };
        self.msg(&self.name, &mut c, 0)
    }

    fn msg(&self, ty: &str, c: &mut Cursor, depth: usize) -> Result<Value, DynError> {
        if depth > 32 {
            return Err(DynError::Cdr("messages nested too deep".into()));
        }
        let fields = &self.defs[ty];
        let mut out = Vec::with_capacity(fields.len());
        for f in fields {
            let one = |c: &mut Cursor| -> Result<Value, DynError> {
                match &f.ty {
                    Ty::Prim(p) => c.prim(*p),
                    Ty::Msg(t) => self.msg(t, c, depth + 1),
                }
            };
            let v = match f.arr {
                Arr::One => one(c)?,
                Arr::Fixed(n) => Value::Array((0..n).map(|_| one(c)).collect::<Result<_, _>>()?),
                Arr::Seq => {
                    let n = c.u32()? as usize;
                    if n > c.b.len() {
                        return Err(DynError::Cdr(format!(
                            "sequence `{}` of {n} elements overruns the message",
                            f.name
                        )));
                    }
                    Value::Array((0..n).map(|_| one(c)).collect::<Result<_, _>>()?)
                }
            };
            out.push((f.name.clone(), v));
        }
        Ok(Value::Msg(out))
    }
}

struct Cursor<'a> {
    b: &'a [u8],
    pos: usize,
    le: bool,
}

impl Cursor<'_> {
    fn take(&mut self, n: usize, align: usize) -> Result<&[u8], DynError> {
        let p = self.pos.div_ceil(align) * align;
        if p + n > self.b.len() {
            return Err(DynError::Cdr(format!(
                "message ends at byte {} but a field needs {n} bytes at {p}",
                self.b.len()
            )));
        }
        self.pos = p + n;
        Ok(&self.b[p..p + n])
    }
    fn u32(&mut self) -> Result<u32, DynError> {
        let s: [u8; 4] = self.take(4, 4)?.try_into().expect("4 bytes");
        Ok(if self.le {
            u32::from_le_bytes(s)
        } else {
            u32::from_be_bytes(s)
        })
    }
    fn prim(&mut self, p: Prim) -> Result<Value, DynError> {
        macro_rules! num {
            ($t:ty, $n:expr, $wrap:expr) => {{
                let le = self.le;
                let s: [u8; $n] = self.take($n, $n)?.try_into().expect("size");
                let v = if le {
                    <$t>::from_le_bytes(s)
                } else {
                    <$t>::from_be_bytes(s)
                };
                $wrap(v)
            }};
        }
        Ok(match p {
            Prim::Bool => Value::Bool(self.take(1, 1)?[0] != 0),
            Prim::I8 => num!(i8, 1, |v| Value::Int(v as i64)),
            Prim::U8 => num!(u8, 1, |v| Value::UInt(v as u64)),
            Prim::I16 => num!(i16, 2, |v| Value::Int(v as i64)),
            Prim::U16 => num!(u16, 2, |v| Value::UInt(v as u64)),
            Prim::I32 => num!(i32, 4, |v| Value::Int(v as i64)),
            Prim::U32 => num!(u32, 4, |v| Value::UInt(v as u64)),
            Prim::I64 => num!(i64, 8, Value::Int),
            Prim::U64 => num!(u64, 8, Value::UInt),
            Prim::F32 => num!(f32, 4, |v| Value::Float(v as f64)),
            Prim::F64 => num!(f64, 8, Value::Float),
            Prim::Str => {
                let n = self.u32()? as usize;
                let s = self.take(n, 1)?;
                let s = s.strip_suffix(&[0]).unwrap_or(s);
                Value::Str(String::from_utf8_lossy(s).into_owned())
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::msgs::{self, *};

    /// The twin's own messages decode by their schema to the same values.
    #[test]
    fn decodes_the_twins_messages_by_schema() {
        let o = Odometry {
            header: Header::new(1_500_000_000, "surface"),
            child_frame_id: "bus".into(),
            pose: PoseWithCovariance {
                pose: Pose {
                    position: Vector3::z(2.5),
                    orientation: Quaternion::default(),
                },
                covariance: [0.5; 36],
            },
            twist: TwistWithCovariance {
                twist: Twist {
                    linear: Vector3::z(-0.1),
                    angular: Vector3::default(),
                },
                covariance: [0.0; 36],
            },
        };
        let s = Schema::parse(Odometry::TYPE, &msgs::schema_text(Odometry::TYPE).unwrap()).unwrap();
        let v = s.decode(&to_cdr(&o).unwrap()).unwrap();
        assert_eq!(v.get("header.stamp.sec").unwrap().as_f64(), Some(1.0));
        assert_eq!(v.get("header.stamp.nanosec").unwrap().as_f64(), Some(5e8));
        assert_eq!(v.get("header.frame_id").unwrap().as_str(), Some("surface"));
        assert_eq!(v.get("pose.pose.position.z").unwrap().as_f64(), Some(2.5));
        assert_eq!(v.get("twist.twist.linear.z").unwrap().as_f64(), Some(-0.1));
        let a = ArmState {
            header: Header::new(7, "h"),
            compression_m: 0.25,
            spring_force_n: 67.0,
            engaged: true,
        };
        let s = Schema::parse(ArmState::TYPE, &msgs::schema_text(ArmState::TYPE).unwrap()).unwrap();
        let v = s.decode(&to_cdr(&a).unwrap()).unwrap();
        assert_eq!(v.get("compression_m").unwrap().as_f64(), Some(0.25));
        assert_eq!(v.get("engaged").unwrap().as_bool(), Some(true));
        // a truncated message is an error, not a panic
        let b = to_cdr(&a).unwrap();
        assert!(s.decode(&b[..b.len() - 3]).is_err());
    }

    /// Another layout of the same name: fields found by name, float32 read as such.
    #[test]
    fn a_different_layout_is_read_by_its_own_schema() {
        let text = "float32 spring_force_n\nstd_msgs/Header header\nuint8 MODE=3\nfloat32 compression_m\n\
================================================================================\nMSG: std_msgs/Header\n\
builtin_interfaces/Time stamp\nstring frame_id\n\
================================================================================\nMSG: builtin_interfaces/Time\n\
int32 sec\nuint32 nanosec\n";
        let s = Schema::parse("acme_msgs/ArmState", text).unwrap();
        let mut b = vec![0u8, 1, 0, 0];
        b.extend(67.5f32.to_le_bytes());
        b.extend(3i32.to_le_bytes());
        b.extend(0u32.to_le_bytes());
        b.extend(1u32.to_le_bytes());
        b.push(0);
        b.extend([0u8; 3]); // align 13 -> 16
        b.extend(0.125f32.to_le_bytes());
        let v = s.decode(&b).unwrap();
        assert_eq!(v.get("compression_m").unwrap().as_f64(), Some(0.125));
        assert_eq!(v.get("spring_force_n").unwrap().as_f64(), Some(67.5));
        assert_eq!(v.get("header.stamp.sec").unwrap().as_f64(), Some(3.0));
        assert!(v.get("engaged").is_none());
        let e = Schema::parse("a/B", "foo_msgs/Missing m\n").unwrap_err();
        assert!(e.to_string().contains("does not define"), "{e}");
    }
}
