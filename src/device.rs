//! Device model: four bodies, the system centre of mass and the constant matrices A and B of
//! eq. (5) (paper Sec. II-B, docs/theory.md §1).

use nalgebra::{Matrix3, Vector3};

use crate::actuators::ActuatorLimits;
use crate::error::{Error, Result};
use crate::kinematics::SINGULAR_TOLERANCE;
use crate::math::abs;
use crate::validate::{finite, positive};

/// Geometry (or raw inertia) of one body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// Solid box with edge lengths along x0, y0, z0 (m).
    Cuboid { size: [f64; 3] },
    /// Solid cylinder (m). Its axis is the slot's spin axis: x0 for rotor 1, z0 for rotor 2,
    /// y0 for the hinged body 3, and x0 for the base.
    Cylinder { length: f64, radius: f64 },
    /// Inertia tensor about the body's own centre of mass, in F0 (kg m²).
    Inertia { tensor: [[f64; 3]; 3] },
}

/// One rigid body: mass (kg), shape and centre of mass in F0 (m), at the zero configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    pub mass: f64,
    pub shape: Shape,
    pub com: [f64; 3],
}

impl Body {
    /// A solid box.
    pub fn cuboid(mass: f64, size: [f64; 3], com: [f64; 3]) -> Self {
        Body {
            mass,
            shape: Shape::Cuboid { size },
            com,
        }
    }

    /// A solid cylinder whose axis is the spin axis of the slot it is put in.
    pub fn cylinder(mass: f64, length: f64, radius: f64, com: [f64; 3]) -> Self {
        Body {
            mass,
            shape: Shape::Cylinder { length, radius },
            com,
        }
    }

    /// A body given by its inertia tensor about its own centre of mass, in F0.
    pub fn with_inertia(mass: f64, tensor: [[f64; 3]; 3], com: [f64; 3]) -> Self {
        Body {
            mass,
            shape: Shape::Inertia { tensor },
            com,
        }
    }
}

/// The four slots of the twin body and their axes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Slot {
    Base,
    Rotor1,
    Rotor2,
    Hinge,
}

impl Slot {
    /// All slots in body-number order 0..3.
    pub const ALL: [Slot; 4] = [Slot::Base, Slot::Rotor1, Slot::Rotor2, Slot::Hinge];

    /// Name used in error messages.
    pub fn name(self) -> &'static str {
        match self {
            Slot::Base => "base",
            Slot::Rotor1 => "rotor1",
            Slot::Rotor2 => "rotor2",
            Slot::Hinge => "hinge",
        }
    }

    /// Index (0 = x0, 1 = y0, 2 = z0) of the axis of the slot's cylinder; the spin axis for the
    /// spinning bodies (rotor 1 about x0, rotor 2 about z0, body 3 about y0, eq. 2).
    pub fn axis(self) -> usize {
        match self {
            Slot::Base | Slot::Rotor1 => 0,
            Slot::Rotor2 => 2,
            Slot::Hinge => 1,
        }
    }

    fn spins(self) -> bool {
        self != Slot::Base
    }
}

const AXIS_NAMES: [&str; 3] = ["x0", "y0", "z0"];

/// K = A⁻¹B finite and invertible relative to its columns' sizes.
fn check_kinematics(k: &Matrix3<f64>) -> Result<()> {
    if let Some(&x) = k.iter().find(|x| !x.is_finite()) {
        return Err(Error::InvalidParameter {
            what: "K = A^-1 B",
            value: x,
            reason: "every entry must be finite",
        });
    }
    // Ratios of the actuators' inertias to the device's: beyond these, its inverse or the
    // speeds it gives are not representable.
    let largest = k.amax();
    if !(K_RANGE.0..=K_RANGE.1).contains(&largest) {
        return Err(Error::InvalidParameter {
            what: "the largest |entry| of K = A^-1 B",
            value: largest,
            reason: "must be within 1e-100 to 1e100: K's entries are ratios of the actuators' \
                     inertias to the device's (the paper laptop's largest is 0.01)",
        });
    }
    let det = relative_determinant(k);
    if det.is_nan() || abs(det) <= 1e-9 {
        return Err(singular_kinematics(det));
    }
    Ok(())
}

