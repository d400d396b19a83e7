//! The transport of a run over many processes (cargo feature `mpi`):
//! [`Comm`] over `MPI_COMM_WORLD` with rsmpi. `all_gather` is
//! `MPI_Allgather` of the byte counts, then `MPI_Allgatherv` of the bytes;
//! `all_to_all` is `MPI_Alltoall` of the counts, then `MPI_Alltoallv`.

use std::sync::Mutex;

use mpi::datatype::{Partition, PartitionMut};
use mpi::environment::Universe;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use mpi::{Count, Threading};
use simd_sph::comm::Comm;

/// Whether this process was started by an MPI launcher (mpirun, mpiexec,
/// srun): the variables Open MPI, MPICH's Hydra and PMIx launchers set.
/// A process started on its own does not initialise MPI at all and runs
/// as one process (an Open MPI "singleton" would start a helper daemon).
pub fn launched() -> bool {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"]
        .iter()
        .any(|v| std::env::var_os(v).is_some())
}

/// MPI for the life of the process: initialised by [`Mpi::init`] (once),
/// finalised when dropped.
pub struct Mpi {
    _universe: Universe,
    rank: usize,
    size: usize,
}

impl Mpi {
    /// Initialises MPI. The simulation may call the collectives from any
    /// of its threads, one at a time, so it asks for `MPI_THREAD_SERIALIZED`.
    pub fn init() -> anyhow::Result<Mpi> {
        let (universe, provided) = mpi::initialize_with_threading(Threading::Serialized)
            .ok_or_else(|| anyhow::anyhow!("MPI was initialised twice"))?;
        if matches!(provided, Threading::Single | Threading::Funneled) {
            anyhow::bail!(
                "the MPI library provides the thread level {provided:?}; simd-sph needs \
                 Serialized (collectives called from any one thread at a time)"
            );
        }
        let world = universe.world();
        let rank = usize::try_from(world.rank()).expect("MPI ranks are not negative");
        let size = usize::try_from(world.size()).expect("MPI sizes are positive");
        Ok(Mpi {
            _universe: universe,
            rank,
            size,
        })
    }

    pub fn size(&self) -> usize {
        self.size
    }

    /// The world communicator as a [`Comm`]; valid while `self` lives
    /// (the caller keeps both, and drops the `Mpi` last).
    pub fn comm(&self) -> MpiComm {
        MpiComm {
            rank: self.rank,
            size: self.size,
            serial: Mutex::new(()),
        }
    }
}

/// After a panic on one rank the others would wait for it in their next
/// collective: the panic message is printed as usual, then every process
/// of the run ends (`MPI_Abort`, exit code 101 as for a panic).
pub fn abort_on_panic() {
    let print = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        print(info);
        SimpleCommunicator::world().abort(101)
    }));
}

/// [`Comm`] over `MPI_COMM_WORLD`.
pub struct MpiComm {
    rank: usize,
    size: usize,
    /// One collective at a time (`MPI_THREAD_SERIALIZED`).
    serial: Mutex<()>,
}

/// `n` bytes as an MPI count (a C int).
fn count(n: usize, what: &str) -> Count {
    Count::try_from(n).unwrap_or_else(|_| {
        panic!(
            "{what}: {n} bytes in one MPI collective; MPI counts bytes in 32-bit integers \
             (at most {})",
            Count::MAX
        )
    })
}

/// Where each block starts when blocks of `counts` lie end to end, and
/// their total.
fn displacements(counts: &[Count], what: &str) -> (Vec<Count>, usize) {
    let mut displs = Vec::with_capacity(counts.len());
    let mut at = 0usize;
    for &c in counts {
        displs.push(count(at, what));
        at += usize::try_from(c).expect("MPI counts are not negative");
    }
    count(at, what);
    (displs, at)
}

/// Room for `n` bytes, never at address 1: an empty `Vec<u8>` points
/// there, and Open MPI takes that address for `MPI_IN_PLACE`.
fn room(n: usize) -> Vec<u8> {
    vec![0u8; n.max(1)]
}

/// `data`, or when empty an empty slice of a real allocation (see [`room`]).
fn not_in_place(data: &[u8]) -> &[u8] {
    static NOTHING: [u8; 1] = [0];
    if data.is_empty() {
        &NOTHING[..0]
    } else {
        data
    }
}

/// `buf` cut into blocks of `counts`, in order.
fn split(buf: &[u8], counts: &[Count]) -> Vec<Vec<u8>> {
    let mut at = 0;
    counts
        .iter()
        .map(|&c| {
            let c = c as usize;
            let block = buf[at..at + c].to_vec();
            at += c;
            block
        })
        .collect()
}

impl Comm for MpiComm {
    fn rank(&self) -> usize {
        self.rank
    }

    fn size(&self) -> usize {
        self.size
    }

    fn all_gather(&self, data: &[u8]) -> Vec<Vec<u8>> {
        let _one = self.serial.lock().unwrap_or_else(|e| e.into_inner());
        let world = SimpleCommunicator::world();
        let mine = count(data.len(), "all_gather");
        let mut counts = vec![0 as Count; self.size];
        world.all_gather_into(&mine, &mut counts[..]);
        let (displs, total) = displacements(&counts, "all_gather (all ranks' bytes)");
        let mut buf = room(total);
        {
            let mut into = PartitionMut::new(&mut buf[..], &counts[..], &displs[..]);
            world.all_gather_varcount_into(not_in_place(data), &mut into);
        }
        split(&buf, &counts)
    }

    fn all_to_all(&self, send: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        assert_eq!(send.len(), self.size, "all_to_all: one buffer per rank");
        let _one = self.serial.lock().unwrap_or_else(|e| e.into_inner());
        let world = SimpleCommunicator::world();
        let send_counts: Vec<Count> = send.iter().map(|b| count(b.len(), "all_to_all")).collect();
        let mut recv_counts = vec![0 as Count; self.size];
        world.all_to_all_into(&send_counts[..], &mut recv_counts[..]);
        let (send_displs, _) = displacements(&send_counts, "all_to_all (bytes sent)");
        let (recv_displs, total) = displacements(&recv_counts, "all_to_all (bytes received)");
        let flat = send.concat();
        let mut buf = room(total);
        {
            let from = Partition::new(not_in_place(&flat), &send_counts[..], &send_displs[..]);
            let mut into = PartitionMut::new(&mut buf[..], &recv_counts[..], &recv_displs[..]);
            world.all_to_all_varcount_into(&from, &mut into);
        }
        split(&buf, &recv_counts)
    }
}
