//! Morton (Z-order) keys of cells, and the sort that puts particles in that order.
//!
//! Sorting particles by the Morton key of their cell makes every cell a
//! contiguous index range and keeps cells that are close in space close in
//! memory, so a neighbouring cell pair touches a few contiguous blocks.

/// Bits of a cell coordinate the key holds per axis, in 1, 2 and 3
/// dimensions (the grid never makes more cells per axis than that).
pub const BITS_PER_AXIS: [u32; 3] = [32, 32, 21];

/// Spreads the low 32 bits of `x` so that bit i lands at bit 2i.
#[inline]
fn spread2(x: u64) -> u64 {
    let mut x = x & 0xffff_ffff;
    x = (x | (x << 16)) & 0x0000_ffff_0000_ffff;
    x = (x | (x << 8)) & 0x00ff_00ff_00ff_00ff;
    x = (x | (x << 4)) & 0x0f0f_0f0f_0f0f_0f0f;
    x = (x | (x << 2)) & 0x3333_3333_3333_3333;
    x = (x | (x << 1)) & 0x5555_5555_5555_5555;
    x
}

/// Spreads the low 21 bits of `x` so that bit i lands at bit 3i.
#[inline]
fn spread3(x: u64) -> u64 {
    let mut x = x & 0x1f_ffff;
    x = (x | (x << 32)) & 0x001f_0000_0000_ffff;
    x = (x | (x << 16)) & 0x001f_0000_ff00_00ff;
    x = (x | (x << 8)) & 0x100f_00f0_0f00_f00f;
    x = (x | (x << 4)) & 0x10c3_0c30_c30c_30c3;
    x = (x | (x << 2)) & 0x1249_2492_4924_9249;
    x
}

/// Morton key of integer cell coordinates (at most 64, 32 and 21 bits per
/// axis in 1, 2 and 3 dimensions; the grid stays far below that).
#[inline]
pub fn key<const D: usize>(cell: [u32; D]) -> u64 {
    match D {
        1 => cell[0] as u64,
        2 => spread2(cell[0] as u64) | (spread2(cell[1] as u64) << 1),
        _ => {
            spread3(cell[0] as u64)
                | (spread3(cell[1] as u64) << 1)
                | (spread3(cell[2] as u64) << 2)
        }
    }
}

/// The order that sorts `keys` ascending, ties kept in their current order
/// (so the result is a pure function of the input: reproducible runs).
/// `pairs` is scratch, reused between calls.
pub fn sort_order(keys: &[u64], pairs: &mut Vec<(u64, u32)>, order: &mut Vec<u32>) {
    pairs.clear();
    pairs.extend(keys.iter().enumerate().map(|(i, &k)| (k, i as u32)));
    pairs.sort_unstable();
    order.clear();
    order.extend(pairs.iter().map(|&(_, i)| i));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interleaves_bits() {
        assert_eq!(key::<2>([0b11, 0b00]), 0b0101);
        assert_eq!(key::<2>([0b00, 0b11]), 0b1010);
        assert_eq!(key::<3>([1, 0, 0]), 1);
        assert_eq!(key::<3>([0, 1, 0]), 2);
        assert_eq!(key::<3>([0, 0, 1]), 4);
        assert_eq!(key::<3>([0x1f_ffff, 0, 0]), 0x1249_2492_4924_9249);
        assert_eq!(key::<2>([0xffff_ffff, 0xffff_ffff]), u64::MAX);
    }

    #[test]
    fn order_is_stable_on_ties() {
        let (mut p, mut o) = (Vec::new(), Vec::new());
        sort_order(&[3, 1, 3, 0, 1], &mut p, &mut o);
        assert_eq!(o, vec![3, 1, 4, 0, 2]);
    }
}
