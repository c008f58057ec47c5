//! Ranks as threads of one process ([`LocalTransport`], [`on_local_ranks`]):
//! a distributed run's collective steps without MPI, for tests and for
//! checking an embedding's use of [`crate::Domain`] on one machine.

use crate::{SphError, Transport};
use std::sync::{Arc, Barrier, Mutex};

/// What the rank threads share: one mailbox per (sender, receiver) and the
/// barrier they meet at.
struct Mailboxes {
    slots: Mutex<Vec<Vec<u64>>>,
    barrier: Barrier,
}

/// One rank's end of the shared mailboxes of [`on_local_ranks`].
pub struct LocalTransport {
    rank: usize,
    ranks: usize,
    shared: Arc<Mailboxes>,
}

impl Transport for LocalTransport {
    fn rank(&self) -> usize {
        self.rank
    }
    fn ranks(&self) -> usize {
        self.ranks
    }
    fn all_gather(&mut self, mine: &[u64]) -> Result<Vec<Vec<u64>>, SphError> {
        self.all_to_all(vec![mine.to_vec(); self.ranks])
    }
    fn all_to_all(&mut self, send: Vec<Vec<u64>>) -> Result<Vec<Vec<u64>>, SphError> {
        let poisoned = |_| SphError::Ranks("a rank thread panicked".into());
        if send.len() != self.ranks {
            return Err(SphError::Ranks(format!(
                "all_to_all: {} messages for {} ranks",
                send.len(),
                self.ranks
            )));
        }
        {
            let mut s = self.shared.slots.lock().map_err(poisoned)?;
            for (to, words) in send.into_iter().enumerate() {
                s[self.rank * self.ranks + to] = words;
            }
        }
        // Every rank has written before any reads, and every rank has read
        // before any writes again.
        self.shared.barrier.wait();
        let got = {
            let s = self.shared.slots.lock().map_err(poisoned)?;
            (0..self.ranks)
                .map(|from| s[from * self.ranks + self.rank].clone())
                .collect()
        };
        self.shared.barrier.wait();
        Ok(got)
    }
}

/// The `ranks` ends of one set of shared mailboxes, rank 0 first, for
/// threads the caller starts: every rank's collective steps must be made
/// from threads running at the same time.
pub fn local_transports(ranks: usize) -> Vec<LocalTransport> {
    let ranks = ranks.max(1);
    let shared = Arc::new(Mailboxes {
        slots: Mutex::new(vec![Vec::new(); ranks * ranks]),
        barrier: Barrier::new(ranks),
    });
    (0..ranks)
        .map(|rank| LocalTransport {
            rank,
            ranks,
            shared: Arc::clone(&shared),
        })
        .collect()
}

/// Runs `f(rank, transport)` on `ranks` threads at once, each inside a
/// rayon pool of `threads` threads of its own (as each MPI rank has its
/// pool), and returns the results in rank order. A rank that panics
/// leaves the others waiting at the next collective: `f` should return
/// errors instead.
///
/// # Errors
/// A rayon pool that cannot be built ([`SphError::Ranks`]).
pub fn on_local_ranks<T: Send>(
    ranks: usize,
    threads: usize,
    f: impl Fn(usize, &mut LocalTransport) -> T + Sync,
) -> Result<Vec<T>, SphError> {
    let transports = local_transports(ranks);
    let pools = (0..transports.len())
        .map(|_| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads.max(1))
                .build()
                .map_err(|e| SphError::Ranks(format!("a rank's thread pool: {e}")))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let f = &f;
    std::thread::scope(|s| {
        let jobs: Vec<_> = pools
            .iter()
            .zip(transports)
            .map(|(pool, mut t)| s.spawn(move || pool.install(|| f(t.rank, &mut t))))
            .collect();
        jobs.into_iter()
            .map(|j| {
                j.join()
                    .map_err(|_| SphError::Ranks("a rank thread panicked".into()))
            })
            .collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn local_ranks_exchange_words_in_rank_order() {
        let got = on_local_ranks(3, 1, |q, t| {
            let all = t.all_gather(&[q as u64, 10]).unwrap();
            let send = (0..3).map(|to| vec![(10 * q + to) as u64]).collect();
            (all, t.all_to_all(send).unwrap())
        })
        .unwrap();
        for (q, (all, from)) in got.iter().enumerate() {
            assert_eq!(all, &vec![vec![0, 10], vec![1, 10], vec![2, 10]]);
            let expected: Vec<Vec<u64>> = (0..3).map(|p| vec![(10 * p + q) as u64]).collect();
            assert_eq!(from, &expected);
        }
    }
}