/// Each actuator's momentum per unit speed, B's column, has a positive component along the
/// actuator's own axis (rotor 1 x, rotor 2 z, the hinge y): that component is the axial
/// inertia of eq. (5), J > 0. A K that flips it describes no device of these bodies; it is
/// what a speed or rate measured with the wrong sign identifies.
fn check_axial_momenta(b: &Matrix3<f64>) -> Result<()> {
    const AXES: [(usize, usize, &str); 3] = [
        (0, 0, "rotor 1's axial inertia B[x, 1] of B = A K"),
        (2, 1, "rotor 2's axial inertia B[z, 2] of B = A K"),
        (1, 2, "the hinge's axial inertia B[y, 3] of B = A K"),
    ];
    for (row, column, what) in AXES {
        let j = b[(row, column)];
        if j.is_nan() || j <= 0.0 {
            return Err(Error::InvalidParameter {
                what,
                value: j,
                reason: "must be positive (kg m^2): an actuator's momentum points along its own \
                         axis; a K with it reversed has a speed or a rate of the wrong sign",
            });
        }
    }
    Ok(())
}

/// Range of K's largest |entry| ([`check_kinematics`]).
const K_RANGE: (f64, f64) = (1e-100, 1e100);

/// det K with each column scaled to unit length (0 for a zero column): the volume its
/// directions span, 1 for orthogonal columns, whatever their sizes (det K itself overflowed
/// for a K of 1e200 and was read as zero).
fn relative_determinant(k: &Matrix3<f64>) -> f64 {
    let mut unit = *k;
    for mut column in unit.column_iter_mut() {
        // By its largest entry first: the squares of the norm overflow (or underflow) at
        // entries of 1e155 (1e-155).
        let largest = column.amax();
        if !(largest > 0.0 && largest.is_finite()) {
            return 0.0;
        }
        column /= largest;
        let norm = column.norm();
        column /= norm;
    }
    unit.determinant()
}

fn singular_kinematics(relative_det: f64) -> Error {
    Error::InvalidParameter {
        what: "det K of K = A^-1 B with unit columns",
        value: relative_det,
        reason: "K must be invertible: each actuator must turn the base in its own \
                 direction (its columns must span more than 1e-9 of the unit cube's volume)",
    }
}

/// Inertia of a body about its own centre of mass, in F0, validated.
fn body_inertia(slot: Slot, body: &Body) -> Result<Matrix3<f64>> {
    let names: [&'static str; 4] = match slot {
        Slot::Base => ["base.mass", "base.size", "base.com", "base.inertia"],
        Slot::Rotor1 => ["rotor1.mass", "rotor1.size", "rotor1.com", "rotor1.inertia"],
        Slot::Rotor2 => ["rotor2.mass", "rotor2.size", "rotor2.com", "rotor2.inertia"],
        Slot::Hinge => ["hinge.mass", "hinge.size", "hinge.com", "hinge.inertia"],
    };
    let m = body.mass;
    positive(names[0], m)?;
    for &x in &body.com {
        finite(names[2], x)?;
    }
    let inertia = match body.shape {
        Shape::Cuboid { size } => {
            for &s in &size {
                positive(names[1], s)?;
            }
            let [lx, ly, lz] = size;
            Matrix3::from_diagonal(&Vector3::new(
                m * (ly * ly + lz * lz) / 12.0,
                m * (lx * lx + lz * lz) / 12.0,
                m * (lx * lx + ly * ly) / 12.0,
            ))
        }
        Shape::Cylinder { length, radius } => {
            positive(names[1], length)?;
            positive(names[1], radius)?;
            let axial = m * radius * radius / 2.0;
            let transverse = m * (3.0 * radius * radius + length * length) / 12.0;
            let mut d = Vector3::repeat(transverse);
            d[slot.axis()] = axial;
            Matrix3::from_diagonal(&d)
        }
        Shape::Inertia { tensor } => {
            let i = Matrix3::from_fn(|r, c| tensor[r][c]);
            validate_tensor(names[3], slot.name(), &i)?;
            i
        }
    };
    if slot.spins() {
        check_axisymmetric(slot, &inertia)?;
    }
    Ok(inertia)
}

