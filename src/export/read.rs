//! Reading a plan image: [`PlanImage::from_bytes`] and [`PlanImage::read_into`], which check
//! the header, the checksum, then each section and every number, without allocating and
//! without panicking on any input.

use nalgebra::Vector3;

use super::crc::crc32;
use super::error::FormatError;
use super::{
    knot_counts, trajectory_len, PlanImage, PlanLimits, Section, CRC_LEN, DEVICE_LEN,
    FORMAT_VERSION, HEADER_LEN, LIMITS_LEN, MAGIC, SECTIONS, SECTION_VERSION, SHAPE_PARAMS,
};
use crate::device::{Body, Device, Shape, DERIVED};
use crate::sphere::SphereFrame;
use crate::trajectory::{
    Family, Poly, Trajectory, MAX_DEGREE, MAX_DURATION, MIN_DURATION, PSI_PANELS,
};

/// A cursor over bytes that the length checks have sized: every read is in bounds, and one
/// past the end reports truncation rather than panicking.
struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take<const N: usize>(&mut self) -> Result<[u8; N], FormatError> {
        let end = self.at.checked_add(N).filter(|&e| e <= self.bytes.len());
        match end.and_then(|e| self.bytes.get(self.at..e)) {
            Some(s) => {
                let mut out = [0u8; N];
                out.copy_from_slice(s);
                self.at += N;
                Ok(out)
            }
            None => Err(FormatError::Truncated {
                length: self.bytes.len(),
                needed: self.at.saturating_add(N),
            }),
        }
    }

    /// The header of the next section, which must be `expected`: its payload length.
    fn section(&mut self, expected: Section) -> Result<usize, FormatError> {
        let kind = self.u16()?;
        if kind != expected as u16 {
            return Err(FormatError::UnexpectedSection { kind, expected });
        }
        let version = self.u16()?;
        if version != SECTION_VERSION {
            return Err(FormatError::SectionVersion {
                section: expected,
                found: version,
                supported: SECTION_VERSION,
            });
        }
        Ok(self.u32()? as usize)
    }

    fn u16(&mut self) -> Result<u16, FormatError> {
        self.take().map(u16::from_le_bytes)
    }

    fn u32(&mut self) -> Result<u32, FormatError> {
        self.take().map(u32::from_le_bytes)
    }

    fn f64(&mut self) -> Result<f64, FormatError> {
        self.take().map(f64::from_le_bytes)
    }

    /// `out.len()` numbers of the field `what`, each checked by `check`.
    fn numbers(
        &mut self,
        section: Section,
        what: &'static str,
        out: &mut [f64],
        check: Check,
    ) -> Result<(), FormatError> {
        for (index, slot) in out.iter_mut().enumerate() {
            let value = self.f64()?;
            if !(check.ok)(value) {
                return Err(FormatError::InvalidNumber {
                    section,
                    what,
                    index,
                    value,
                    rule: check.rule,
                });
            }
            *slot = value;
        }
        Ok(())
    }

    fn number(
        &mut self,
        section: Section,
        what: &'static str,
        check: Check,
    ) -> Result<f64, FormatError> {
        let mut x = [0.0];
        self.numbers(section, what, &mut x, check)?;
        Ok(x[0])
    }
}

/// The domain of a field's numbers: the test, and the words of a refusal ("… must be {rule}").
#[derive(Clone, Copy)]
struct Check {
    ok: fn(f64) -> bool,
    rule: &'static str,
}

const FINITE: Check = Check {
    ok: f64::is_finite,
    rule: "finite",
};

/// Largest magnitude of a trajectory number (a channel coefficient, a ψ or φ knot) an image
/// may hold. A planner's coefficients in τ's power basis stay far below it; above it, the
/// derivatives the flight takes (up to the third, [`MAX_DEGREE`]³ times the coefficients over
/// T³ with T ≥ [`MIN_DURATION`]) and the kinematics on them could overflow to ∞, and the
/// image would load but fail at its first evaluation.
pub const PATH_NUMBER_BOUND: f64 = 1e12;

const PATH_NUMBER: Check = Check {
    ok: |x| x.abs() <= PATH_NUMBER_BOUND,
    rule: "within ±1e12 (a path's coefficients and knots)",
};
impl PlanImage {
    /// Read an image (see the module documentation for the layout and the checks).
    pub fn from_bytes(bytes: &[u8]) -> Result<PlanImage, FormatError> {
        let mut slot = None;
        PlanImage::read_into(bytes, &mut slot).copied()
    }

