//! Writing a plan image: its length ([`PlanImage::encoded_len`]) and its bytes
//! ([`PlanImage::write_to`], with `std` [`PlanImage::to_bytes`]), in the layout of the module
//! documentation.

use super::crc::crc32;
use super::error::FormatError;
use super::{
    knot_counts, trajectory_len, PlanImage, Section, CRC_LEN, DEVICE_LEN, FORMAT_VERSION,
    HEADER_LEN, LIMITS_LEN, MAGIC, SECTIONS, SECTION_HEADER_LEN, SECTION_VERSION, SHAPE_PARAMS,
};
use crate::device::Shape;
use crate::trajectory::{Family, Trajectory};

fn family_code(family: Family) -> u32 {
    match family {
        Family::Angles => 0,
        Family::FlatOutputs => 1,
        Family::Sphere => 2,
    }
}

/// Coefficients per channel written: up to the highest non-zero one of the three, at least 1.
fn coefficient_count(t: &Trajectory) -> usize {
    t.channels
        .iter()
        .filter_map(|c| c.coeffs.iter().rposition(|x| *x != 0.0))
        .max()
        .map_or(1, |top| top + 1)
}

/// A writer into a buffer already checked to be long enough.
struct Writer<'a> {
    out: &'a mut [u8],
    at: usize,
}

impl Writer<'_> {
    fn put(&mut self, bytes: &[u8]) {
        self.out[self.at..self.at + bytes.len()].copy_from_slice(bytes);
        self.at += bytes.len();
    }

    fn u16(&mut self, x: u16) {
        self.put(&x.to_le_bytes());
    }

    fn u32(&mut self, x: u32) {
        self.put(&x.to_le_bytes());
    }

    fn usize(&mut self, x: usize) {
        // Every count and length of an image is far below 2^32 (an image is a few kB).
        self.u32(x as u32);
    }

    fn f64s(&mut self, xs: &[f64]) {
        for x in xs {
            self.put(&x.to_le_bytes());
        }
    }

    fn section(&mut self, kind: Section, len: usize) {
        self.u16(kind as u16);
        self.u16(SECTION_VERSION);
        self.usize(len);
    }
}

impl PlanImage {
    /// Bytes of this image.
    pub fn encoded_len(&self) -> usize {
        let t = &self.trajectory;
        let (m, p) = knot_counts(t.family);
        HEADER_LEN
            + 3 * SECTION_HEADER_LEN
            + trajectory_len(coefficient_count(t), m, p)
            + DEVICE_LEN
            + LIMITS_LEN
            + CRC_LEN
    }

    /// Write the image into `out` (at least [`PlanImage::encoded_len`] bytes); returns the
    /// bytes written.
    pub fn write_to(&self, out: &mut [u8]) -> Result<usize, FormatError> {
        let len = self.encoded_len();
        let Some(out) = out.get_mut(..len) else {
            return Err(FormatError::BufferTooSmall {
                needed: len,
                available: out.len(),
            });
        };
        let t = &self.trajectory;
        let n = coefficient_count(t);
        let (m, p) = knot_counts(t.family);
        let mut w = Writer { out, at: 0 };
        w.put(&MAGIC);
        w.u16(FORMAT_VERSION);
        w.u16(SECTIONS);
        w.usize(len);
        w.section(Section::Device, DEVICE_LEN);
        for body in t.device.bodies() {
            let mut params = [0.0; SHAPE_PARAMS];
            let shape = match body.shape {
                Shape::Cuboid { size } => {
                    params[..3].copy_from_slice(&size);
                    0
                }
                Shape::Cylinder { length, radius } => {
                    params[..2].copy_from_slice(&[length, radius]);
                    1
                }
                Shape::Inertia { tensor } => {
                    for (row, chunk) in tensor.iter().zip(params.chunks_mut(3)) {
                        chunk.copy_from_slice(row);
                    }
                    2
                }
            };
            w.u32(shape);
            w.u32(0);
            w.f64s(&[body.mass]);
            w.f64s(&body.com);
            w.f64s(&params);
        }
        w.f64s(&t.device.derived());
        w.section(Section::Trajectory, trajectory_len(n, m, p));
        w.u32(family_code(t.family));
        for count in [n, m, p] {
            w.usize(count);
        }
        w.f64s(&[t.duration]);
        for c in &t.channels {
            w.f64s(&c.coeffs[..n]);
        }
        w.f64s(&t.psi_knots[..m]);
        w.f64s(&t.phi_knots[..p]);
        w.section(Section::Limits, LIMITS_LEN);
        let l = &self.limits;
        let speed = l.speed.map(|s| s.unwrap_or(f64::INFINITY));
        w.f64s(&[l.theta3.0, l.theta3.1]);
        w.f64s(&speed);
        w.f64s(&[l.euler_margin, l.flat_margin]);
        let crc = crc32(&w.out[..len - CRC_LEN]);
        w.u32(crc);
        Ok(len)
    }

    /// The image of a plan: its trajectory and limits.
    #[cfg(feature = "std")]
    pub fn of_plan(plan: &crate::planner::Plan) -> Self {
        PlanImage {
            trajectory: plan.trajectory,
            limits: plan.limits.into(),
        }
    }

    /// The image as a byte vector.
    #[cfg(feature = "std")]
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = vec![0u8; self.encoded_len()];
        let written = self.write_to(&mut out);
        debug_assert_eq!(written, Ok(out.len()));
        out
    }
}
