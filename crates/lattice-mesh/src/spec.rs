//! Validation of a [`BoxSpec`] before any work is done.
//!
//! Every field is checked up front so that a bad input fails with a message naming the
//! offending field, instead of surfacing later as a NaN cell or a tessellation failure.

use crate::{BoxSpec, MeshError};

/// The cell sizes `h` a [`BoxSpec`] accepts. The Voronoi libraries compare coordinates
/// with absolute tolerances: below `h ≈ 1e-10` they report inconsistent cells (and
/// `voronator` can panic below `1e-300`); the range keeps a margin of four decades, and
/// lattices of any other size are these scaled.
pub const H_RANGE: (f64, f64) = (1e-6, 1e6);

impl BoxSpec {
    /// Number of cells (hence particles) along each used axis: `cells[..dim]`.
    ///
    /// # Panics
    ///
    /// Panics if `dim` is not 2 or 3 (call [`BoxSpec::validate`] first).
    #[track_caller]
    pub fn used_cells(&self) -> &[u32] {
        assert!(
            self.dim == 2 || self.dim == 3,
            "BoxSpec::used_cells: dim must be 2 or 3, got {}",
            self.dim
        );
        &self.cells[..self.dim]
    }

    /// Checks the specification and returns the number of particles it describes.
    ///
    /// # Errors
    ///
    /// [`MeshError::InvalidSpec`], naming the field, when `dim` is not 2 or 3, `h` is not a
    /// finite positive number in [`H_RANGE`], a used entry of `cells` is zero, `disorder` is NaN or outside
    /// `[0, 1]`, or the particle count does not fit in a `u32` index.
    ///
    /// # Example
    ///
    /// ```
    /// use lattice_mesh::BoxSpec;
    /// let spec = BoxSpec { dim: 2, cells: [4, 3, 0], h: 1.0, disorder: 0.5, seed: 1 };
    /// assert_eq!(spec.validate(), Ok(12));
    /// let bad = BoxSpec { h: -1.0, ..spec };
    /// assert!(bad.validate().is_err());
    /// ```
    pub fn validate(&self) -> Result<usize, MeshError> {
        let invalid = |msg: String| Err(MeshError::InvalidSpec(msg));
        if self.dim != 2 && self.dim != 3 {
            return invalid(format!("dim must be 2 or 3, got {}", self.dim));
        }
        if !(self.h.is_finite() && self.h > 0.0) {
            return invalid(format!(
                "h (cell size) must be finite and > 0, got {}",
                self.h
            ));
        }
        if !(H_RANGE.0..=H_RANGE.1).contains(&self.h) {
            return invalid(format!(
                "h (cell size) = {} is outside [{:e}, {:e}], where the Voronoi libraries' \
                 absolute tolerances hold (scale the units)",
                self.h, H_RANGE.0, H_RANGE.1
            ));
        }
        if !(0.0..=1.0).contains(&self.disorder) {
            // `contains` is false for NaN, so NaN lands here too.
            return invalid(format!("disorder must be in [0, 1], got {}", self.disorder));
        }
        let mut count: u64 = 1;
        for (axis, &c) in self.used_cells().iter().enumerate() {
            if c == 0 {
                return invalid(format!(
                    "cells[{axis}] must be > 0 (got cells = {:?} in {}D)",
                    self.cells, self.dim
                ));
            }
            count = count.saturating_mul(u64::from(c));
        }
        if count > u64::from(u32::MAX) {
            return invalid(format!(
                "cells = {:?} gives {count} particles, more than a u32 index can address ({})",
                self.cells,
                u32::MAX
            ));
        }
        // The check above bounds `count` by u32::MAX, which fits in usize on 32- and 64-bit
        // targets; a 16-bit target could not hold the mesh anyway.
        usize::try_from(count).or_else(|_| {
            invalid(format!(
                "cells = {:?} gives {count} particles, more than this platform can index",
                self.cells
            ))
        })
    }

    /// Box size per axis, `cells[d] · h`, with 0 for the unused z axis in 2D.
    ///
    /// # Panics
    ///
    /// Panics if `dim` is not 2 or 3.
    #[track_caller]
    pub fn extent(&self) -> [f64; 3] {
        let mut e = [0.0; 3];
        for (d, &c) in self.used_cells().iter().enumerate() {
            e[d] = f64::from(c) * self.h;
        }
        e
    }
}