fn validate_tensor(what: &'static str, body: &'static str, i: &Matrix3<f64>) -> Result<()> {
    for &x in i.iter() {
        finite(what, x)?;
    }
    let scale = i.trace();
    if scale <= 0.0 {
        return Err(Error::InvalidInertia {
            body,
            value: scale,
            reason: "trace must be positive",
        });
    }
    let asym = (i - i.transpose()).abs().max() / scale;
    if asym > 1e-12 {
        return Err(Error::InvalidInertia {
            body,
            value: asym,
            reason: "tensor must be symmetric",
        });
    }
    let eig = i.symmetric_eigenvalues();
    if eig.min() <= 0.0 {
        return Err(Error::InvalidInertia {
            body,
            value: eig.min(),
            reason: "tensor must be positive definite (smallest eigenvalue shown)",
        });
    }
    // I = tr(S) E - S with S = ∫ r rᵀ dm ⪰ 0, so S = tr(I)/2 E - I must be positive
    // semidefinite: the triangle inequality of the principal moments.
    let s = Matrix3::identity() * (scale / 2.0) - i;
    let smin = s.symmetric_eigenvalues().min();
    if smin < -1e-12 * scale {
        return Err(Error::InvalidInertia {
            body,
            value: smin,
            reason: "principal moments break the triangle inequality I1 + I2 >= I3",
        });
    }
    Ok(())
}

fn check_axisymmetric(slot: Slot, i: &Matrix3<f64>) -> Result<()> {
    let k = slot.axis();
    let (p, q) = ((k + 1) % 3, (k + 2) % 3);
    let asym = [
        abs(i[(k, p)]),
        abs(i[(k, q)]),
        abs(i[(p, q)]),
        abs(i[(p, p)] - i[(q, q)]),
    ]
    .into_iter()
    .fold(0.0, f64::max)
        / i.trace();
    if asym > 1e-9 {
        return Err(Error::NotAxisymmetric {
            body: slot.name(),
            axis: AXIS_NAMES[k],
            asymmetry: asym,
        });
    }
    Ok(())
}

/// The smallest x ≥ 0 with x/`an_norm` ≥ [`SINGULAR_TOLERANCE`] as rounded, for a positive
/// finite `an_norm`: rounded division is non-decreasing in x, so |D| ≥ this is the margin
/// test |D|/|A n| ≥ tolerance exactly. The product tolerance·|A n| is within a few units in
/// the last place of it; the loops step there.
fn regular_d_threshold(an_norm: f64) -> f64 {
    let mut x = SINGULAR_TOLERANCE * an_norm;
    while x > 0.0 && x.next_down() / an_norm >= SINGULAR_TOLERANCE {
        x = x.next_down();
    }
    while x / an_norm < SINGULAR_TOLERANCE {
        x = x.next_up();
    }
    x
}

/// A twin-body device: base (body 0), rotor 1 (about x0), rotor 2 (about z0) and the hinged
/// body 3 (about y0), with the constant matrices of eq. (5) and the derived quantities of
/// docs/theory.md §2. Immutable once built; cheap to copy (no heap).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Device {
    bodies: [Body; 4],
    mass: f64,
    com: Vector3<f64>,
    a: Matrix3<f64>,
    a_inv: Matrix3<f64>,
    b: Matrix3<f64>,
    /// −B⁻¹ A: rotor speeds from ω0 (H = A ω0 + B θ̇r = 0).
    rotor_gain: Matrix3<f64>,
    /// n = unit(b1 × b2).
    n: Vector3<f64>,
    /// a = A n.
    an: Vector3<f64>,
    an_norm: f64,
    /// The smallest |D| whose margin |D|/|A n| (as computed, rounded) is at least
    /// [`SINGULAR_TOLERANCE`]: the margin test of D without its division.
    d_regular: f64,
    /// c = n · b3.
    c: f64,
    /// What the hardware gives each actuator.
    actuators: ActuatorLimits,
}

/// n: the unit normal of B's first two columns, each taken as a unit vector first (by
/// [`norm_rescaled`]) so that their cross product cannot underflow (bodies of 1e-160 kg gave a NaN n and D). For a
/// device of bodies they lie along x and z, and n = x × z exactly.
fn unit_normal(b: &Matrix3<f64>) -> Vector3<f64> {
    let unit = |v: Vector3<f64>| v / norm_rescaled(&v);
    unit(unit(b.column(0).into()).cross(&unit(b.column(1).into())))
}

