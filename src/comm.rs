//! Collective communication between the ranks of a distributed run.
//!
//! The library knows no transport: a distributed [`Simulation`] talks to
//! the other ranks through a [`Comm`], two collective operations named
//! after MPI's (`MPI_Allgatherv`, `MPI_Alltoallv`) on bytes. The command
//! line implements it with MPI (feature `mpi` of simd-sph-tools); a
//! single process is [`Serial`]; tests run ranks as threads of one process
//! ([`on_threads`]). Every reduction the simulation needs is built here on
//! `all_gather`, combined on every rank in rank order, so every rank gets
//! the same bits.
//!
//! [`Simulation`]: crate::Simulation

use crate::error::{Error, Result};
use std::sync::{Arc, Barrier, Mutex};

/// The collective operations of a distributed run. Every rank calls each
/// of them in the same order (they are collective, as in MPI).
pub trait Comm: Send + Sync {
    /// This process's rank, 0..size.
    fn rank(&self) -> usize;
    /// The number of ranks.
    fn size(&self) -> usize;
    /// Every rank's `data`, indexed by rank.
    fn all_gather(&self, data: &[u8]) -> Vec<Vec<u8>>;
    /// Sends `send[r]` to rank r (`send.len() == size`); returns what every
    /// rank sent to this one, indexed by rank.
    fn all_to_all(&self, send: Vec<Vec<u8>>) -> Vec<Vec<u8>>;
}

/// One process: rank 0 of 1.
#[derive(Debug, Default, Clone, Copy)]
pub struct Serial;

impl Comm for Serial {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn all_gather(&self, data: &[u8]) -> Vec<Vec<u8>> {
        vec![data.to_vec()]
    }
    fn all_to_all(&self, send: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        assert_eq!(send.len(), 1, "all_to_all: one buffer per rank");
        send
    }
}

/// What the threads of [`on_threads`] share.
struct Shared {
    barrier: Barrier,
    gather: Mutex<Vec<Vec<u8>>>,
    matrix: Mutex<Vec<Vec<Vec<u8>>>>,
}

/// One rank of [`on_threads`].
struct ThreadRank {
    rank: usize,
    shared: Arc<Shared>,
}

impl Comm for ThreadRank {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.shared.gather.lock().unwrap().len()
    }
    fn all_gather(&self, data: &[u8]) -> Vec<Vec<u8>> {
        let s = &self.shared;
        s.gather.lock().unwrap()[self.rank] = data.to_vec();
        s.barrier.wait();
        let all = s.gather.lock().unwrap().clone();
        s.barrier.wait();
        all
    }
    fn all_to_all(&self, send: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        let s = &self.shared;
        let size = self.size();
        assert_eq!(send.len(), size, "all_to_all: one buffer per rank");
        s.matrix.lock().unwrap()[self.rank] = send;
        s.barrier.wait();
        let got = {
            let mut m = s.matrix.lock().unwrap();
            (0..size)
                .map(|from| std::mem::take(&mut m[from][self.rank]))
                .collect()
        };
        s.barrier.wait();
        got
    }
}

/// Runs `f` on `ranks` ranks, each a thread of this process with its own
/// [`Comm`], and returns their results by rank: the distributed code paths
/// without MPI, for tests. A rank that panics poisons the others' locks.
pub fn on_threads<R: Send>(ranks: usize, f: impl Fn(Arc<dyn Comm>) -> R + Sync) -> Vec<R> {
    let shared = Arc::new(Shared {
        barrier: Barrier::new(ranks),
        gather: Mutex::new(vec![Vec::new(); ranks]),
        matrix: Mutex::new(vec![Vec::new(); ranks]),
    });
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..ranks)
            .map(|rank| {
                let comm: Arc<dyn Comm> = Arc::new(ThreadRank {
                    rank,
                    shared: shared.clone(),
                });
                let f = &f;
                scope.spawn(move || f(comm))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a rank panicked"))
            .collect()
    })
}

/// Values of a plain type as bytes and back (little-endian, fixed width).
pub trait Wire: Copy {
    /// Bytes per value.
    const BYTES: usize;
    /// Appends the value's bytes.
    fn put(self, out: &mut Vec<u8>);
    /// The value from exactly `BYTES` bytes.
    fn get(b: &[u8]) -> Self;
}