    /// [`PlanImage::from_bytes`] into `slot`, in place: a microcontroller's stack then holds
    /// the image once (returned by value, it is copied). `slot` is `None` after an error.
    pub fn read_into<'s>(
        bytes: &[u8],
        slot: &'s mut Option<PlanImage>,
    ) -> Result<&'s PlanImage, FormatError> {
        if let Err(e) = PlanImage::fill(bytes, slot) {
            *slot = None;
            return Err(e);
        }
        // `fill` leaves the slot filled when it succeeds: the error is never returned.
        slot.as_ref().ok_or(FormatError::Truncated {
            length: bytes.len(),
            needed: 0,
        })
    }

    /// The reading of [`PlanImage::read_into`], which may leave `slot` partly filled on an
    /// error.
    fn fill(bytes: &[u8], slot: &mut Option<PlanImage>) -> Result<(), FormatError> {
        let length = bytes.len();
        let minimum = HEADER_LEN + CRC_LEN;
        if length < minimum {
            return Err(FormatError::Truncated {
                length,
                needed: minimum,
            });
        }
        let mut r = Reader { bytes, at: 0 };
        let magic: [u8; 8] = r.take()?;
        if magic != MAGIC {
            return Err(FormatError::BadMagic { found: magic });
        }
        let version = r.u16()?;
        if version != FORMAT_VERSION {
            return Err(FormatError::UnsupportedVersion {
                found: version,
                supported: FORMAT_VERSION,
            });
        }
        let sections = r.u16()?;
        let declared = r.u32()? as usize;
        if declared != length {
            return Err(FormatError::LengthMismatch {
                declared,
                actual: length,
            });
        }
        let body_end = length - CRC_LEN;
        let (body, stored) = bytes.split_at(body_end);
        let stored = u32::from_le_bytes([stored[0], stored[1], stored[2], stored[3]]);
        let computed = crc32(body);
        if stored != computed {
            return Err(FormatError::Checksum { stored, computed });
        }
        if sections != SECTIONS {
            return Err(FormatError::SectionCount {
                found: sections,
                expected: SECTIONS,
            });
        }
        // The sections are read from the bytes before the checksum only, in their order, into
        // the slot: the device first, then the trajectory over a placeholder path, then the
        // limits.
        let mut r = Reader {
            bytes: body,
            at: HEADER_LEN,
        };
        let len = r.section(Section::Device)?;
        expect_len(Section::Device, len, DEVICE_LEN)?;
        let image = empty_image(slot);
        let t = &mut image.trajectory;
        read_device(&mut r, &mut t.device)?;
        t.frame = SphereFrame::of(&t.device);
        let len = r.section(Section::Trajectory)?;
        read_trajectory(&mut r, len, &mut image.trajectory)?;
        let len = r.section(Section::Limits)?;
        expect_len(Section::Limits, len, LIMITS_LEN)?;
        image.limits = read_limits(&mut r)?;
        if r.at != body_end {
            return Err(FormatError::TrailingBytes {
                at: r.at,
                checksum_at: body_end,
            });
        }
        Ok(())
    }
}

/// An image in `slot` to read into: a device, a path and limits that the reader replaces
/// (every number 0). Not inlined, nor is [`read_device`]: the image it is built in before it
/// is moved into the slot is on the stack only while it is built (a microcontroller's stack
/// then holds the image being read once, and this copy briefly).
#[inline(never)]
fn empty_image(slot: &mut Option<PlanImage>) -> &mut PlanImage {
    let none = Body::cuboid(0.0, [0.0; 3], [0.0; 3]);
    slot.insert(PlanImage {
        trajectory: Trajectory {
            device: Device::from_derived([none; 4], &[0.0; DERIVED]),
            family: Family::Angles,
            duration: 1.0,
            channels: [Poly::default(); 3],
            psi_knots: [0.0; PSI_PANELS + 1],
            phi_knots: [0.0; PSI_PANELS + 1],
            frame: SphereFrame {
                e1: Vector3::zeros(),
                e2: Vector3::zeros(),
                axis: Vector3::zeros(),
            },
        },
        limits: PlanLimits {
            theta3: (0.0, 1.0),
            speed: [None; 3],
            euler_margin: 0.0,
            flat_margin: 0.0,
        },
    })
}

impl Trajectory {
    /// The trajectory of a plan image ([`PlanImage::from_bytes`], which also gives the
    /// limits).
    pub fn from_bytes(bytes: &[u8]) -> Result<Trajectory, FormatError> {
        PlanImage::from_bytes(bytes).map(|image| image.trajectory)
    }
}

fn expect_len(section: Section, found: usize, expected: usize) -> Result<(), FormatError> {
    if found == expected {
        Ok(())
    } else {
        Err(FormatError::SectionLength {
            section,
            found,
            expected,
        })
    }
}

