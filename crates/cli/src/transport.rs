//! [`hydrokit_sph::Transport`] over MPI (this crate's `mpi` feature): the
//! collectives a distributed SPH run's [`hydrokit_sph::Domain`] needs, as
//! `MPI_Allgatherv` and `MPI_Alltoallv` of 64-bit words on the world
//! communicator, with counts of what moved.

use hydrokit_sph::{SphError, Transport};
use mpi::datatype::{Partition, PartitionMut};
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::Count;

/// The world communicator as a [`Transport`], counting its traffic. MPI
/// must be initialised ([`crate::distributed::Mpi::init`]) while it is used.
#[derive(Debug, Default)]
pub struct MpiTransport {
    /// Collective calls made.
    pub collectives: u64,
    /// Words this rank sent (to other ranks).
    pub words_sent: u64,
    /// Words this rank received (from other ranks).
    pub words_received: u64,
}

impl MpiTransport {
    /// A transport on the world communicator.
    pub fn new() -> Self {
        Self::default()
    }
}

fn world() -> SimpleCommunicator {
    SimpleCommunicator::world()
}

/// A count as MPI takes it; a message past 2^31 − 1 words is refused.
fn count(n: usize) -> Result<Count, SphError> {
    Count::try_from(n).map_err(|_| {
        SphError::Ranks(format!(
            "a message of {n} words exceeds MPI's 2^31 - 1 element count"
        ))
    })
}

/// Offsets of consecutive runs of `counts`.
fn displacements(counts: &[Count]) -> Vec<Count> {
    counts
        .iter()
        .scan(0, |at, &c| {
            let d = *at;
            *at += c;
            Some(d)
        })
        .collect()
}

/// Splits `words` into runs of `counts`.
fn split(words: &[u64], counts: &[Count]) -> Vec<Vec<u64>> {
    let mut at = 0;
    counts
        .iter()
        .map(|&c| {
            let run = words[at..at + c as usize].to_vec();
            at += c as usize;
            run
        })
        .collect()
}

impl Transport for MpiTransport {
    fn rank(&self) -> usize {
        world().rank() as usize
    }

    fn ranks(&self) -> usize {
        world().size() as usize
    }

    fn all_gather(&mut self, mine: &[u64]) -> Result<Vec<Vec<u64>>, SphError> {
        let w = world();
        let ranks = w.size() as usize;
        let n = count(mine.len())?;
        let mut counts = vec![0 as Count; ranks];
        w.all_gather_into(&n, &mut counts[..]);
        let displs = displacements(&counts);
        let total: usize = counts.iter().map(|&c| c as usize).sum();
        // Never a zero-length buffer: MPI refuses its dangling pointer.
        let mut buf = vec![0u64; total.max(1)];
        let send: &[u64] = if mine.is_empty() { &[0] } else { mine };
        let send = &send[..mine.len()];
        {
            let mut part = PartitionMut::new(&mut buf[..], &counts[..], &displs[..]);
            w.all_gather_varcount_into(send, &mut part);
        }
        self.collectives += 1;
        self.words_sent += (mine.len() * (ranks - 1)) as u64;
        self.words_received += (total - mine.len()) as u64;
        Ok(split(&buf, &counts))
    }

    fn all_to_all(&mut self, send: Vec<Vec<u64>>) -> Result<Vec<Vec<u64>>, SphError> {
        let w = world();
        let (ranks, me) = (w.size() as usize, w.rank() as usize);
        if send.len() != ranks {
            return Err(SphError::Ranks(format!(
                "{} send lists for {ranks} ranks",
                send.len()
            )));
        }
        let send_counts = send
            .iter()
            .map(|v| count(v.len()))
            .collect::<Result<Vec<_>, _>>()?;
        let mut recv_counts = vec![0 as Count; ranks];
        w.all_to_all_into(&send_counts[..], &mut recv_counts[..]);
        let mut flat: Vec<u64> = send.iter().flatten().copied().collect();
        let sent = flat.len();
        if flat.is_empty() {
            flat.push(0);
        }
        let total: usize = recv_counts.iter().map(|&c| c as usize).sum();
        let mut buf = vec![0u64; total.max(1)];
        {
            let send_displs = displacements(&send_counts);
            let recv_displs = displacements(&recv_counts);
            let out = Partition::new(&flat[..], &send_counts[..], &send_displs[..]);
            let mut part = PartitionMut::new(&mut buf[..], &recv_counts[..], &recv_displs[..]);
            w.all_to_all_varcount_into(&out, &mut part);
        }
        self.collectives += 1;
        self.words_sent += (sent - send[me].len()) as u64;
        self.words_received += (total - recv_counts[me] as usize) as u64;
        Ok(split(&buf, &recv_counts))
    }
}
