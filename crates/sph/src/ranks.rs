//! One rank's share of a distributed run ([`Held`], [`Ranks`]).

use crate::SphError;

/// What joins one rank's passes to the other ranks'. Every rank calls it
/// the same number of times with the same lengths, in the same places of
/// the same passes, so one implementation can be a collective MPI
/// reduction; another is threads of one test process.
pub trait Ranks: Send {
    /// Replaces each of `values` by its maximum over every rank (exact:
    /// the same on every rank in any order). A rank that met an error
    /// before the reduction still calls it, with `failed` set, so that no
    /// rank waits for it; the answer says whether any rank failed.
    ///
    /// # Errors
    /// The transport's own failure ([`SphError::Ranks`]).
    fn max(&mut self, values: &mut [f64], failed: bool) -> Result<bool, SphError>;
}

/// The particles of one rank's pass in a distributed run: which of them
/// are halo copies of other ranks' particles near its domain, and how far
/// around its own particles the rank holds every particle
/// ([`crate::compute_density_held`], [`crate::compute_forces_held`]).
///
/// The passes give a rank's own particles the bits the one-process passes
/// give them when: the rank holds its particles in the relative order of
/// every rank's particles together; its grid is binned in their layout
/// ([`hydrokit_grid::GridCache::build_in`], rebuilt when the maximum over
/// the ranks of [`hydrokit_grid::GridCache::excess`] passes the skin, so
/// where the one-process cache rebuilds); and its pair-once sweeps take
/// the whole set's pair extent, which the passes agree through [`Ranks`].
/// Every sum over an own particle's neighbours then adds the same terms in
/// the same order (`hydrokit-grid`'s `rank_sweep` test); a particle the
/// rank does not hold lies beyond the support and adds nothing. Halo
/// copies are never solved: they keep what their owner sent (h for the
/// density pass; ρ, f and the thermal variable too for the force pass),
/// and what a pass leaves in their slots is not theirs.
///
/// A halo that proves too narrow (an h that grows in the iteration) is
/// [`SphError::HaloTooNarrow`]: the ranks put their particles back as they
/// were before the pass, widen the halo (binning the new halo particles
/// from their positions and radii at the last build, so the grid keeps its
/// cells and order) and run the pass again. [`crate::Domain`] does all of
/// this over any [`crate::Transport`].
pub struct Held<'a> {
    /// Per particle, whether it is a halo copy of another rank's particle
    /// (`false`: the rank's own).
    pub halo: &'a [bool],
    /// Per particle, the radius around its current position within which
    /// the rank holds every particle (read for own particles only). A pass
    /// that would search an own particle's neighbours farther is
    /// [`SphError::HaloTooNarrow`]: the halo must be widened and the pass
    /// run again.
    pub covered: &'a [f64],
    /// The other ranks.
    pub ranks: &'a mut dyn Ranks,
}

impl Held<'_> {
    /// Checks the lengths against `n` particles.
    pub(crate) fn check(&self, n: usize) -> Result<(), SphError> {
        for (field, got) in [("halo", self.halo.len()), ("covered", self.covered.len())] {
            if got != n {
                return Err(SphError::LengthMismatch {
                    field,
                    got,
                    expected: n,
                });
            }
        }
        Ok(())
    }

    /// Whether particle `i` is the rank's own.
    #[inline]
    pub(crate) fn owns(&self, i: usize) -> bool {
        !self.halo[i]
    }

    /// The pair extent (R, σ) of a sweep, raised to its maximum over every
    /// rank; `local` is this rank's, or its error. The reduction runs
    /// even after a local error, so that no rank waits for this one.
    pub(crate) fn agree_extent(
        &mut self,
        local: Result<(f64, f64), SphError>,
    ) -> Result<(f64, f64), SphError> {
        let (mut values, failed) = match &local {
            Ok((r, s)) => ([*r, *s], false),
            Err(_) => ([0.0, 0.0], true),
        };
        let any_failed = self.ranks.max(&mut values, failed)?;
        local?;
        if any_failed {
            return Err(SphError::Ranks(
                "another rank failed in the same pass".into(),
            ));
        }
        Ok((values[0], values[1]))
    }

    /// An own particle's search radius checked against the halo.
    /// Every own particle's search radius (`radii`) checked against the
    /// halo: the first one beyond it.
    pub(crate) fn check_radii(&self, radii: &[f64]) -> Result<(), SphError> {
        (0..radii.len())
            .filter(|&i| self.owns(i))
            .try_for_each(|i| within_halo(i, radii[i], self.covered[i]))
    }

    /// Which particles are the rank's own (for [`Pruned::with_marked`]).
    ///
    /// [`Pruned::with_marked`]: hydrokit_grid::Pruned::with_marked
    pub(crate) fn own_mask(&self) -> Vec<bool> {
        self.halo.iter().map(|&h| !h).collect()
    }
}

/// Own particle `i`'s search to `radius` checked against the radius
/// `covered` within which its rank holds every particle.
pub(crate) fn within_halo(i: usize, radius: f64, covered: f64) -> Result<(), SphError> {
    if radius > covered || radius.is_nan() {
        return Err(SphError::HaloTooNarrow {
            particle: i,
            radius,
            covered,
        });
    }
    Ok(())
}

/// `e`, after the pass's one reduction when the ranks make it (`sweep`),
/// so that no rank waits for one that failed before it.
pub(crate) fn failed_before_sweep(
    held: &mut Option<&mut Held<'_>>,
    sweep: bool,
    e: SphError,
) -> SphError {
    match held {
        Some(h) if sweep => match h.agree_extent(Err(e)) {
            Err(e) => e,
            Ok(_) => unreachable!("a local error is returned"),
        },
        _ => e,
    }
}

/// One process as its only rank: every maximum is the value itself.
#[derive(Debug, Clone, Copy, Default)]
pub struct SingleRank;

impl Ranks for SingleRank {
    fn max(&mut self, _values: &mut [f64], failed: bool) -> Result<bool, SphError> {
        Ok(failed)
    }
}