/// The trajectory section (`len` payload bytes) into `t`, whose device is set.
fn read_trajectory(r: &mut Reader<'_>, len: usize, t: &mut Trajectory) -> Result<(), FormatError> {
    const S: Section = Section::Trajectory;
    let field = |what, value| FormatError::InvalidField {
        section: S,
        what,
        value,
    };
    let code = r.u32()?;
    t.family = match code {
        0 => Family::Angles,
        1 => Family::FlatOutputs,
        2 => Family::Sphere,
        _ => return Err(field("family", code)),
    };
    let (n, m, p) = (r.u32()?, r.u32()?, r.u32()?);
    if n == 0 || n as usize > MAX_DEGREE + 1 {
        return Err(field("coefficients per channel", n));
    }
    let (want_m, want_p) = knot_counts(t.family);
    if m as usize != want_m {
        return Err(field("psi knots", m));
    }
    if p as usize != want_p {
        return Err(field("phi knots", p));
    }
    let n = n as usize;
    expect_len(S, len, trajectory_len(n, want_m, want_p))?;
    // A planner's duration: beyond its range a plan was not made by flatfall (or was
    // resealed), and the flight's sample count or commands would run away.
    t.duration = r.number(
        S,
        "duration",
        Check {
            ok: |x| (MIN_DURATION..=MAX_DURATION).contains(&x),
            rule: "a planner's duration, 1e-3 s to 1e4 s",
        },
    )?;
    for (what, c) in ["channel 0", "channel 1", "channel 2"]
        .into_iter()
        .zip(t.channels.iter_mut())
    {
        r.numbers(S, what, &mut c.coeffs[..n], PATH_NUMBER)?;
    }
    r.numbers(S, "psi knots", &mut t.psi_knots[..want_m], PATH_NUMBER)?;
    let last = t.psi_knots[want_m - 1];
    t.psi_knots[want_m..].fill(last);
    r.numbers(S, "phi knots", &mut t.phi_knots[..want_p], PATH_NUMBER)?;
    Ok(())
}

/// The device section into `device`.
#[inline(never)]
fn read_device(r: &mut Reader<'_>, device: &mut Device) -> Result<(), FormatError> {
    const S: Section = Section::Device;
    let mut bodies = [Body::cuboid(0.0, [0.0; 3], [0.0; 3]); 4];
    for body in bodies.iter_mut() {
        let code = r.u32()?;
        let reserved = r.u32()?;
        if reserved != 0 {
            return Err(FormatError::InvalidField {
                section: S,
                what: "reserved",
                value: reserved,
            });
        }
        let mass = r.number(S, "mass", FINITE)?;
        let mut com = [0.0; 3];
        r.numbers(S, "com", &mut com, FINITE)?;
        let mut params = [0.0; SHAPE_PARAMS];
        r.numbers(S, "shape parameters", &mut params, FINITE)?;
        let used = match code {
            0 => 3,
            1 => 2,
            2 => 9,
            _ => {
                return Err(FormatError::InvalidField {
                    section: S,
                    what: "shape",
                    value: code,
                })
            }
        };
        if let Some(k) = params[used..].iter().position(|x| *x != 0.0) {
            return Err(FormatError::InvalidNumber {
                section: S,
                what: "shape parameters",
                index: used + k,
                value: params[used + k],
                rule: "0 (unused by the body's shape)",
            });
        }
        let [a, b, c, d, e, f, g, h, i] = params;
        let shape = match code {
            0 => Shape::Cuboid { size: [a, b, c] },
            1 => Shape::Cylinder {
                length: a,
                radius: b,
            },
            _ => Shape::Inertia {
                tensor: [[a, b, c], [d, e, f], [g, h, i]],
            },
        };
        *body = Body { mass, shape, com };
    }
    if let Some((index, body)) = bodies.iter().enumerate().find(|(_, b)| b.mass <= 0.0) {
        return Err(FormatError::InvalidNumber {
            section: S,
            what: "mass",
            index,
            value: body.mass,
            rule: "positive (kg)",
        });
    }
    let mut derived = [0.0; DERIVED];
    r.numbers(S, "derived quantities", &mut derived, FINITE)?;
    // |A n| and the threshold of D divide and bound D: positive, as Device::new makes them.
    for index in [DERIVED - 3, DERIVED - 2] {
        if derived[index] <= 0.0 {
            return Err(FormatError::InvalidNumber {
                section: S,
                what: "derived quantities",
                index,
                value: derived[index],
                rule: "positive (|A n| and the smallest regular |D|)",
            });
        }
    }
    *device = Device::from_derived(bodies, &derived);
    Ok(())
}

fn read_limits(r: &mut Reader<'_>) -> Result<PlanLimits, FormatError> {
    const S: Section = Section::Limits;
    let mut theta3 = [0.0; 2];
    r.numbers(S, "theta3 range", &mut theta3, FINITE)?;
    if theta3[0] >= theta3[1] {
        return Err(FormatError::InvalidNumber {
            section: S,
            what: "theta3 range",
            index: 1,
            value: theta3[1],
            rule: "above the range's minimum (index 0)",
        });
    }
    let mut speed = [0.0; 3];
    let speed_limit = Check {
        ok: |x| x > 0.0,
        rule: "positive (rad/s, +inf for none)",
    };
    r.numbers(S, "speed limits", &mut speed, speed_limit)?;
    let margin = Check {
        ok: |x| x.is_finite() && x >= 0.0,
        rule: "finite and at least 0",
    };
    let euler_margin = r.number(S, "euler margin", margin)?;
    let flat_margin = r.number(S, "flat margin", margin)?;
    Ok(PlanLimits {
        theta3: (theta3[0], theta3[1]),
        speed: speed.map(|s| if s.is_finite() { Some(s) } else { None }),
        euler_margin,
        flat_margin,
    })
}