/// |v| by the sum of squares, rescaled by the largest component where the squares would
/// underflow or overflow (bodies of 1e-160 kg).
fn norm_rescaled(v: &Vector3<f64>) -> f64 {
    match v.norm() {
        n if (1e-150..1e150).contains(&n) => n,
        _ => {
            let s = v.amax();
            if s > 0.0 {
                s * (v / s).norm()
            } else {
                0.0
            }
        }
    }
}

impl Device {
    /// Assemble a device from its four bodies (eq. 3–5), validating every parameter.
    pub fn new(base: Body, rotor1: Body, rotor2: Body, hinge: Body) -> Result<Self> {
        let bodies = [base, rotor1, rotor2, hinge];
        let mut inertias = [Matrix3::zeros(); 4];
        for (k, slot) in Slot::ALL.iter().enumerate() {
            inertias[k] = body_inertia(*slot, &bodies[k])?;
        }
        let mass: f64 = bodies.iter().map(|b| b.mass).sum();
        let com = bodies
            .iter()
            .map(|b| Vector3::from(b.com) * b.mass)
            .fold(Vector3::zeros(), |s, v| s + v)
            / mass;
        let mut a = Matrix3::zeros();
        for (body, inertia) in bodies.iter().zip(inertias.iter()) {
            let r = Vector3::from(body.com) - com;
            a += inertia + (Matrix3::identity() * r.norm_squared() - r * r.transpose()) * body.mass;
        }
        let chol = a.cholesky().ok_or(Error::SingularA {
            min_pivot: a.symmetric_eigenvalues().min(),
        })?;
        let a_inv = chol.inverse();
        let j = Vector3::new(
            inertias[1][(0, 0)],
            inertias[2][(2, 2)],
            inertias[3][(1, 1)],
        );
        let b = Matrix3::from_columns(&[
            Vector3::x() * j[0],
            Vector3::z() * j[1],
            Vector3::y() * j[2],
        ]);
        // B θ̇r = (J1 θ̇1, J3 θ̇3, J2 θ̇2): B⁻¹ is a permuted diagonal.
        let b_inv = Matrix3::new(
            1.0 / j[0],
            0.0,
            0.0,
            0.0,
            0.0,
            1.0 / j[1],
            0.0,
            1.0 / j[2],
            0.0,
        );
        let rotor_gain = -(b_inv * a);
        // Finite, positive inputs can still overflow or underflow here (masses and sizes far
        // outside any device's range): the matrices must be usable.
        let usable = a
            .iter()
            .chain(a_inv.iter())
            .chain(rotor_gain.iter())
            .all(|x| x.is_finite())
            && j.min() > 0.0;
        if !usable {
            return Err(Error::InvalidParameter {
                what: "device",
                value: a.max(),
                reason: "A, A^-1 or B^-1 is not finite: masses or sizes out of range",
            });
        }
        let n = unit_normal(&b);
        let an = a * n;
        let c = n.dot(&b.column(2));
        let an_norm = norm_rescaled(&an);
        Ok(Device {
            bodies,
            mass,
            com,
            a,
            a_inv,
            b,
            rotor_gain,
            n,
            an,
            an_norm,
            d_regular: regular_d_threshold(an_norm),
            c,
            actuators: ActuatorLimits::NONE,
        })
    }

    /// This device with its kinematics replaced by K = A⁻¹B = `k` (for example an estimate
    /// identified in flight, [`crate::estimator`]).
    ///
    /// Only K enters the kinematics: H = 0 (eq. 5) gives ω0 = −K θ̇r, and eq. (6), the input
    /// transformation of eq. (7) and the rotor speeds all follow from it (docs/theory.md §6).
    /// The model keeps this device's A and takes B = A K, so that A⁻¹B = K exactly; n, A n
    /// and c (docs/theory.md §2) are derived from that B as [`Device::new`] derives them. The
    /// bodies, the mass and the actuator limits stay (the axial inertias that turn torques
    /// into accelerations are the bodies'). Fails with [`Error::InvalidParameter`] when `k`
    /// is not finite or is singular (an actuator that does not turn the base in a direction
    /// of its own).
    pub fn with_kinematics(&self, k: &Matrix3<f64>) -> Result<Device> {
        check_kinematics(k)?;
        self.with_input_matrix(&(self.a * k))
    }

