//! The processes of a run: one, or the ranks of `mpirun -n R simd-sph
//! run ...` (cargo feature `mpi`).
//!
//! Every rank builds the same initial particles and keeps its contiguous
//! share ([`Ranks::share`]); the steps are collective. Every output (files,
//! the summary) is written by rank 0 with the single-process code, from
//! the simulation gathered there ([`Ranks::with_whole`]), so the files are
//! byte-identical to a single process's. Whatever may fail on some ranks
//! only (a step, rank 0's writes) goes through [`Ranks::agree`], so every
//! rank stops at the same point with the lowest failing rank's message.

use std::ops::Deref;
use std::sync::Arc;

use simd_sph::comm::{self, Comm, Serial};
use simd_sph::{Error, Particles, Real, Simulation};

/// This process's place among the processes of the run.
pub struct Ranks {
    comm: Arc<dyn Comm>,
    /// MPI, finalised when the `Ranks` is dropped (after every simulation,
    /// which holds `comm`, is gone).
    #[cfg(feature = "mpi")]
    _mpi: Option<crate::mpi_comm::Mpi>,
}

impl Ranks {
    /// One process.
    pub fn serial() -> Ranks {
        Ranks {
            comm: Arc::new(Serial),
            #[cfg(feature = "mpi")]
            _mpi: None,
        }
    }

    /// The processes of this run: the MPI ranks when started by an MPI
    /// launcher (with the feature `mpi`), else one process. A single MPI
    /// rank runs as one process too.
    pub fn start() -> anyhow::Result<Ranks> {
        #[cfg(feature = "mpi")]
        if crate::mpi_comm::launched() {
            let mpi = crate::mpi_comm::Mpi::init()?;
            let comm: Arc<dyn Comm> = if mpi.size() > 1 {
                crate::mpi_comm::abort_on_panic();
                Arc::new(mpi.comm())
            } else {
                Arc::new(Serial)
            };
            return Ok(Ranks {
                comm,
                _mpi: Some(mpi),
            });
        }
        Ok(Ranks::serial())
    }

    pub fn rank(&self) -> usize {
        self.comm.rank()
    }

    pub fn size(&self) -> usize {
        self.comm.size()
    }

    /// Rank 0, the one that writes the outputs.
    pub fn is_root(&self) -> bool {
        self.rank() == 0
    }

    /// More than one process.
    pub fn distributed(&self) -> bool {
        self.size() > 1
    }

    pub fn comm(&self) -> Arc<dyn Comm> {
        self.comm.clone()
    }

    /// This rank's contiguous share of `p`, in the input order: particles
    /// `[n r / R, n (r + 1) / R)` of n on rank r of R.
    pub fn share<T: Real, const D: usize>(&self, mut p: Particles<T, D>) -> Particles<T, D> {
        if !self.distributed() {
            return p;
        }
        let n = p.len();
        let (r, size) = (self.rank() as u128, self.size() as u128);
        let lo = (n as u128 * r / size) as usize;
        let hi = (n as u128 * (r + 1) / size) as usize;
        fn keep<X>(v: &mut Vec<X>, n: usize, lo: usize, hi: usize) {
            // A field of another length is left for the library's check.
            if v.len() == n {
                v.truncate(hi);
                v.drain(..lo);
            }
        }
        p.for_each_real_field(|_, f| keep(f, n, lo, hi));
        keep(&mut p.id, n, lo, hi);
        keep(&mut p.step_begin, n, lo, hi);
        keep(&mut p.step_end, n, lo, hi);
        p
    }

    /// The same outcome on every rank (collective): `r` where every rank
    /// succeeded, else the error of the lowest rank that failed, as it is
    /// there and as "rank R: message" on the others
    /// ([`simd_sph::comm::agree`]).
    pub fn agree<R>(&self, r: anyhow::Result<R>) -> anyhow::Result<R> {
        if !self.distributed() {
            return r;
        }
        // As `simd_sph::comm::agree`, with the error as its one-line text.
        let me = self.rank();
        let mine = match &r {
            Ok(_) => Vec::new(),
            Err(e) => {
                let mut b = vec![1u8];
                b.extend_from_slice(crate::message(e).as_bytes());
                b
            }
        };
        let all = self.comm.all_gather(&mine);
        match all.iter().position(|b| !b.is_empty()) {
            None => r,
            Some(k) if k == me => r,
            Some(k) => Err(Error::OnRank {
                rank: k,
                message: String::from_utf8_lossy(&all[k][1..]).into_owned(),
            }
            .into()),
        }
    }

    /// [`Ranks::agree`] for the library's results.
    pub fn agree_lib<R>(&self, r: simd_sph::Result<R>) -> simd_sph::Result<R> {
        comm::agree(&*self.comm, r)
    }

    /// Runs `f` on rank 0 only, and gives its outcome to every rank
    /// (collective): `Some` of its value on rank 0, `None` elsewhere.
    pub fn on_root<R>(&self, f: impl FnOnce() -> anyhow::Result<R>) -> anyhow::Result<Option<R>> {
        let r = if self.is_root() {
            f().map(Some)
        } else {
            Ok(None)
        };
        self.agree(r)
    }