macro_rules! wire {
    ($($t:ty),*) => {$(
        impl Wire for $t {
            const BYTES: usize = std::mem::size_of::<$t>();
            #[inline]
            fn put(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            #[inline]
            fn get(b: &[u8]) -> Self {
                <$t>::from_le_bytes(b.try_into().expect("wire width"))
            }
        }
    )*};
}
wire!(u8, u32, u64, i64, f32, f64, i128);

/// Appends `values` as bytes.
pub fn put_all<W: Wire>(values: &[W], out: &mut Vec<u8>) {
    out.reserve(values.len() * W::BYTES);
    for &v in values {
        v.put(out);
    }
}

/// The values in `bytes`.
pub fn get_all<W: Wire>(bytes: &[u8]) -> Vec<W> {
    bytes.chunks_exact(W::BYTES).map(W::get).collect()
}

/// Every rank's values, by rank.
pub fn gather_values<W: Wire>(comm: &dyn Comm, values: &[W]) -> Vec<Vec<W>> {
    let mut b = Vec::new();
    put_all(values, &mut b);
    comm.all_gather(&b).iter().map(|b| get_all(b)).collect()
}

/// Element-wise sum over the ranks (integers: exact, any order).
pub fn sum_u64<const K: usize>(comm: &dyn Comm, v: [u64; K]) -> [u64; K] {
    let all = gather_values(comm, &v);
    std::array::from_fn(|k| all.iter().map(|r| r[k]).sum())
}

/// The sum of `v` over the ranks before this one, and over all ranks.
pub fn exscan_u64(comm: &dyn Comm, v: u64) -> (u64, u64) {
    let all = gather_values(comm, &[v]);
    let before = all[..comm.rank()].iter().map(|r| r[0]).sum();
    (before, all.iter().map(|r| r[0]).sum())
}

/// Element-wise minimum over the ranks (exact, the same on every rank).
pub fn min_f64<const K: usize>(comm: &dyn Comm, v: [f64; K]) -> [f64; K] {
    let all = gather_values(comm, &v);
    std::array::from_fn(|k| all.iter().map(|r| r[k]).fold(f64::INFINITY, f64::min))
}

/// Element-wise maximum over the ranks.
pub fn max_f64<const K: usize>(comm: &dyn Comm, v: [f64; K]) -> [f64; K] {
    let all = gather_values(comm, &v);
    std::array::from_fn(|k| all.iter().map(|r| r[k]).fold(f64::NEG_INFINITY, f64::max))
}

/// Whether `b` holds on any rank.
pub fn any(comm: &dyn Comm, b: bool) -> bool {
    sum_u64(comm, [b as u64])[0] > 0
}

/// Makes every rank agree on the outcome of a step that may fail on some:
/// `Ok` where all succeeded; else the error of the lowest rank that
/// failed, as it is on that rank and as [`Error::OnRank`] (with its
/// message) on the others. So every rank stops with the failing rank's
/// message and none waits for a rank that gave up.
pub fn agree<R>(comm: &dyn Comm, result: Result<R>) -> Result<R> {
    if comm.size() == 1 {
        return result;
    }
    // 1: failed here; 2: stopped for another rank's error, agreed before
    // (that rank's own error is the one to name).
    let mine = match &result {
        Ok(_) => Vec::new(),
        Err(e) => {
            let mut b = vec![if matches!(e, Error::OnRank { .. }) {
                2
            } else {
                1
            }];
            b.extend_from_slice(e.to_string().as_bytes());
            b
        }
    };
    let all = comm.all_gather(&mine);
    let first = all
        .iter()
        .position(|b| b.first() == Some(&1))
        .or_else(|| all.iter().position(|b| !b.is_empty()));
    match first {
        None => result,
        Some(r) if r == comm.rank() => result,
        Some(r) => Err(Error::OnRank {
            rank: r,
            message: String::from_utf8_lossy(&all[r][1..]).into_owned(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn threads_gather_and_exchange_by_rank() {
        let out = on_threads(3, |c| {
            let r = c.rank() as u8;
            let g = c.all_gather(&[r; 2]);
            let sent = (0..3).map(|to| vec![r * 10 + to as u8]).collect();
            let got = c.all_to_all(sent);
            (g, got, exscan_u64(&*c, r as u64 + 1))
        });
        for (r, (g, got, scan)) in out.into_iter().enumerate() {
            assert_eq!(g, vec![vec![0, 0], vec![1, 1], vec![2, 2]]);
            let want: Vec<Vec<u8>> = (0..3).map(|from| vec![from * 10 + r as u8]).collect();
            assert_eq!(got, want);
            assert_eq!(scan, ((0..r as u64).map(|x| x + 1).sum(), 6));
        }
    }

    #[test]
    fn agree_names_the_lowest_failing_rank_everywhere() {
        let out = on_threads(4, |c| {
            let r: Result<()> = if c.rank() >= 2 {
                Err(Error::Empty)
            } else {
                Ok(())
            };
            let once = agree(&*c, r);
            // Agreed again (a step's error agreed inside, then by its
            // caller): still rank 2's own error, named on every rank.
            let twice = agree(&*c, once.clone());
            assert_eq!(once, twice, "rank {}", c.rank());
            once
        });
        assert_eq!(out[2], Err(Error::Empty));
        for r in [0, 1, 3] {
            match &out[r] {
                Err(Error::OnRank { rank: 2, message }) => {
                    assert_eq!(message, &Error::Empty.to_string())
                }
                other => panic!("rank {r}: {other:?}"),
            }
        }
    }
}