    /// This device with B of eq. (5) replaced by `b` (A and the bodies kept): the device of
    /// [`Device::with_kinematics`] for K = A⁻¹ `b`, which it derives everything from, so
    /// that a device rebuilt from its own [`Device::b`] is the same to the bit (how a
    /// pickled device keeps an identified K). The same errors as [`Device::with_kinematics`].
    pub fn with_input_matrix(&self, b: &Matrix3<f64>) -> Result<Device> {
        let k = self.a_inv * b;
        check_kinematics(&k)?;
        check_axial_momenta(b)?;
        let Some(k_inv) = k.try_inverse() else {
            return Err(singular_kinematics(relative_determinant(&k)));
        };
        // K invertible makes B = A K invertible: b1 × b2 ≠ 0.
        let n = unit_normal(b);
        let an = self.a * n;
        let an_norm = norm_rescaled(&an);
        Ok(Device {
            b: *b,
            rotor_gain: -k_inv,
            n,
            an,
            an_norm,
            d_regular: regular_d_threshold(an_norm),
            c: n.dot(&b.column(2)),
            ..*self
        })
    }

    /// K = A⁻¹B (eq. 5–6): body rates from actuator speeds, ω0 = −K θ̇r.
    pub fn kinematics_matrix(&self) -> Matrix3<f64> {
        self.a_inv * self.b
    }

    /// The paper's laptop with the body positions of docs/theory.md §5 ("paper laptop" preset).
    pub fn paper_laptop() -> Self {
        Device::new(
            Body::cuboid(0.8, [0.32, 0.22, 0.012], [0.16, 0.0, 0.0]),
            Body::cylinder(0.2, 0.12, 0.006, [0.16, 0.0, 0.0]),
            Body::cylinder(0.1, 0.012, 0.06, [0.0, 0.0, 0.0]),
            Body::cylinder(0.3, 0.22, 0.006, [0.0, -0.05, 0.0]),
        )
        .expect("the paper laptop preset is a valid device")
    }

    /// The same device with these actuator limits (validated); the planner applies them.
    pub fn with_actuators(mut self, actuators: ActuatorLimits) -> Result<Self> {
        actuators.validate()?;
        self.actuators = actuators;
        Ok(self)
    }

    /// The actuator limits of the hardware ([`ActuatorLimits::NONE`] unless set).
    pub fn actuators(&self) -> &ActuatorLimits {
        &self.actuators
    }

    /// The acceleration limits (rad/s²) the actuators give: torque over axial inertia, or
    /// the direct limit, whichever is tighter.
    pub fn accel_limits(&self) -> [Option<f64>; 3] {
        let j = self.axial_inertias();
        self.actuators.accel_limits([j[0], j[1], j[2]])
    }

    /// The four bodies as given (base, rotor 1, rotor 2, hinge).
    pub fn bodies(&self) -> &[Body; 4] {
        &self.bodies
    }

    /// Total mass (kg).
    pub fn mass(&self) -> f64 {
        self.mass
    }

    /// System centre of mass C* in F0 (m).
    pub fn centre_of_mass(&self) -> Vector3<f64> {
        self.com
    }

    /// A of eq. (5): the locked inertia about C*, in F0 (kg m²).
    pub fn a(&self) -> &Matrix3<f64> {
        &self.a
    }

    /// A⁻¹.
    pub fn a_inv(&self) -> &Matrix3<f64> {
        &self.a_inv
    }

    /// B of eq. (5): columns J1 x0, J2 z0, J3 y0 (kg m²).
    pub fn b(&self) -> &Matrix3<f64> {
        &self.b
    }

    /// Axial inertias (J1, J2, J3) of rotor 1, rotor 2 and body 3.
    pub fn axial_inertias(&self) -> Vector3<f64> {
        Vector3::new(self.b[(0, 0)], self.b[(2, 1)], self.b[(1, 2)])
    }

    /// −B⁻¹ A: maps ω0 to the rotor speeds that keep H = 0.
    pub fn rotor_gain(&self) -> &Matrix3<f64> {
        &self.rotor_gain
    }