    /// The whole simulation where the outputs are written (collective):
    /// `sim` itself in one process, gathered on rank 0 from all ranks in a
    /// distributed run (`None` on the others).
    pub fn whole<'a, T: Real, const D: usize>(
        &self,
        sim: &'a Simulation<T, D>,
    ) -> anyhow::Result<Option<Whole<'a, T, D>>> {
        if !self.distributed() {
            return Ok(Some(Whole::Here(sim)));
        }
        let g = self.agree(sim.gathered().map_err(anyhow::Error::from))?;
        Ok(g.filter(|_| self.is_root())
            .map(|s| Whole::Gathered(Box::new(s))))
    }

    /// Runs `f` on rank 0 with the whole simulation ([`Ranks::whole`]) and
    /// gives its outcome to every rank (collective).
    pub fn with_whole<T: Real, const D: usize, R>(
        &self,
        sim: &Simulation<T, D>,
        f: impl FnOnce(&Simulation<T, D>) -> anyhow::Result<R>,
    ) -> anyhow::Result<Option<R>> {
        let whole = self.whole(sim)?;
        self.on_root(|| f(whole.as_deref().expect("rank 0 holds the whole simulation")))
    }
}

/// `simd-sph comm-check` (hidden; for the tests of the transport): every
/// rank gathers and exchanges bytes of known lengths and values, empty
/// buffers and a large one among them, and checks what it got.
pub fn check_transport(ranks: &Ranks) -> anyhow::Result<()> {
    let comm = &*ranks.comm;
    let (me, size) = (ranks.rank(), ranks.size());
    let byte = |from: usize, to: usize, i: usize| (from * 31 + to * 7 + i) as u8;
    let mut bad = Vec::new();
    // Rank r gathers 3r bytes (none from rank 0), then 1 MiB from each.
    for len in [|r: usize| 3 * r, |_: usize| 1 << 20] {
        let mine: Vec<u8> = (0..len(me)).map(|i| byte(me, 0, i)).collect();
        let all = comm.all_gather(&mine);
        for (r, got) in all.iter().enumerate() {
            let want: Vec<u8> = (0..len(r)).map(|i| byte(r, 0, i)).collect();
            if *got != want {
                bad.push(format!("all_gather: {} bytes from rank {r}", got.len()));
            }
        }
    }
    // Rank r sends (r + 2 s) % 4 bytes to rank s: some buffers are empty.
    let len = |from: usize, to: usize| (from + 2 * to) % 4;
    let send = (0..size)
        .map(|to| (0..len(me, to)).map(|i| byte(me, to, i)).collect())
        .collect();
    let got = comm.all_to_all(send);
    for (from, got) in got.iter().enumerate() {
        let want: Vec<u8> = (0..len(from, me)).map(|i| byte(from, me, i)).collect();
        if *got != want {
            bad.push(format!("all_to_all: {} bytes from rank {from}", got.len()));
        }
    }
    let r = if bad.is_empty() {
        Ok(())
    } else {
        Err(anyhow::anyhow!(
            "rank {me} received wrong data: {}",
            bad.join(", ")
        ))
    };
    ranks.agree(r)?;
    if ranks.is_root() {
        println!("comm-check: {size} rank(s), all_gather and all_to_all deliver every byte");
    }
    Ok(())
}

/// The whole simulation: the one of a single process, or a gathered copy.
pub enum Whole<'a, T: Real, const D: usize> {
    Here(&'a Simulation<T, D>),
    Gathered(Box<Simulation<T, D>>),
}

impl<T: Real, const D: usize> Deref for Whole<'_, T, D> {
    type Target = Simulation<T, D>;
    fn deref(&self) -> &Simulation<T, D> {
        match self {
            Whole::Here(s) => s,
            Whole::Gathered(s) => s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shares_are_contiguous_and_cover_the_input() {
        let n = 10;
        let mut p = Particles::<f64, 2>::zeros(n);
        p.id = (0..n as u64).collect();
        p.mass = (0..n).map(|i| i as f64).collect();
        let shares = comm::on_threads(3, |c| {
            let ranks = Ranks {
                comm: c,
                #[cfg(feature = "mpi")]
                _mpi: None,
            };
            let s = ranks.share(p.clone());
            assert_eq!(s.id.len(), s.pos[1].len());
            assert_eq!(s.id.len(), s.step_end.len());
            (s.id, s.mass)
        });
        let ids: Vec<u64> = shares.iter().flat_map(|s| s.0.clone()).collect();
        assert_eq!(ids, p.id);
        let lens: Vec<usize> = shares.iter().map(|s| s.0.len()).collect();
        assert_eq!(lens, [3, 3, 4]);
        assert_eq!(shares[2].1, [6.0, 7.0, 8.0, 9.0]);
    }
}
