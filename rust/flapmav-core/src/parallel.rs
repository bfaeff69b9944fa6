//! The one parallel helper of the crate: a batch cut into contiguous parts, one scoped
//! thread per part. Every batch operation (stroke averages, vehicle stepping, the RL batch)
//! goes through [`map_parts`]; each row of a batch is independent of the others, so the
//! results do not depend on the thread count.

use std::sync::OnceLock;

/// The number of threads to use for a request of `requested` (0: all cores). The core
/// count is read once: asking the system costs file reads (cgroup limits) on every call.
pub fn thread_count(requested: usize) -> usize {
    static CORES: OnceLock<usize> = OnceLock::new();
    match requested {
        0 => *CORES.get_or_init(|| std::thread::available_parallelism().map_or(1, |t| t.get())),
        t => t,
    }
}

/// Work that can be cut in two at a row: slices, tuples of them, and output buffers that
/// hold rows.
pub trait Split: Sized + Send {
    /// The number of rows.
    fn rows(&self) -> usize;
    /// The rows before `row`, and the rest.
    fn split_at(self, row: usize) -> (Self, Self);
}

impl<T: Send> Split for &mut [T] {
    fn rows(&self) -> usize {
        self.len()
    }
    fn split_at(self, row: usize) -> (Self, Self) {
        self.split_at_mut(row)
    }
}

impl<T: Sync> Split for &[T] {
    fn rows(&self) -> usize {
        self.len()
    }
    fn split_at(self, row: usize) -> (Self, Self) {
        <[T]>::split_at(self, row)
    }
}

impl<A: Split, B: Split> Split for (A, B) {
    fn rows(&self) -> usize {
        self.0.rows()
    }
    fn split_at(self, row: usize) -> (Self, Self) {
        let (a0, a1) = self.0.split_at(row);
        let (b0, b1) = self.1.split_at(row);
        ((a0, b0), (a1, b1))
    }
}

/// Cuts `work` into at most `threads` (0: all cores) contiguous parts, each a whole
/// multiple of `align` rows but the last, runs `f` on every part, one scoped thread per
/// part (on this thread when there is only one), and returns the results in row order.
/// A panic in `f` is propagated.
pub fn map_parts<S: Split, R: Send>(work: S, threads: usize, align: usize, f: impl Fn(S) -> R + Sync) -> Vec<R> {
    let align = align.max(1);
    let part = (work.rows().div_ceil(align).div_ceil(thread_count(threads)) * align).max(1);
    let mut parts = Vec::new();
    let mut rest = work;
    while rest.rows() > part {
        let (head, tail) = rest.split_at(part);
        parts.push(head);
        rest = tail;
    }
    parts.push(rest);
    if parts.len() == 1 {
        return parts.into_iter().map(f).collect();
    }
    let f = &f;
    std::thread::scope(|scope| {
        let handles: Vec<_> = parts.into_iter().map(|p| scope.spawn(move || f(p))).collect();
        handles.into_iter().map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e))).collect()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_cover_the_rows_in_order_and_respect_the_alignment() {
        for (rows, threads, align) in [(0, 3, 1), (1, 4, 1), (10, 3, 1), (17, 2, 8), (64, 3, 8), (5, 0, 1)] {
            let mut data: Vec<usize> = (0..rows).collect();
            let parts = map_parts(&mut data[..], threads, align, |p: &mut [usize]| {
                p.iter_mut().for_each(|x| *x *= 2);
                p.len()
            });
            assert_eq!(parts.iter().sum::<usize>(), rows);
            assert!(parts.len() <= thread_count(threads).max(1));
            assert!(parts[..parts.len() - 1].iter().all(|&n| n % align == 0), "{parts:?}");
            assert_eq!(data, (0..rows).map(|x| 2 * x).collect::<Vec<_>>());
        }
    }

    #[test]
    fn tuples_split_together() {
        let (mut a, b) = (vec![0; 7], (0..7).collect::<Vec<i32>>());
        map_parts((&mut a[..], &b[..]), 3, 1, |(a, b): (&mut [i32], &[i32])| {
            a.iter_mut().zip(b).for_each(|(x, y)| *x = -y);
        });
        assert_eq!(a, vec![0, -1, -2, -3, -4, -5, -6]);
    }
}
