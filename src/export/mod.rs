//! Plan images: a planned [`Trajectory`], the device it was planned for and the plan's limits
//! in a compact byte format that an embedded controller reads without allocating
//! ([`PlanImage::from_bytes`]). Python writes it (`Plan.export()`, `flatfall export`); the
//! firmware example includes one (`include_bytes!`). `docs/plan_format.md` describes the same
//! layout for readers in other languages.
//!
//! # Layout, version 1
//!
//! Little-endian throughout; `f64` is IEEE 754 binary64. Offsets in bytes.
//!
//! ```text
//! header    0  magic    8 × u8   "FLATPLAN"
//!           8  version  u16      1 (FORMAT_VERSION)
//!          10  sections u16      3
//!          12  length   u32      bytes of the whole image, checksum included
//! section   0  kind     u16      1 device, 2 trajectory, 3 limits: each once, in this order
//!           2  version  u16      1 (the section's own layout version)
//!           4  length   u32      bytes of the payload that follows
//!           8  payload
//! trailer      crc      u32      CRC-32 (ISO-HDLC: reflected 0xEDB88320, init and final
//!                                XOR 0xFFFFFFFF; zlib's crc32) of every byte before it
//! ```
//!
//! Device payload (version 1), 840 bytes: four body records of 112 bytes (base, rotor 1,
//! rotor 2, hinge), each
//!
//! ```text
//!  0  shape    u32       0 cuboid, 1 cylinder, 2 inertia tensor
//!  4  reserved u32       0
//!  8  mass     f64       kg
//! 16  com      3 × f64   centre of mass in F0 at the zero configuration (m)
//! 40  params   9 × f64   cuboid: edges (x0, y0, z0) then six zeros; cylinder: length,
//!                        radius then seven zeros; tensor: the 3 × 3 inertia about the
//!                        body's centre of mass in F0, row-major (kg m²)
//! ```
//!
//! followed by what [`Device::new`] derived from the bodies, 49 × f64: the mass (kg), the
//! centre of mass C* (3, m), A, A⁻¹, B and −B⁻¹ A of eq. (5) (9 each, column-major, kg m²
//! and its inverse), n and A n (3 each), |A n|, the smallest regular |D| and c = n · b3. The
//! reader takes them as written (a microcontroller then needs neither the factorisation nor
//! the validation of `Device::new`; the checksum guards them) after checking that they are
//! finite, the masses and |A n| and the threshold of D positive. The device is one section:
//! its version changes when the model gains parameters.
//!
//! Trajectory payload (version 1), 16 + 8 (1 + 3n + m + p) bytes:
//!
//! ```text
//!  0  family  u32   0 angles (θ, φ, θ3), 1 flat outputs (y1, y2, y3), 2 sphere (χ, α, θ3)
//!  4  n       u32   coefficients per channel, 1..=17 (the higher ones are zero)
//!  8  m       u32   ψ knots: 65 (angles, flat outputs) or 129 (sphere)
//! 12  p       u32   φ knots: 129 (sphere) or 0
//! 16  duration f64  T (s), positive
//!     channels 3n × f64  channel 0, 1, 2, each in τ = t/T, power basis, low order first
//!     psi      m × f64   ψ at τ = k/(m − 1) (rad; unused but present for flat outputs)
//!     phi      p × f64   φ at the same knots, continued along the path (rad)
//! ```
//!
//! Limits payload (version 1), 7 × f64: θ3 minimum and maximum (rad), |speed| limits of
//! rotor 1, rotor 2 and the hinge (rad/s, +∞ = none), the Euler margin and the flat margin.
//!
//! # Reading
//!
//! [`PlanImage::from_bytes`] checks, in this order: the length of the header, the magic, the
//! format version, the declared length against the bytes given, the checksum, then each
//! section (kind, version, length) and every number (finite, in its domain; a path's
//! coefficients and knots within ±[`PATH_NUMBER_BOUND`]). Each failure is a [`FormatError`]
//! naming what broke, the numbers and what they must be; no input makes it panic or allocate
//! (fuzzed in `tests/plan_image.rs`, counted in `tests/no_alloc.rs`). The trajectory read is the written one, field for field:
//! its ψ and φ knots are taken as stored, and the sphere frame is rebuilt from the device as
//! [`Trajectory::new`] builds it.
//!
//! [`Device::new`]: crate::device::Device::new

mod crc;
mod error;
mod read;
mod write;

pub use crc::crc32;
pub use error::FormatError;
pub use read::PATH_NUMBER_BOUND;

use crate::device::DERIVED;
use crate::trajectory::{Family, Trajectory, PSI_PANELS};

/// The first eight bytes of every plan image.
pub const MAGIC: [u8; 8] = *b"FLATPLAN";
/// The version of the layout this build writes and reads.
pub const FORMAT_VERSION: u16 = 1;

const HEADER_LEN: usize = 16;
const SECTION_HEADER_LEN: usize = 8;
const CRC_LEN: usize = 4;
const SECTIONS: u16 = 3;
const SECTION_VERSION: u16 = 1;
const BODY_LEN: usize = 112;
const DEVICE_LEN: usize = 4 * BODY_LEN + 8 * DERIVED;
const LIMITS_LEN: usize = 7 * 8;
const SHAPE_PARAMS: usize = 9;

/// The sections of a plan image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Section {
    Device = 1,
    Trajectory = 2,
    Limits = 3,
}

impl Section {
    /// Name used in error messages.
    pub fn name(self) -> &'static str {
        match self {
            Section::Trajectory => "trajectory",
            Section::Device => "device",
            Section::Limits => "limits",
        }
    }
}

/// Limits of a plan as the controller needs them (the planner's `Limits`, without `std`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanLimits {
    /// θ3 range (rad).
    pub theta3: (f64, f64),
    /// |speed| limits (rad/s) of rotor 1, rotor 2 and the hinge; `None` = unlimited.
    pub speed: [Option<f64>; 3],
    /// Required distance of θ from ±π/2 (rad).
    pub euler_margin: f64,
    /// Required |ḟ13| along the path, as a fraction (see the planner's `Limits`).
    pub flat_margin: f64,
}

#[cfg(feature = "std")]
impl From<crate::planner::Limits> for PlanLimits {
    fn from(l: crate::planner::Limits) -> Self {
        PlanLimits {
            theta3: l.theta3,
            speed: l.speed,
            euler_margin: l.euler_margin,
            flat_margin: l.flat_margin,
        }
    }
}

/// What an embedded controller needs of a plan: the trajectory (with its device) and the
/// limits. Fixed-size, no heap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanImage {
    pub trajectory: Trajectory,
    pub limits: PlanLimits,
}

/// ψ and φ knots stored for a family: (m, p) of the trajectory section.
fn knot_counts(family: Family) -> (usize, usize) {
    match family {
        Family::Sphere => (PSI_PANELS + 1, PSI_PANELS + 1),
        _ => (crate::trajectory::ANGLES_PSI_PANELS + 1, 0),
    }
}
fn trajectory_len(n: usize, m: usize, p: usize) -> usize {
    16 + 8 * (1 + 3 * n + m + p)
}