    /// n = unit(b1 × b2): the direction in which rotors 1 and 2 carry no momentum.
    pub fn n(&self) -> &Vector3<f64> {
        &self.n
    }

    /// a = A n (docs/theory.md §2).
    pub fn an(&self) -> &Vector3<f64> {
        &self.an
    }

    /// |A n|, the scale of D.
    pub fn an_norm(&self) -> f64 {
        self.an_norm
    }

    /// The smallest |D| whose margin |D|/|A n| is at least [`SINGULAR_TOLERANCE`].
    pub(crate) fn d_regular(&self) -> f64 {
        self.d_regular
    }

    /// c = n · b3 (docs/theory.md §2).
    pub fn c(&self) -> f64 {
        self.c
    }

    /// Angular momentum H = A ω0 + B θ̇r about C*, in F0 (eq. 5).
    pub fn momentum(&self, omega0: &Vector3<f64>, rotor_speeds: &Vector3<f64>) -> Vector3<f64> {
        self.a * omega0 + self.b * rotor_speeds
    }
}

/// Numbers of [`Device::derived`].
pub(crate) const DERIVED: usize = 49;

impl Device {
    /// What [`Device::new`] derives from the bodies, in this order: the mass, C* (3), A, A⁻¹,
    /// B, −B⁻¹ A (9 each, column-major), n, A n (3 each), |A n|, the threshold of D and c.
    /// The plan image stores them (`crate::export`), so that a reader needs neither the
    /// factorisation nor the validation of `Device::new`.
    pub(crate) fn derived(&self) -> [f64; DERIVED] {
        let mut out = [0.0; DERIVED];
        let parts: [&[f64]; 11] = [
            &[self.mass],
            self.com.as_slice(),
            self.a.as_slice(),
            self.a_inv.as_slice(),
            self.b.as_slice(),
            self.rotor_gain.as_slice(),
            self.n.as_slice(),
            self.an.as_slice(),
            &[self.an_norm],
            &[self.d_regular],
            &[self.c],
        ];
        let mut at = 0;
        for p in parts {
            out[at..at + p.len()].copy_from_slice(p);
            at += p.len();
        }
        out
    }

    /// The device of `bodies` with the quantities [`Device::derived`] gave for them, taken as
    /// they are, without actuator limits: a plan image carries the speed limits the plan
    /// applied (its own and the device's) in its limits section, and the tracker it is flown
    /// with needs no acceleration limit.
    pub(crate) fn from_derived(bodies: [Body; 4], d: &[f64; DERIVED]) -> Device {
        let matrix = |at: usize| Matrix3::from_column_slice(&d[at..at + 9]);
        let vector = |at: usize| Vector3::from_column_slice(&d[at..at + 3]);
        Device {
            bodies,
            mass: d[0],
            com: vector(1),
            a: matrix(4),
            a_inv: matrix(13),
            b: matrix(22),
            rotor_gain: matrix(31),
            n: vector(40),
            an: vector(43),
            an_norm: d[46],
            d_regular: d[47],
            c: d[48],
            actuators: ActuatorLimits::NONE,
        }
    }
}

