//! The order a bench run measures its shots in.

/// `0..n` in base-2 radical-inverse (van der Corput) order: the first k of them are spread evenly over
/// `0..n` for every k (0, n/2, n/4, 3n/4, …).
pub(super) fn spread_order(n: usize) -> Vec<usize> {
    if n == 0 {
        return Vec::new();
    }
    let bits = n.next_power_of_two().trailing_zeros();
    let mut seen = vec![false; n];
    let mut order = Vec::with_capacity(n);
    for k in 0..(1usize << bits) {
        let reversed = if bits == 0 {
            0
        } else {
            k.reverse_bits() >> (usize::BITS - bits)
        };
        // reversed / 2^bits in [0, 1), scaled to 0..n; every index is hit since n ≤ 2^bits.
        let i = (reversed * n) >> bits;
        if !seen[i] {
            seen[i] = true;
            order.push(i);
        }
    }
    order
}

#[cfg(test)]
mod tests {
    use super::spread_order;

    #[test]
    fn the_measuring_order_is_a_permutation_whose_prefixes_spread_over_the_flight() {
        for n in [0usize, 1, 2, 3, 7, 30, 32, 33] {
            let order = spread_order(n);
            let mut sorted = order.clone();
            sorted.sort_unstable();
            assert_eq!(sorted, (0..n).collect::<Vec<_>>(), "n = {n}");
        }
        let order = spread_order(30);
        assert_eq!(&order[..4], &[0, 15, 7, 22]);
        // Any prefix of k leaves no gap wider than about 2n/k.
        for k in 2..=30 {
            let mut prefix = order[..k].to_vec();
            prefix.sort_unstable();
            let widest = prefix
                .windows(2)
                .map(|w| w[1] - w[0])
                .chain([30 - prefix[k - 1]])
                .max()
                .unwrap_or(0);
            assert!(
                widest <= 2 * 30 / k + 1,
                "k = {k}: gap {widest} in {prefix:?}"
            );
        }
    }
}
