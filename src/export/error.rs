//! Why bytes are not a plan image: [`FormatError`], one case per check of the reader (and
//! the writer's too-small buffer), each naming what broke and the numbers.

use core::fmt;

use super::Section;

/// Why bytes are not a plan image (or a buffer too small to write one).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FormatError {
    /// Fewer bytes than the header, a section or the declared length needs.
    Truncated { length: usize, needed: usize },
    /// The first eight bytes are not [`MAGIC`]: not a plan image.
    ///
    /// [`MAGIC`]: super::MAGIC
    BadMagic { found: [u8; 8] },
    /// A format version this build does not read.
    UnsupportedVersion { found: u16, supported: u16 },
    /// The header's length is not the number of bytes given.
    LengthMismatch { declared: usize, actual: usize },
    /// The CRC-32 of the bytes is not the stored one: the image is corrupted.
    Checksum { stored: u32, computed: u32 },
    /// The header's section count is not the three sections of this version.
    SectionCount { found: u16, expected: u16 },
    /// A section of another kind (or of a kind this version does not define) where the
    /// layout has `expected`.
    UnexpectedSection { kind: u16, expected: Section },
    /// A section layout version this build does not read.
    SectionVersion {
        section: Section,
        found: u16,
        supported: u16,
    },
    /// A section's payload length is not the one its contents need.
    SectionLength {
        section: Section,
        found: usize,
        expected: usize,
    },
    /// The sections end before, or after, the checksum.
    TrailingBytes { at: usize, checksum_at: usize },
    /// An integer field out of its domain (a family code, a count, a shape code).
    InvalidField {
        section: Section,
        what: &'static str,
        value: u32,
    },
    /// A number that is not finite or is outside its domain; `index` counts the numbers of
    /// that field from 0.
    InvalidNumber {
        section: Section,
        what: &'static str,
        index: usize,
        value: f64,
        /// What the number must be, in words ("finite", "positive (kg)", …).
        rule: &'static str,
    },
    /// The output buffer is shorter than the image ([`PlanImage::write_to`]).
    ///
    /// [`PlanImage::write_to`]: super::PlanImage::write_to
    BufferTooSmall { needed: usize, available: usize },
}

impl fmt::Display for FormatError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            FormatError::Truncated { length, needed } => write!(
                f,
                "plan image truncated: {length} bytes, at least {needed} needed"
            ),
            FormatError::BadMagic { found } => write!(
                f,
                "not a plan image: it starts with {found:02x?}, a plan image with \"FLATPLAN\""
            ),
            FormatError::UnsupportedVersion { found, supported } => {
                write!(
                    f,
                    "plan image format version {found} is not supported (this build reads \
                     version {supported})"
                )?;
                if found.swap_bytes() == supported {
                    // Version 1 read as 256: the bytes were written (or swapped) big-endian.
                    write!(
                        f,
                        "; read little-endian as the format is, it is version {supported} \
                         byte-swapped: the image was written or copied big-endian"
                    )?;
                }
                write!(f, ": export the plan again with this version of flatfall")
            }
            FormatError::LengthMismatch { declared, actual } => write!(
                f,
                "plan image declares {declared} bytes but {actual} were given (cut short or \
                 padded)"
            ),
            FormatError::Checksum { stored, computed } => write!(
                f,
                "plan image corrupted: CRC-32 {computed:#010x} of its bytes, {stored:#010x} stored"
            ),
            FormatError::SectionCount { found, expected } => write!(
                f,
                "plan image has {found} sections, version 1 has {expected}"
            ),
            FormatError::UnexpectedSection { kind, expected } => write!(
                f,
                "plan image has a section of kind {kind} where the {} section (kind {}) belongs",
                expected.name(),
                expected as u16
            ),
            FormatError::SectionVersion {
                section,
                found,
                supported,
            } => write!(
                f,
                "plan image {} section version {found} is not supported (this build reads \
                 version {supported})",
                section.name()
            ),
            FormatError::SectionLength {
                section,
                found,
                expected,
            } => write!(
                f,
                "plan image {} section has {found} bytes, its contents need {expected}",
                section.name()
            ),
            FormatError::TrailingBytes { at, checksum_at } => write!(
                f,
                "plan image sections end at byte {at}, the checksum is at byte {checksum_at}"
            ),
            FormatError::InvalidField {
                section,
                what,
                value,
            } => write!(
                f,
                "plan image {} section: {what} = {value} is out of range",
                section.name()
            ),
            FormatError::InvalidNumber {
                section,
                what,
                index,
                value,
                rule,
            } => write!(
                f,
                "plan image {} section: {what}[{index}] = {value:?} is not a valid value: it \
                 must be {rule}",
                section.name()
            ),
            FormatError::BufferTooSmall { needed, available } => write!(
                f,
                "a plan image needs {needed} bytes, the buffer has {available}"
            ),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for FormatError {}