/// A laptop whose centres of mass are moved off the axes, so that a = A n has all three
/// components (the preset has a3 = 0): for the crate's unit tests.
#[cfg(test)]
pub(crate) fn moved_laptop() -> Device {
    Device::new(
        Body::cuboid(0.9, [0.32, 0.22, 0.012], [0.18, 0.01, 0.004]),
        Body::cylinder(0.2, 0.12, 0.006, [0.14, -0.01, 0.006]),
        Body::cylinder(0.1, 0.012, 0.06, [0.02, 0.015, -0.005]),
        Body::cylinder(0.3, 0.22, 0.006, [0.01, -0.06, 0.008]),
    )
    .unwrap()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The threshold of D is the margin test |D|/|A n| ≥ tolerance exactly: the margin at it
    /// reaches the tolerance, one step below it does not.
    #[test]
    fn regular_d_threshold_is_the_margin_test() {
        let mut scales = vec![
            Device::paper_laptop().an_norm(),
            1.0,
            3.0,
            0.1,
            1e-300,
            1e300,
        ];
        let mut n: f64 = 1.234e-12;
        while n < 1e12 {
            scales.push(n);
            n *= 1.0137;
        }
        for n in scales {
            let x = regular_d_threshold(n);
            assert!(x / n >= SINGULAR_TOLERANCE, "|A n| = {n:e}");
            assert!(x.next_down() / n < SINGULAR_TOLERANCE, "|A n| = {n:e}");
        }
    }

    /// A model given as K: its kinematics are K (H = A ω0 + B θ̇r = 0 with ω0 = −K θ̇r), it
    /// keeps A, the bodies and the limits, and it rebuilds from its own B to the bit.
    #[test]
    fn a_model_given_as_k_has_that_k_and_rebuilds_from_its_b() {
        let dev = moved_laptop();
        let k0 = dev.kinematics_matrix();
        let k = k0 + Matrix3::from_fn(|r, c| 0.03 * k0.norm() * ((r * 3 + c) as f64).sin());
        let model = dev.with_kinematics(&k).unwrap();
        assert!((model.kinematics_matrix() - k).norm() <= 1e-13 * k.norm());
        assert_eq!(model.a(), dev.a());
        assert_eq!(model.bodies(), dev.bodies());
        let rates = Vector3::new(120.0, -40.0, 3.0);
        let omega0 = -(model.kinematics_matrix() * rates);
        let h = model.a() * omega0 + model.b() * rates;
        assert!(h.norm() <= 1e-12 * (model.b() * rates).norm(), "H = {h}");
        assert_eq!(model.with_input_matrix(model.b()).unwrap(), model);
        // The device's own K gives the device back, to rounding.
        let same = dev.with_kinematics(&k0).unwrap();
        assert!((same.b() - dev.b()).norm() <= 1e-14 * dev.b().norm());
        assert!((same.an_norm() - dev.an_norm()).abs() <= 1e-14 * dev.an_norm());
    }

    #[test]
    fn a_singular_or_non_finite_k_is_refused() {
        let dev = Device::paper_laptop();
        let mut k = dev.kinematics_matrix();
        k.set_column(2, &(k.column(0) * 2.0));
        match dev.with_kinematics(&k) {
            Err(Error::InvalidParameter {
                what,
                reason,
                value,
            }) => {
                assert_eq!(what, "det K of K = A^-1 B with unit columns");
                assert!(reason.contains("invertible"), "{reason}");
                assert!(value.abs() < 1e-12, "{value}");
            }
            other => panic!("expected a refusal, got {other:?}"),
        }
        // Orthogonal columns span the whole unit cube at any size; 1e200 is out of range.
        assert!((relative_determinant(&(Matrix3::identity() * 1e150)) - 1.0).abs() < 1e-15);
        assert!(matches!(
            check_kinematics(&(Matrix3::identity() * 1e200)),
            Err(Error::InvalidParameter { value, .. }) if value == 1e200
        ));
        k = dev.kinematics_matrix();
        k[(1, 2)] = f64::NAN;
        assert!(matches!(
            dev.with_kinematics(&k),
            Err(Error::InvalidParameter { value, .. }) if value.is_nan()
        ));
        assert!(dev.with_input_matrix(&Matrix3::zeros()).is_err());
    }

    /// −K, or one actuator's column reversed, is invertible but has that actuator's momentum
    /// against its axis: a negative axial inertia, refused by name.
    #[test]
    fn a_k_with_an_actuator_reversed_is_refused() {
        let dev = Device::paper_laptop();
        let k = dev.kinematics_matrix();
        let refused = |k: Matrix3<f64>| match dev.with_kinematics(&k) {
            Err(Error::InvalidParameter { what, value, .. }) => (what, value),
            other => panic!("expected a refusal, got {other:?}"),
        };
        let (what, value) = refused(-k);
        assert!(what.starts_with("rotor 1's axial inertia"), "{what}");
        assert!((value + dev.b()[(0, 0)]).abs() <= 1e-15, "{value:e}");
        for (column, name) in [(1, "rotor 2's"), (2, "the hinge's")] {
            let mut flipped = k;
            flipped.set_column(column, &(-k.column(column)));
            assert!(refused(flipped).0.starts_with(name));
        }
    }
}
