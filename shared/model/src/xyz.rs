//! Two or three coordinates in the root frame, as a scenario writes a direction or an amplitude:
//! `[x, y]` for the planar arm, `[x, y, z]` for a URDF arm. Written back as it was read, so a
//! planar scenario's resolved file keeps its two entries.

use nalgebra::{Vector2, Vector3};

use crate::signals::TaskVector;

/// `[x, y]` or `[x, y, z]`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(try_from = "Vec<f64>", into = "Vec<f64>"))]
pub struct Xyz {
    values: [f64; 3],
    len: usize,
}

impl Xyz {
    /// `[x, y]`.
    pub const fn planar(x: f64, y: f64) -> Xyz {
        Xyz {
            values: [x, y, 0.0],
            len: 2,
        }
    }

    /// `[x, y, z]`.
    pub const fn new(x: f64, y: f64, z: f64) -> Xyz {
        Xyz {
            values: [x, y, z],
            len: 3,
        }
    }

    /// The coordinates as written.
    pub fn as_slice(&self) -> &[f64] {
        &self.values[..self.len]
    }

    /// The first two, for the planar arm's closed form.
    pub fn xy(&self) -> Vector2<f64> {
        Vector2::new(self.values[0], self.values[1])
    }

    /// All three (z = 0 where only two were written).
    pub fn vector(&self) -> Vector3<f64> {
        Vector3::from(self.values)
    }

    /// As a task vector's translation, rotation zero.
    pub fn task(&self) -> TaskVector {
        let [x, y, z] = self.values;
        TaskVector::new(x, y, z, 0.0, 0.0, 0.0)
    }
}

impl TryFrom<Vec<f64>> for Xyz {
    type Error = String;
    fn try_from(v: Vec<f64>) -> Result<Xyz, String> {
        match v[..] {
            [x, y] => Ok(Xyz::planar(x, y)),
            [x, y, z] => Ok(Xyz::new(x, y, z)),
            _ => Err(format!(
                "expected [x, y] or [x, y, z], got {} values",
                v.len()
            )),
        }
    }
}

impl From<Xyz> for Vec<f64> {
    fn from(v: Xyz) -> Vec<f64> {
        v.as_slice().to_vec()
    }
}
